"""Hand-computed QTC states, dictionaries, conceptual distance and argument checks.

Every expected value below is worked out from the definitions in the README by hand, never taken
from the code under test. Pictures: x to the right, y up; ``k``/``l`` mark positions at t-1,
``*`` the position at t.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import masi_fast
from masi_fast import reference as ref

X = masi_fast.IMPOSSIBLE


def pair(k0, k1, l0, l1) -> np.ndarray:
    """Two-step tracks of two agents: (T=2, N=2, 2)."""
    return np.array([[k0, l0], [k1, l1]], dtype=np.float64)


def state(k0, k1, l0, l1, variant="c2", **kw) -> list[int]:
    """State of (k, l) at t = 1, checked against the reference and the pairs= path."""
    tracks = pair(k0, k1, l0, l1)
    full = masi_fast.encode_qtc(tracks, variant, **kw)
    one = masi_fast.encode_qtc(tracks, variant, pairs=[[0, 1]], **kw)
    assert one[1, 0].tolist() == full[1, 0, 1].tolist()
    assert full[1, 0, 1].tolist() == list(ref.pair_state(k0, k1, l0, l1, variant, **kw))
    return full[1, 0, 1].tolist()


# ---------------------------------------------------------------- q1, q2 (paper definition)


def test_q1_paper_towards_and_away():
    #   k -> *         l          d(k0, l1) = 5, d(k1, l1) = 4: k moved towards l   -> q1 = -1
    #   (0,0) (1,0)    (5,0)
    assert state((0, 0), (1, 0), (5, 0), (5, 0))[0] == -1
    #   * <- k         l          d(k1, l1) = 6 > 5: away                            -> q1 = +1
    assert state((0, 0), (-1, 0), (5, 0), (5, 0))[0] == 1
    #   k static                                                                     -> q1 = 0
    assert state((0, 0), (0, 0), (5, 0), (5, 0))[0] == 0


def test_q1_paper_uses_the_new_position_of_l():
    #          *(0,1)
    #   k                l    k steps sideways: d(k1, l1) = sqrt(26) > 5, so the paper's
    #   (0,0)            (5,0)  formula says "away" (+) where QSRlib's projection says 0.
    assert state((0, 0), (0, 1), (5, 0), (5, 0), "c1")[0] == 1
    assert state((0, 0), (0, 1), (5, 0), (5, 0), "c1", definition="qsrlib")[0] == 0
    #   k (0,0) static, l (5,0) -> (3,0): d(k0, l1) = d(k1, l1) = 3 -> q1 = 0, q2 = -1.
    assert state((0, 0), (0, 0), (5, 0), (3, 0), "b") == [0, -1]


def test_q2_paper_towards_and_away():
    #   k         * <- l     d(l0, k1) = 5, d(l1, k1) = 4                            -> q2 = -1
    assert state((0, 0), (0, 0), (5, 0), (4, 0))[1] == -1
    #   k         l -> *                                                             -> q2 = +1
    assert state((0, 0), (0, 0), (5, 0), (6, 0))[1] == 1
    assert state((0, 0), (0, 0), (5, 0), (5, 0))[1] == 0


def test_q1_threshold_is_strict():
    # k moves 0.5 towards l: 5 - 4.5 = 0.5 exactly, not > 0.5 -> 0; with 0.25 -> -1.
    assert state((0, 0), (0.5, 0), (5, 0), (5, 0), threshold=0.5)[0] == 0
    assert state((0, 0), (0.5, 0), (5, 0), (5, 0), threshold=0.25)[0] == -1
    assert state((0, 0), (-0.5, 0), (5, 0), (5, 0), threshold=0.25)[0] == 1


# ---------------------------------------------------------------- q1, q2 (qsrlib definition)


def test_q1_q2_qsrlib_projection():
    #            *(1,1)
    #   k ------------- l     v_k . u = (1,1).(1,0) = 1 > 0: towards              -> q1 = -1
    #   (0,0)           (5,0)
    assert state((0, 0), (1, 1), (5, 0), (5, 0), "c1", definition="qsrlib")[0] == -1
    #   *(-1,1) moving away from the line's end                                       -> q1 = +1
    assert state((0, 0), (-1, 1), (5, 0), (5, 0), "c1", definition="qsrlib")[0] == 1
    # l against the reversed line l0 -> k0 (pointing west): l moves west -> towards.
    assert state((0, 0), (0, 0), (5, 0), (4, 3), "c1", definition="qsrlib")[1] == -1
    assert state((0, 0), (0, 0), (5, 0), (6, -3), "c1", definition="qsrlib")[1] == 1
    # Threshold on |v . u|: 1 is not > 1.
    assert state((0, 0), (1, 1), (5, 0), (5, 0), "c1", definition="qsrlib", threshold=1.0)[0] == 0


# ---------------------------------------------------------------- q3, q4


def test_q3_right_and_left_of_k0_l0():
    #   *(0,1)  left  -> q3 = -1
    #   k ------------> l        the line k0 -> l0 points east
    #   *(0,-1) right -> q3 = +1
    assert state((0, 0), (0, -1), (5, 0), (5, 0))[2] == 1
    assert state((0, 0), (0, 1), (5, 0), (5, 0))[2] == -1
    # Along the line (either way) -> 0.
    assert state((0, 0), (2, 0), (5, 0), (5, 0))[2] == 0
    assert state((0, 0), (-2, 0), (5, 0), (5, 0))[2] == 0


def test_q4_right_and_left_of_l0_k0():
    #   k <------------ l        the line l0 -> k0 points west: its right is north
    #                   *(5,-1) -> left, q4 = -1; *(5,1) -> right, q4 = +1
    assert state((0, 0), (0, 0), (5, 0), (5, 1))[3] == 1
    assert state((0, 0), (0, 0), (5, 0), (5, -1))[3] == -1
    assert state((0, 0), (0, 0), (5, 0), (4, 0))[3] == 0


def test_q3_q4_diagonal_line_and_threshold():
    # Line k0 -> l0 along (3, 4), |d| = 5; v_k = (4, -3) is perpendicular, to the right:
    # cross(v, d) / |d| = (4*4 - (-3)*3) / 5 = 5.
    assert state((0, 0), (4, -3), (3, 4), (3, 4), "c1")[2] == 1
    assert state((0, 0), (4, -3), (3, 4), (3, 4), "c1", threshold=5.0)[2] == 0
    assert state((0, 0), (4, -3), (3, 4), (3, 4), "c1", threshold=4.5)[2] == 1
    assert state((0, 0), (-4, 3), (3, 4), (3, 4), "c1", threshold=4.5)[2] == -1


def test_both_definitions_share_q3_to_q6():
    args = ((0.0, 0.0), (1.0, 2.0), (4.0, 1.0), (3.0, -1.0))
    paper = state(*args, "c2")
    qsrlib = state(*args, "c2", definition="qsrlib")
    assert paper[2:] == qsrlib[2:]


# ---------------------------------------------------------------- q5


def test_q5_relative_speed():
    # |v_k| = 1, |v_l| = 2 -> -1; swapped -> +1; equal (3-4-5 vs 5-0) -> 0.
    assert state((0, 0), (1, 0), (5, 0), (5, 2))[4] == -1
    assert state((0, 0), (0, 2), (5, 0), (6, 0))[4] == 1
    assert state((0, 0), (3, 4), (9, 0), (14, 0))[4] == 0
    # Threshold: 2 - 1 = 1 is not > 1.
    assert state((0, 0), (0, 2), (5, 0), (6, 0), threshold=1.0)[4] == 0


# ---------------------------------------------------------------- q6


def test_q6_relative_angle():
    #   k -> *        l          k heads straight at l: theta_k = 0
    #                 * (l moves north, perpendicular to l0 -> k0): theta_l = pi/2
    # theta_k - theta_l < 0 -> q6 = -1.
    s = state((0, 0), (1, 0), (5, 0), (5, 1))
    assert s[5] == -1
    assert state((0, 0), (0, 1), (5, 0), (4, 0))[5] == 1
    # Both head at each other: both angles 0 -> 0.
    assert state((0, 0), (1, 0), (5, 0), (4, 0))[5] == 0
    # Mirror images (k turns left by 45 deg, l turns right by 45 deg of its own line) -> 0.
    assert state((0, 0), (1, 1), (5, 0), (4, 1))[5] == 0


@pytest.mark.parametrize(
    ("a", "b"), [(0.375, 0.25), (0.75, 0.625), (0.25, 0.375), (1.5, 0.625), (3.0, 0.875)]
)
def test_q6_equal_angles_at_different_speeds(a, b):
    #          * k1 = (a, a)          * l1 = (5 - b, b)
    #   k ------------------------- l      both leave their line at 45 degrees, at different
    #   (0,0)                       (5,0)  speeds: theta_k = theta_l = atan2(5a, 5a) =
    # atan2(5b, 5b) = pi/4 exactly (a, b dyadic, so every coordinate is exact) -> q6 = 0. The
    # cosine shortcut's products |v_l| (v_k . d) and |v_k| (v_l . -d) differ by rounding here:
    # the tie must reach atan2.
    for definition in ("paper", "qsrlib"):
        s = state((0, 0), (a, a), (5, 0), (5 - b, b), definition=definition)
        assert s[5] == 0
        assert s[4] == (1 if a > b else -1)


def test_q6_angle_threshold_and_static_agents():
    # theta_k = 0, theta_l = pi/4 (l moves to (4, 1)): difference -pi/4.
    assert state((0, 0), (1, 0), (5, 0), (4, 1))[5] == -1
    assert state((0, 0), (1, 0), (5, 0), (4, 1), angle_threshold=math.pi / 4 + 1e-9)[5] == 0
    assert state((0, 0), (1, 0), (5, 0), (4, 1), angle_threshold=math.pi / 8)[5] == -1
    # Either agent static (|v| <= threshold) -> 0, although the angles differ.
    assert state((0, 0), (0, 0), (5, 0), (5, 1))[5] == 0
    assert state((0, 0), (0, 0.1), (5, 0), (4, 0), threshold=0.1)[5] == 0
    assert state((0, 0), (0, 0.1), (5, 0), (4, 0), threshold=0.05)[5] == 1


# ---------------------------------------------------------------- degenerate and impossible


def test_coincident_reference_points():
    # k0 == l0: no reference line -> q3, q4, q6 = 0; q5 still compares speeds; paper q1/q2
    # compare distances to the other's new position: d(k0, l1) = 2, d(k1, l1) = sqrt(5).
    s = state((1, 1), (2, 1), (1, 1), (1, 3))
    assert s == [1, 1, 0, 0, -1, 0]
    # qsrlib q1/q2 project on the undefined line -> 0 too.
    assert state((1, 1), (2, 1), (1, 1), (1, 3), definition="qsrlib") == [0, 0, 0, 0, -1, 0]


def test_all_static_is_all_zero():
    assert state((0, 0), (0, 0), (3, 1), (3, 1)) == [0, 0, 0, 0, 0, 0]


def test_head_on_c2_full_state():
    #   k ->          <- l     k faster: (-, -, 0, 0, +, 0)
    assert state((0, 0), (1, 0), (10, 0), (9.5, 0)) == [-1, -1, 0, 0, 1, 0]


@pytest.mark.parametrize("where", [(0, 0), (1, 0), (0, 1), (1, 1)])  # (t, agent)
def test_any_missing_point_is_impossible(where):
    tracks = pair((0, 0), (1, 0), (5, 0), (4, 1))
    tracks[where[0], where[1], where[0] % 2] = np.nan  # one coordinate is enough
    for variant, m in (("b", 2), ("c1", 4), ("c2", 6)):
        out = masi_fast.encode_qtc(tracks, variant)
        assert out[1, 0, 1].tolist() == [X] * m
        assert out[1, 1, 0].tolist() == [X] * m


def test_first_step_and_diagonal_are_impossible():
    rng = np.random.default_rng(0)
    tracks = rng.normal(size=(4, 3, 2))
    out = masi_fast.encode_qtc(tracks, "c2")
    assert out.shape == (4, 3, 3, 6) and out.dtype == np.int8
    assert (out[0] == X).all()
    for k in range(3):
        assert (out[:, k, k] == X).all()
    off = ~np.eye(3, dtype=bool)
    assert np.isin(out[1:][:, off], (-1, 0, 1)).all()
    idx = masi_fast.encode_qtc_indices(tracks, "c2")
    assert idx.dtype == np.uint16 and (idx[0] == 729).all()


def test_pairs_argument_order_and_diagonal():
    rng = np.random.default_rng(1)
    tracks = rng.normal(size=(5, 4, 2))
    full = masi_fast.encode_qtc(tracks, "c1", definition="qsrlib", threshold=0.1)
    pairs = np.array([[3, 0], [0, 3], [2, 2], [1, 2], [3, 0]])
    sub = masi_fast.encode_qtc(tracks, "c1", definition="qsrlib", threshold=0.1, pairs=pairs)
    assert sub.shape == (5, 5, 4)
    for i, (k, l) in enumerate(pairs):
        np.testing.assert_array_equal(sub[:, i], full[:, k, l])
    idx = masi_fast.encode_qtc_indices(
        tracks, "c1", definition="qsrlib", threshold=0.1, pairs=pairs
    )
    np.testing.assert_array_equal(idx, masi_fast.qtc_index(sub))
    assert masi_fast.encode_qtc(tracks, pairs=np.zeros((0, 2), dtype=int)).shape == (5, 0, 4)


def test_swapping_the_pair_mirrors_the_state():
    # (k, l) and (l, k): q1 <-> q2, q3 <-> q4, q5 and q6 change sign.
    rng = np.random.default_rng(2)
    tracks = rng.normal(size=(6, 5, 2))
    s = masi_fast.encode_qtc(tracks, "c2")
    st = s.transpose(0, 2, 1, 3)
    real = s != X
    np.testing.assert_array_equal(s[..., 0][real[..., 0]], st[..., 1][real[..., 0]])
    np.testing.assert_array_equal(s[..., 2][real[..., 0]], st[..., 3][real[..., 0]])
    np.testing.assert_array_equal(s[..., 4][real[..., 0]], -st[..., 4][real[..., 0]])
    np.testing.assert_array_equal(s[..., 5][real[..., 0]], -st[..., 5][real[..., 0]])


def test_variants_are_prefixes():
    rng = np.random.default_rng(3)
    tracks = rng.normal(size=(5, 3, 2))
    c2 = masi_fast.encode_qtc(tracks, "c2")
    np.testing.assert_array_equal(masi_fast.encode_qtc(tracks, "c1"), c2[..., :4])
    np.testing.assert_array_equal(masi_fast.encode_qtc(tracks, "b"), c2[..., :2])


def test_empty_and_tiny_scenes():
    assert masi_fast.encode_qtc(np.zeros((0, 3, 2))).shape == (0, 3, 3, 4)
    assert masi_fast.encode_qtc(np.zeros((5, 0, 2))).shape == (5, 0, 0, 4)
    assert masi_fast.encode_qtc_indices(np.zeros((5, 0, 2))).shape == (5, 0, 0)
    one = masi_fast.encode_qtc(np.zeros((1, 2, 2)), "c2")
    assert one.shape == (1, 2, 2, 6) and (one == X).all()
    lone = masi_fast.encode_qtc(np.arange(8.0).reshape(4, 1, 2))
    assert lone.shape == (4, 1, 1, 4) and (lone == X).all()


# ---------------------------------------------------------------- dictionaries


def test_dictionary_sizes_and_order():
    assert [masi_fast.dictionary_size(v) for v in ("b", "c1", "c2")] == [10, 82, 730]
    assert [masi_fast.impossible_index(v) for v in ("b", "c1", "c2")] == [9, 81, 729]
    d = masi_fast.dictionary("c1")
    assert d.shape == (82, 4) and d.dtype == np.int8
    assert d[0].tolist() == [-1, -1, -1, -1]
    assert d[1].tolist() == [-1, -1, -1, 0]
    assert d[3].tolist() == [-1, -1, 0, -1]
    assert d[40].tolist() == [0, 0, 0, 0]
    assert d[80].tolist() == [1, 1, 1, 1]
    assert d[81].tolist() == [X] * 4
    # Strictly increasing in lexicographic order over the real states.
    rows = [tuple(r) for r in d[:81].tolist()]
    assert rows == sorted(rows) and len(set(rows)) == 81
    assert masi_fast.dictionary("b").tolist()[:3] == [[-1, -1], [-1, 0], [-1, 1]]


def test_qtc_index_hand_values():
    # (+, -, 0, +): 2*27 + 0*9 + 1*3 + 2 = 59.  (-, -, 0, 0): 4.  C2 (0,0,0,0,0,+): 364+1 = 365.
    assert masi_fast.qtc_index([1, -1, 0, 1]).tolist() == 59
    assert masi_fast.qtc_index(np.array([[-1, -1, 0, 0], [X, X, X, X]])).tolist() == [4, 81]
    assert masi_fast.qtc_index([0, 0, 0, 0, 0, 1]).tolist() == 365
    assert masi_fast.qtc_index([[1, 1]]).tolist() == [8]
    assert masi_fast.qtc_symbols(59, "c1").tolist() == [1, -1, 0, 1]
    assert masi_fast.qtc_symbols([[729]], "c2").tolist() == [[[X] * 6]]


@pytest.mark.parametrize("variant", ["b", "c1", "c2"])
def test_index_round_trip_whole_dictionary(variant):
    idx = np.arange(masi_fast.dictionary_size(variant)).reshape(-1, 1)
    sym = masi_fast.qtc_symbols(idx, variant)
    assert sym.shape == (idx.shape[0], 1, masi_fast.qtc.SYMBOLS[variant])
    np.testing.assert_array_equal(sym, ref.qtc_symbols(idx, variant))
    np.testing.assert_array_equal(masi_fast.qtc_index(sym), idx)
    np.testing.assert_array_equal(ref.qtc_index(sym), idx)


# ---------------------------------------------------------------- conceptual distance


def test_conceptual_distance_hand_values():
    i = masi_fast.qtc_index
    a = i([[1, 0, -1, 0], [0, 0, 0, 0], [1, 1, 1, 1], [X, X, X, X], [X, X, X, X]])
    b = i([[-1, 0, 1, 0], [0, 1, 0, -1], [X, X, X, X], [-1, -1, -1, -1], [X, X, X, X]])
    # + vs - twice: 4;  0 vs + and 0 vs -: 2;  |1 - 10| * 4 = 36;  |10 - (-1)| * 4 = 44;  0.
    assert masi_fast.conceptual_distance(a, b, "c1").tolist() == [4, 2, 36, 44, 0]
    assert masi_fast.conceptual_distance(a, b, "c1", masked=True).tolist() == [4, 2, 36, 0, 0]
    assert ref.conceptual_distance(a, b, "c1").tolist() == [4, 2, 36, 44, 0]
    # C2 maximum: all - against impossible, 6 * 11 = 66.
    assert masi_fast.conceptual_distance(0, 729, "c2").tolist() == 66


def test_distance_stats_literal_and_masked():
    i = masi_fast.qtc_index
    a = i([[1, 0, -1, 0], [0, 0, 0, 0], [X, X, X, X]])
    b = i([[-1, 0, 1, 0], [0, 1, 0, -1], [-1, -1, -1, -1]])
    lit = masi_fast.distance_stats(a, b, "c1")
    assert lit.count == 3
    assert lit.mean == pytest.approx((4 + 2 + 44) / 3)
    assert lit.std == pytest.approx(np.std([4.0, 2.0, 44.0]))
    masked = masi_fast.distance_stats(a, b, "c1", masked=True)
    assert (masked.mean, masked.std, masked.count) == (3.0, 1.0, 2)
    none = masi_fast.distance_stats(a[2:], b[2:], "c1", masked=True)
    assert none.count == 0 and math.isnan(none.mean) and math.isnan(none.std)


# ---------------------------------------------------------------- argument checks


def _raises(exc, match, fn, *args, **kw):
    with pytest.raises(exc, match=match):
        fn(*args, **kw)


GOOD = np.zeros((3, 2, 2))


@pytest.mark.parametrize(
    ("tracks", "exc", "match"),
    [
        (np.zeros((3, 2)), ValueError, r"tracks must have shape \(T, N, 2\).*\(3, 2\)"),
        (np.zeros((3, 2, 3)), ValueError, r"tracks must have shape \(T, N, 2\).*\(3, 2, 3\)"),
        (np.zeros((1, 3, 2, 2)), ValueError, r"tracks must have shape \(T, N, 2\)"),
        (np.zeros((3, 2, 2), dtype=complex), TypeError, "tracks must be a real float.*complex"),
        (np.full((3, 2, 2), "a"), TypeError, "tracks must be a real float.*<U1"),
        (np.zeros((3, 2, 2), dtype=object), TypeError, "tracks must be a real float.*object"),
        (np.zeros((3, 2, 2), dtype=bool), TypeError, "tracks must be a real float.*bool"),
        (np.full((3, 2, 2), np.inf), ValueError, "tracks must hold finite coordinates or NaN"),
    ],
)
def test_bad_tracks(tracks, exc, match):
    _raises(exc, match, masi_fast.encode_qtc, tracks)
    _raises(exc, match, masi_fast.encode_qtc_indices, tracks)


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        ({"variant": "c3"}, ValueError, "variant must be one of 'b', 'c1', 'c2', 'bc'; got 'c3'"),
        ({"variant": 4}, TypeError, "variant must be a string"),
        ({"definition": "qtcc"}, ValueError, "definition must be one of 'paper', 'qsrlib'"),
        ({"threshold": -0.1}, ValueError, "threshold must be a finite number >= 0, got -0.1"),
        ({"threshold": float("nan")}, ValueError, "threshold must be a finite number >= 0"),
        ({"threshold": float("inf")}, ValueError, "threshold must be a finite number >= 0"),
        ({"threshold": "0.1"}, TypeError, "threshold must be a real number, got str"),
        ({"angle_threshold": -1}, ValueError, "angle_threshold must be a finite number >= 0"),
        ({"angle_threshold": None}, TypeError, "angle_threshold must be a real number"),
        ({"pairs": [[0, 2]]}, ValueError, r"pairs\[0, 1\] = 2 is not an agent column.*N = 2"),
        ({"pairs": [[0, 1], [-1, 0]]}, ValueError, r"pairs\[1, 0\] = -1 is not an agent"),
        ({"pairs": [0, 1]}, ValueError, r"pairs must have shape \(P, 2\).*\(2,\)"),
        ({"pairs": [[0, 1, 1]]}, ValueError, r"pairs must have shape \(P, 2\).*\(1, 3\)"),
        ({"pairs": [[0.5, 1]]}, TypeError, "pairs must hold whole numbers"),
        ({"pairs": [["0", "1"]]}, TypeError, "pairs must be an integer array"),
    ],
)
def test_bad_options(kw, exc, match):
    variant = kw.pop("variant", "c1")
    _raises(exc, match, masi_fast.encode_qtc, GOOD, variant, **kw)
    _raises(exc, match, masi_fast.encode_qtc_indices, GOOD, variant, **kw)


@pytest.mark.parametrize(
    ("symbols", "exc", "match"),
    [
        (np.zeros((2, 3), dtype=int), ValueError, r"last axis of 2, 4 or 6.*\(2, 3\)"),
        (np.int8(0), ValueError, "last axis of 2, 4 or 6"),
        ([2, 0, 0, 0], ValueError, "symbols must be -1, 0, \\+1 or 10.*found 2"),
        ([266, 0, 0, 0], ValueError, "found 266"),
        ([[0, 0, 0, 0], [X, 0, 0, 0]], ValueError, "invalid state at flat position 1"),
        ([0.0, 1.0], TypeError, "symbols must be an integer array, got dtype float64"),
    ],
)
def test_bad_symbols(symbols, exc, match):
    _raises(exc, match, masi_fast.qtc_index, symbols)


def test_bad_indices_and_distance_arguments():
    _raises(ValueError, "outside 0..=81", masi_fast.qtc_symbols, [0, 82], "c1")
    _raises(ValueError, "outside 0..=9", masi_fast.qtc_symbols, [-1], "b")
    _raises(ValueError, "variant must be one of", masi_fast.qtc_symbols, [0], "c4")
    _raises(TypeError, "indices must hold whole numbers", masi_fast.qtc_symbols, [0.5], "c1")
    _raises(TypeError, "indices must be an integer array", masi_fast.qtc_symbols, ["1"], "c1")
    a = np.zeros((2, 3), dtype=int)
    cd, ds = masi_fast.conceptual_distance, masi_fast.distance_stats
    for fn in (cd, ds):
        _raises(ValueError, r"same shape, got \(2, 3\) and \(3, 2\)", fn, a, a.T, "c1")
        _raises(ValueError, "b holds indices outside 0..81", fn, a, a + 82, "c1")
        _raises(ValueError, "a holds indices outside 0..9", fn, a - 1, a, "b")
        _raises(ValueError, "variant must be one of", fn, a, a, "C1")
        _raises(TypeError, "a must be an integer array", fn, a.astype(complex), a, "c1")


def test_inputs_are_not_modified():
    rng = np.random.default_rng(4)
    tracks = rng.normal(size=(5, 3, 2)).astype(np.float32)
    tracks[2, 1] = np.nan
    pairs = np.array([[0, 1], [2, 1]])
    keep_t, keep_p = tracks.copy(), pairs.copy()
    masi_fast.encode_qtc(tracks, "c2", pairs=pairs)
    masi_fast.encode_qtc_indices(tracks, "c2", pairs=pairs)
    masi_fast.encode_qtc(tracks, "c2")
    np.testing.assert_array_equal(tracks, keep_t)
    np.testing.assert_array_equal(pairs, keep_p)
    a = masi_fast.encode_qtc_indices(tracks, "c1")
    b = a[::-1].copy()
    keep_a, keep_b = a.copy(), b.copy()
    masi_fast.conceptual_distance(a, b, "c1", masked=True)
    masi_fast.distance_stats(a, b, "c1", masked=True)
    sym = masi_fast.qtc_symbols(a, "c1")
    keep_s = sym.copy()
    masi_fast.qtc_index(sym)
    np.testing.assert_array_equal(a, keep_a)
    np.testing.assert_array_equal(b, keep_b)
    np.testing.assert_array_equal(sym, keep_s)


def test_float64_views_are_not_copied():
    from masi_fast.arguments import as_tracks

    base = np.random.default_rng(5).normal(size=(8, 6, 2))
    for view in (base[::-1], base[:, ::2], base[1::3, ::-2], base.transpose(1, 0, 2).T.T):
        assert np.shares_memory(as_tracks(view), base)
        np.testing.assert_array_equal(
            masi_fast.encode_qtc(view, "c2"), masi_fast.encode_qtc(view.copy(), "c2")
        )


def test_integer_and_list_tracks_equal_float_tracks():
    grid = np.random.default_rng(6).integers(-3, 4, size=(6, 4, 2))
    want = masi_fast.encode_qtc(grid.astype(np.float64), "c2", definition="qsrlib")
    np.testing.assert_array_equal(masi_fast.encode_qtc(grid, "c2", definition="qsrlib"), want)
    np.testing.assert_array_equal(
        masi_fast.encode_qtc(grid.tolist(), "c2", definition="qsrlib"), want
    )
    np.testing.assert_array_equal(want, ref.encode_qtc(grid, "c2", definition="qsrlib"))


def test_output_too_large_raises_memory_error():
    # A zero-stride read-only view: 3 million agents cost no memory, their 65 TiB output would.
    tracks = np.broadcast_to(np.zeros(2), (2, 3_000_000, 2))
    with pytest.raises(MemoryError):
        masi_fast.encode_qtc(tracks)
    with pytest.raises(MemoryError):
        masi_fast.encode_qtc_indices(tracks)
