"""QTC_BC and state chains: Rust against the pure-Python reference, the chain invariants, the
public helpers, the writers and bad input."""

from __future__ import annotations

import csv
import json
from itertools import product

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import masi_fast
from masi_fast import reference as ref
from masi_fast.reference import chains as rc
from test_qtc_properties import DEFINITIONS, scenes, thresholds

SETTINGS = settings(max_examples=150, deadline=None)
ALL_VARIANTS = ("b", "c1", "c2", "bc")
OPTIONS = list(product((False, True), repeat=2))  # (validate, collapse)
distance_thresholds = st.one_of(
    st.sampled_from([0.0, 0.5, 1.0, 1.22, 2.0, 3.0]), st.floats(0, 5, width=64)
)


# --- QTC_BC --------------------------------------------------------------------------------


def test_bc_dictionary_in_qsrlib_order():
    d = masi_fast.dictionary("bc")
    assert d.shape == (91, 4) and masi_fast.dictionary_size("bc") == 91
    assert masi_fast.impossible_index("bc") == 90
    nos = masi_fast.NO_SYMBOL
    np.testing.assert_array_equal(d, np.array(rc.bc_states(), dtype=np.int8))
    assert d[0].tolist() == [-1, -1, nos, nos] and d[8].tolist() == [1, 1, nos, nos]
    # C states keep C1's order, 9 places later.
    np.testing.assert_array_equal(d[9:90], masi_fast.dictionary("c1")[:81])
    np.testing.assert_array_equal(masi_fast.qtc_index(d, "bc"), np.arange(91))
    np.testing.assert_array_equal(rc.state_index(d, "bc"), np.arange(91))


def test_bc_distance_counts_a_missing_side_symbol_once():
    a, b = np.meshgrid(np.arange(91), np.arange(91), indexing="ij")
    got = masi_fast.conceptual_distance(a, b, "bc")
    np.testing.assert_array_equal(got, rc.conceptual_distance(a, b, "bc"))
    # (-,-) against (-,-,0,0): the two side symbols only one state has.
    assert got[0, 9] == 2 and got[0, 0] == 0
    # Among C states it is C1's distance.
    np.testing.assert_array_equal(
        got[9:90, 9:90],
        masi_fast.conceptual_distance(a[:81, :81], b[:81, :81], "c1"),
    )
    # Impossible against a B state: two literal 10s against q1, q2, and 1 + 1.
    assert got[90, 4] == 10 + 10 + 2
    stats = masi_fast.distance_stats(a, b, "bc", masked=True)
    assert stats.count == 90 * 91


def test_bc_switches_at_the_distance_threshold():
    # k walks towards l; 4 m, 2 m, then exactly 1 m apart at t = 1, 2, 3.
    tracks = np.array(
        [
            [[0.0, 0.0], [5.0, 0.0]],
            [[1.0, 0.0], [5.0, 0.0]],
            [[3.0, 0.0], [5.0, 0.0]],
            [[4.0, 0.0], [5.0, 0.0]],
        ]
    )
    sym = masi_fast.encode_qtc(tracks, "bc", definition="qsrlib", distance_threshold=1.0)
    nos = masi_fast.NO_SYMBOL
    assert sym[1, 0, 1].tolist() == [-1, 0, nos, nos]
    assert sym[2, 0, 1].tolist() == [-1, 0, nos, nos]
    # d == threshold is "within" (QSRlib: B only when d > threshold).
    assert sym[3, 0, 1].tolist() == [-1, 0, 0, 0]
    assert (sym[0] == masi_fast.IMPOSSIBLE).all() and (sym[:, 0, 0] == 10).all()
    idx = masi_fast.encode_qtc_indices(tracks, "bc", definition="qsrlib", distance_threshold=1.0)
    np.testing.assert_array_equal(idx, masi_fast.qtc_index(sym, "bc"))


@SETTINGS
@given(scenes(), DEFINITIONS, thresholds, distance_thresholds)
def test_bc_matches_reference(tracks, definition, threshold, distance_threshold):
    kw = {"definition": definition, "threshold": threshold}
    got = masi_fast.encode_qtc(tracks, "bc", distance_threshold=distance_threshold, **kw)
    want = rc.encode_bc(tracks, distance_threshold=distance_threshold, **kw)
    np.testing.assert_array_equal(got, want)
    idx = masi_fast.encode_qtc_indices(tracks, "bc", distance_threshold=distance_threshold, **kw)
    np.testing.assert_array_equal(idx, rc.state_index(want, "bc"))
    # Within the threshold it is the C1 state; beyond it, the B state.
    c1 = masi_fast.encode_qtc(tracks, "c1", **kw)
    np.testing.assert_array_equal(got[..., :2], c1[..., :2])
    near = got[..., 2] != masi_fast.NO_SYMBOL
    np.testing.assert_array_equal(got[near], c1[near])
    # Listed pairs give the same states.
    n = tracks.shape[1]
    if n:
        pairs = np.array([(k, l) for k in range(n) for l in range(n)][::2])
        np.testing.assert_array_equal(
            masi_fast.encode_qtc(
                tracks, "bc", distance_threshold=distance_threshold, pairs=pairs, **kw
            ),
            got[:, pairs[:, 0], pairs[:, 1]],
        )


@settings(max_examples=20, deadline=None)
@given(scenes(max_t=30, max_n=7), DEFINITIONS, distance_thresholds)
def test_bc_long_scenes_match_reference(tracks, definition, distance_threshold):
    kw = {"definition": definition, "distance_threshold": distance_threshold}
    np.testing.assert_array_equal(
        masi_fast.encode_qtc_indices(tracks, "bc", **kw),
        rc.state_index(rc.encode_bc(tracks, **kw), "bc"),
    )


# --- legal transitions ---------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["b", "c1", "bc"])
def test_legal_transitions_match_reference(variant):
    got = masi_fast.legal_transitions(variant)
    np.testing.assert_array_equal(got, rc.legal_transitions(variant))
    assert got.dtype == bool and got.diagonal().all()
    assert got[-1].all() and got[:, -1].all()  # into / out of impossible


def test_legal_transitions_c2_sample_and_examples():
    got = masi_fast.legal_transitions("c2")
    assert got.shape == (730, 730)
    states = rc.dictionary_states("c2")
    rng = np.random.default_rng(3)
    for a, b in rng.integers(0, 730, size=(3000, 2)).tolist():
        assert got[a, b] == rc.legal(states[a], states[b])
    b = masi_fast.legal_transitions("b")
    i = masi_fast.qtc_index
    assert not b[i([-1, 0]), i([1, 0])]  # - to + in one step
    assert not b[i([-1, 0]), i([0, -1])]  # the nonzero symbol moves
    assert b[i([-1, -1]), i([0, 0])] and b[i([0, 0]), i([1, 1])]
    assert b[i([-1, 0]), i([-1, 1])]  # q2 leaves 0 while q1 stays


def test_is_valid_chain():
    i = masi_fast.qtc_index
    assert masi_fast.is_valid_chain(i([[-1, 0], [0, 0], [1, 0]]), "b")
    assert not masi_fast.is_valid_chain(i([[-1, 0], [1, 0]]), "b")
    assert masi_fast.is_valid_chain([], "b") and masi_fast.is_valid_chain([3], "b")
    # A gap (impossible) between two states is not a transition.
    assert masi_fast.is_valid_chain(i([[-1, 0], [10, 10], [1, 0]]), "b")
    with pytest.raises(ValueError, match="outside 0..9"):
        masi_fast.is_valid_chain([0, 10], "b")


# --- chains --------------------------------------------------------------------------------


@st.composite
def index_columns(draw):
    """(variant, (T, P) indices): runs of a few states, illegal jumps and impossible gaps."""
    variant = draw(st.sampled_from(ALL_VARIANTS))
    top = masi_fast.impossible_index(variant)
    t = draw(st.integers(0, 25))
    p = draw(st.integers(0, 4))
    palette = draw(st.lists(st.integers(0, top), min_size=1, max_size=4)) + [top]
    element = st.one_of(st.sampled_from(palette), st.integers(0, top))
    arr = draw(hnp.arrays(np.int64, (t, p), elements=element))
    return variant, arr


def assert_same_chains(got: masi_fast.Chains, want: tuple) -> None:
    states, first, last, offsets = want
    np.testing.assert_array_equal(got.offsets, offsets)
    np.testing.assert_array_equal(got.states, states)
    np.testing.assert_array_equal(got.first, first)
    np.testing.assert_array_equal(got.last, last)
    assert got.states.dtype == np.uint16 and got.first.dtype == got.offsets.dtype == np.int64


@SETTINGS
@given(index_columns())
def test_chains_match_reference_every_option(data):
    variant, indices = data
    for validate, collapse in OPTIONS:
        kw = {"validate": validate, "collapse": collapse}
        got = masi_fast.qtc_chains(indices, variant, **kw)
        assert_same_chains(got, rc.qtc_chains(indices, variant, **kw))
        # uint16 input is read as is; a (T, P, 1) array is P pairs of one.
        again = masi_fast.qtc_chains(indices.astype(np.uint16)[:, :, None], variant, **kw)
        assert again.pair_shape == (*indices.shape[1:], 1)
        np.testing.assert_array_equal(again.states, got.states)


@SETTINGS
@given(index_columns())
def test_chain_invariants(data):
    variant, indices = data
    top = masi_fast.impossible_index(variant)
    raw = masi_fast.qtc_chains(indices, variant, validate=False, collapse=False)
    for validate, collapse in OPTIONS:
        ch = masi_fast.qtc_chains(indices, variant, validate=validate, collapse=collapse)
        assert len(ch) == indices.shape[1]
        for p in range(len(ch)):
            span = ch.span(p)
            s, f, l = ch.states[span], ch.first[span], ch.last[span]
            real = np.flatnonzero(indices[:, p] != top)
            if real.size == 0:
                assert s.size == 0
                continue
            # Steps covered, in order, exactly from the first to the last real step.
            covered = ~ch.inserted[span]
            assert f[covered][0] == real[0] and l[covered][-1] == real[-1]
            np.testing.assert_array_equal(f[covered][1:], l[covered][:-1] + 1)
            # Expanding the covered states over their steps gives back the per-step states.
            np.testing.assert_array_equal(
                np.repeat(s[covered], l[covered] - f[covered] + 1),
                indices[real[0] : real[-1] + 1, p],
            )
            want = _runs(raw.chain(p)) if collapse else raw.chain(p)
            np.testing.assert_array_equal(s[covered], want)
            if collapse:
                assert (s[covered][1:] != s[covered][:-1]).all()
            # An inserted state sits just before a covered state, at its first step.
            ins = np.flatnonzero(ch.inserted[span])
            assert (~ch.inserted[span][ins + 1]).all()
            np.testing.assert_array_equal(f[ins], f[ins + 1])
            if not validate:
                assert ins.size == 0
        if validate:
            assert ch.is_valid().all()
    assert raw.inserted.sum() == 0


def _runs(states: np.ndarray) -> np.ndarray:
    keep = np.ones(len(states), dtype=bool)
    keep[1:] = states[1:] != states[:-1]
    return states[keep]


@settings(max_examples=60, deadline=None)
@given(scenes(max_t=12, max_n=4), st.sampled_from(ALL_VARIANTS), DEFINITIONS, thresholds)
def test_chains_of_scenes_match_reference(tracks, variant, definition, threshold):
    # NaN gaps, static agents, coincident agents, one agent, empty scenes.
    kw = {"definition": definition, "threshold": threshold}
    idx = masi_fast.encode_qtc_indices(tracks, variant, **kw)
    if variant == "bc":
        want_idx = rc.state_index(rc.encode_bc(tracks, **kw), "bc")
    else:
        want_idx = ref.encode_qtc_indices(tracks, variant, **kw)
    np.testing.assert_array_equal(idx, want_idx)
    for validate, collapse in OPTIONS:
        got = masi_fast.qtc_chains(idx, variant, validate=validate, collapse=collapse)
        assert got.pair_shape == tracks.shape[1:2] * 2
        assert_same_chains(
            got, rc.qtc_chains(want_idx, variant, validate=validate, collapse=collapse)
        )
        assert got.lengths.shape == got.pair_shape
        n = tracks.shape[1]
        assert all(got.lengths[k, k] == 0 for k in range(n))  # the diagonal


def test_chain_example_by_hand():
    # QTC_B of one pair over 9 steps: -- -- +- gap gap +- 00 end; validation puts 0- between
    # -- and +- (q1 cannot jump), not across the gap.
    i = {"--": 0, "0-": 3, "00": 4, "+-": 6, "X": 9}
    col = [i[s] for s in ["X", "--", "--", "+-", "X", "X", "+-", "00", "X"]]
    ch = masi_fast.qtc_chains(col, "b")
    assert ch.pair_shape == () and len(ch) == 1
    assert masi_fast.state_strings(ch.chain(), "b") == [
        "-,-",
        "0,-",
        "+,-",
        "impossible",
        "+,-",
        "0,0",
    ]
    assert ch.first.tolist() == [1, 3, 3, 4, 6, 7]
    assert ch.last.tolist() == [2, 2, 3, 5, 6, 7]
    assert ch.inserted.tolist() == [False, True, False, False, False, False]
    first, last = ch.times(np.arange(9) * 0.4)
    np.testing.assert_allclose(first, [0.4, 1.2, 1.2, 1.6, 2.4, 2.8])
    assert ch.is_valid()
    raw = masi_fast.qtc_chains(col, "b", validate=False, collapse=False)
    assert raw.chain().tolist() == [0, 0, 6, 9, 9, 6, 4] and not raw.is_valid()


def test_chains_api_on_all_pairs():
    tracks = np.array(
        [
            [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]],
            [[1.0, 0.0], [4.0, 0.0], [0.0, 3.0]],
            [[2.0, 0.0], [4.0, 1.0], [np.nan, np.nan]],
            [[3.0, 0.0], [4.0, 2.0], [0.0, 2.0]],
            [[3.5, 0.0], [4.0, 3.0], [0.0, 1.0]],
        ]
    )
    idx = masi_fast.encode_qtc_indices(tracks, "c1")
    ch = masi_fast.qtc_chains(idx, "c1")
    assert ch.pair_shape == (3, 3) and len(ch) == 9
    np.testing.assert_array_equal(ch.chain(0, 1), ch.chain(-3, -2))
    np.testing.assert_array_equal(ch.chain(1, 2), ch.states[ch.span(1, 2)])
    assert ch.symbols().shape == (len(ch.states), 4)
    # Agent 2 is missing at step 2: the motions into steps 2 and 3 are impossible, one state
    # covering both, then its pairs go on.
    gap = ch.span(0, 2).start + np.flatnonzero(ch.chain(0, 2) == 81)
    assert gap.size == 1 and (ch.first[gap], ch.last[gap]) == (2, 3)
    assert ch.last[ch.span(0, 2)][-1] == 4
    with pytest.raises(ValueError, match="2 indices"):
        ch.chain(0)
    with pytest.raises(IndexError, match="outside pair_shape"):
        ch.chain(0, 3)


def test_chains_of_empty_inputs():
    for shape in [(0,), (5, 0), (0, 3), (0, 2, 2), (4, 1, 1)]:
        ch = masi_fast.qtc_chains(np.full(shape, 81, dtype=np.uint16), "c1")
        assert ch.states.size == 0 and ch.offsets.tolist() == [0] * (len(ch) + 1)
        assert ch.is_valid().shape == ch.pair_shape


# --- writers ---------------------------------------------------------------------------------


def test_write_chains_csv_and_json(tmp_path):
    tracks = np.array(
        [
            [[0.0, 0.0], [5.0, 0.0]],
            [[1.0, 0.0], [5.0, 0.0]],
            [[1.0, 0.0], [4.0, 0.0]],
            [[4.0, 0.0], [4.5, 0.0]],
        ]
    )
    idx = masi_fast.encode_qtc_indices(tracks, "bc", definition="qsrlib", distance_threshold=1.0)
    ch = masi_fast.qtc_chains(idx, "bc")
    times = np.array([0.0, 0.5, 1.0, 1.5])
    ids = ["anna", "bob"]
    rows = list(
        csv.DictReader(
            masi_fast.write_chains(tmp_path / "c.csv", ch, ids=ids, timestamps=times).open()
        )
    )
    assert [r["k"] for r in rows] == ["anna"] * ch.lengths[0, 1] + ["bob"] * ch.lengths[1, 0]
    assert [int(r["index"]) for r in rows] == ch.states.tolist()
    assert [int(r["position"]) for r in rows][: ch.lengths[0, 1]] == list(
        range(1, ch.lengths[0, 1] + 1)
    )
    # By hand: anna approaches (-0, far: B), bob approaches (0-, B; 00 inserted: the nonzero
    # symbol moves), then anna runs in and bob backs off, 0.5 m apart (-+00, C; 0- -> -+ jumps
    # in q2 and swaps, so 0000 is inserted).
    assert masi_fast.state_strings(ch.chain(0, 1), "bc") == [
        "-,0",
        "0,0",
        "0,-",
        "0,0,0,0",
        "-,+,0,0",
    ]
    q = [tuple(r[f"q{i}"] for i in range(1, 5)) for r in rows[:5]]
    assert q == [
        ("-1", "0", "", ""),
        ("0", "0", "", ""),
        ("0", "-1", "", ""),
        ("0", "0", "0", "0"),
        ("-1", "1", "0", "0"),
    ]
    assert [r["inserted"] for r in rows[:5]] == ["0", "1", "0", "1", "0"]
    assert [r["first_frame"] for r in rows[:5]] == ["1", "2", "2", "3", "3"]
    assert [r["last_time_s"] for r in rows[:5]] == [
        "0.500000",
        "0.500000",
        "1.000000",
        "1.000000",
        "1.500000",
    ]
    doc = json.loads(masi_fast.write_chains(tmp_path / "c.json", ch, ids=ids).read_text())
    assert doc["variant"] == "bc" and doc["validate"] and doc["collapse"]
    recs = doc["chains"]
    assert [(r["k"], r["l"]) for r in recs] == [("anna", "bob"), ("bob", "anna")]
    assert recs[0]["indices"] == ch.chain(0, 1).tolist()
    assert recs[0]["states"] == masi_fast.state_strings(ch.chain(0, 1), "bc")
    assert "first_time_s" not in recs[0]
    # Listed pairs need their agent columns.
    sub = masi_fast.qtc_chains(idx[:, 0, 1:], "bc")
    with pytest.raises(ValueError, match="pass pairs"):
        masi_fast.write_chains(tmp_path / "s.json", sub)
    recs = masi_fast.chain_records(sub, ids=ids, pairs=[[0, 1]])
    assert recs[0]["indices"] == ch.chain(0, 1).tolist()
    with pytest.raises(ValueError, match=r"\.csv or \.json"):
        masi_fast.write_chains(tmp_path / "c.txt", ch)
    assert not list(tmp_path.glob(".*.tmp"))


# --- bad input -------------------------------------------------------------------------------


def _two_walkers():
    """A scene of two agents walking side by side and its samples (R = 2 m, 2 + 1 steps)."""
    tracks = np.zeros((6, 2, 2))
    tracks[:, :, 0] = np.arange(6)[:, None] * 0.5
    tracks[:, 1, 1] = 1.0
    return tracks, masi_fast.build_samples(tracks, 2.0, 2, 1)


def _uint16_with_95_at_1_1_0() -> np.ndarray:
    a = np.full((3, 2, 2), 90, np.uint16)
    a[1, 1, 0] = 95
    return a


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda: masi_fast.qtc_chains([0.5, 1], "b"), TypeError, "whole numbers"),
        (lambda: masi_fast.qtc_chains(["a"], "b"), TypeError, "integer array"),
        (lambda: masi_fast.qtc_chains([0, 10], "b"), ValueError, r"indices\[1\] = 10 is outside"),
        (lambda: masi_fast.qtc_chains([-1], "b"), ValueError, r"the b dictionary \(0..9\)"),
        # uint16 (read in place) was told a position of the flattened pairs: [1, 2]
        (
            lambda: masi_fast.qtc_chains(_uint16_with_95_at_1_1_0(), "bc"),
            ValueError,
            r"indices\[1, 1, 0\] = 95 is outside the bc dictionary \(0..90\)",
        ),
        (lambda: masi_fast.qtc_chains(3, "b"), ValueError, "step axis"),
        (lambda: masi_fast.qtc_chains([0], "c3"), ValueError, "variant must be one of"),
        (lambda: masi_fast.qtc_chains([0], "b", validate=1), TypeError, "validate must be"),
        (lambda: masi_fast.qtc_chains([0], "b", collapse="no"), TypeError, "collapse must"),
        (
            lambda: masi_fast.qtc_chains(np.array([91], dtype=np.uint16), "bc"),
            ValueError,
            "outside the bc dictionary",
        ),
        (
            lambda: masi_fast.encode_qtc(np.zeros((2, 2, 2)), "bc", distance_threshold=-1),
            ValueError,
            "distance_threshold must be a finite number >= 0",
        ),
        (
            lambda: masi_fast.encode_qtc(np.zeros((2, 2, 2)), "bc", distance_threshold="x"),
            TypeError,
            "distance_threshold must be a real number",
        ),
        (
            lambda: masi_fast.encode_qtc(np.zeros((2, 2, 2)), "bc", pairs=[[0, 2]]),
            ValueError,
            "not an agent column",
        ),
        (lambda: masi_fast.qtc_index([[0, 0, 9, 9]]), ValueError, "found 9"),
        (lambda: masi_fast.qtc_index([[0, 0, 9, 0]], "bc"), ValueError, "invalid state"),
        (lambda: masi_fast.qtc_index([[0, 0]], "bc"), ValueError, "last axis of 4"),
        (lambda: masi_fast.legal_transitions("x"), ValueError, "variant must be one of"),
        (
            lambda: masi_fast.qtc_from_coords(np.zeros((1, 3, 2, 2)), "bc", 1.0),
            ValueError,
            "variant must be one of 'b', 'c1', 'c2'",
        ),
        (
            lambda: masi_fast.SampleIndex(*_two_walkers()).qtc_windows("bc"),
            ValueError,
            "variant must be one of 'b', 'c1', 'c2'",
        ),
    ],
)
def test_bad_input(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_chain_records_refuse_negative_columns_and_short_timestamps():
    from masi_fast.chains import chain_records

    tracks = np.zeros((4, 3, 2))
    tracks[:, 1, 0] = [1.0, 2.0, 3.0, 4.0]
    ch = masi_fast.qtc_chains(masi_fast.encode_qtc_indices(tracks, pairs=[[0, 1]]), "c1")
    assert chain_records(ch, pairs=[[0, 1]], ids=["a", "b", "c"])[0]["l"] == "b"
    with pytest.raises(ValueError, match="agent columns >= 0, got -1"):  # was agent 'c'
        chain_records(ch, pairs=[[0, -1]], ids=["a", "b", "c"])
    with pytest.raises(ValueError, match="one time per step of the scene"):  # was IndexError
        chain_records(ch, pairs=[[0, 1]], timestamps=[0.0, 1.0])
    got = chain_records(ch, pairs=[[0, 1]], timestamps=[0.0, 0.5, 1.0, 1.5])
    assert got[0]["first_time_s"][0] == 0.5 * got[0]["first_frame"][0]


def test_raw_bindings_refuse_what_the_wrappers_check():
    from masi_fast import _masi_fast as rs

    tracks = np.zeros((2, 2, 2))
    with pytest.raises(ValueError, match=r"pairs\[0, 1\] = 2 is not an agent column"):
        rs.encode(tracks, np.array([[0, 2]]), "bc", "paper", 0.0, 0.0, 1.0, True)
    with pytest.raises(masi_fast.ShapeError, match=r"tracks must have shape \(T, N, 2\)"):
        rs.encode(np.zeros((2, 2, 3)), None, "c1", "paper", 0.0, 0.0, 0.0, False)
    with pytest.raises(ValueError, match="variant must be one of 'b', 'c1', 'c2', 'bc'; got"):
        rs.encode(tracks, None, "c3", "paper", 0.0, 0.0, 0.0, False)
    with pytest.raises(ValueError, match=r"indices\[1, 0\] = 10"):
        rs.qtc_chains(np.array([[0], [10]], dtype=np.uint16), "b", True, True)
    with pytest.raises(ValueError, match="must have a last axis of 2"):
        rs.qtc_index(np.zeros((3, 4), dtype=np.int8), "b")
    index = masi_fast.SampleIndex(*_two_walkers())
    with pytest.raises(ValueError, match="variant must be one of 'b', 'c1', 'c2'; got 'bc'"):
        rs.SampleIndex.qtc_windows(index, np.arange(len(index)), "bc", "paper", 0.0, 0.0)


# --- the masi command ------------------------------------------------------------------------


def test_encode_command_writes_chains(tmp_path, capsys):
    from masi_model.cli import main

    scene = tmp_path / "scene.csv"
    lines = ["# fps = 2.5", "frame,agent_id,x,y"]
    for f in range(6):
        lines += [f"{f},a,{0.5 * f},0", f"{f},b,4,{0.3 * f}"]
    scene.write_text("\n".join(lines) + "\n")
    tracks = masi_fast.load_csv(scene).tracks
    out = tmp_path / "q.csv"
    argv = ["encode", str(scene), str(out), "--variant", "bc", "--definition", "qsrlib"]
    assert main([*argv, "--distance-threshold", "3.5", "--chains", "--no-collapse"]) == 0
    assert "chains of 2 pairs" in capsys.readouterr().out
    idx = masi_fast.encode_qtc_indices(tracks, "bc", definition="qsrlib", distance_threshold=3.5)
    want = masi_fast.qtc_chains(idx, "bc", collapse=False)
    with (tmp_path / "q.chains.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["index"]) for r in rows] == want.states.tolist()
    # Raw states: B (far) rows leave q3, q4 empty.
    with out.open() as fh:
        raw = list(csv.DictReader(fh))
    far = idx[1:, 0, 1] < 9
    assert far.any() and (~far).any()
    assert [r["q3"] == "" for r in raw if r["k"] == "a"] == far.tolist()
    assert main([*argv[:2], str(tmp_path / "q.npz"), "--chains", "--no-validate"]) == 0
    doc = json.loads((tmp_path / "q.chains.json").read_text())
    assert doc["variant"] == "c1" and not doc["validate"] and doc["collapse"]
    c1 = masi_fast.qtc_chains(masi_fast.encode_qtc_indices(tracks), "c1", validate=False)
    assert [r["indices"] for r in doc["chains"]] == [
        c1.chain(0, 1).tolist(),
        c1.chain(1, 0).tolist(),
    ]
    assert doc["chains"][0]["first_time_s"][0] == pytest.approx(0.4)


# --- exact ties (README, "State chains") -------------------------------------------------------


def test_exact_ties_from_the_readme():
    encoders = [
        lambda tr, **kw: masi_fast.encode_qtc(tr, "c1", definition="qsrlib", **kw),
        # QTC_BC within its distance threshold is the C1 state.
        lambda tr, **kw: masi_fast.encode_qtc(
            tr, "bc", definition="qsrlib", distance_threshold=5.0, **kw
        ),
        lambda tr, **kw: ref.encode_qtc(tr, "c1", definition="qsrlib", **kw),
        lambda tr, **kw: rc.encode_bc(tr, definition="qsrlib", distance_threshold=5.0, **kw),
    ]
    # 1. Both agents stand still, threshold 0: v = 0 exactly, so every symbol is 0.
    still = np.array([[[0.1, 0.1], [0.2, 0.2]], [[0.1, 0.1], [0.2, 0.2]]])
    for encode in encoders:
        sym = encode(still)
        assert sym[1, 0, 1].tolist() == sym[1, 1, 0].tolist() == [0, 0, 0, 0]
    # 2. k moves (0, 0) -> (1, 2), l stands at (4, 3): along the line (1*4 + 2*3) / 5 = 2
    # exactly, sideways (1*3 - 2*4) / 5 = -1. At threshold 2 neither is beyond it.
    step = np.array([[[0.0, 0.0], [4.0, 3.0]], [[1.0, 2.0], [4.0, 3.0]]])
    for encode in encoders:
        assert encode(step, threshold=2.0)[1, 0, 1].tolist() == [0, 0, 0, 0]
        assert encode(step, threshold=1.999)[1, 0, 1].tolist() == [-1, 0, 0, 0]
        assert encode(step, threshold=0.999)[1, 0, 1].tolist() == [-1, 0, -1, 0]


def test_records_name_huge_columns_without_listing_every_agent():
    """Without ids a column is named by its number, made for the columns used: a pair with
    column 2**40 made a list of 2**40 names (hours, terabytes)."""
    chains = masi_fast.qtc_chains(np.array([[81, 81], [3, 4], [3, 4]]), "c1")
    records = masi_fast.chain_records(chains, pairs=np.array([[0, 1], [1, 2**40]]))
    assert [(r["k"], r["l"]) for r in records] == [("0", "1"), ("1", str(2**40))]


def test_a_pair_is_integers_not_truncated_floats_or_text():
    chains = masi_fast.qtc_chains(
        np.array([[81, 0, 1], [0, 81, 2], [5, 5, 81]])[None].repeat(3, 0), "c1"
    )
    assert chains.chain(np.int64(1), 2).tolist() == [2]
    for pair in ((0.9, 1.7), (True, 2), ("2", 1), (np.nan, 0)):
        with pytest.raises(TypeError, match="a pair's indices must be integers"):
            chains.chain(*pair)
