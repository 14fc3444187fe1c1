"""Samples, clusters and window arrays on scenes worked out by hand, and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import masi_fast
from masi_fast import build_samples, coord_windows, qtc_from_coords, qtc_windows
from masi_fast.reference import cluster as ref

IMP1 = masi_fast.impossible_index("c1")  # 81
STILL = 40  # C1 index of (0, 0, 0, 0)


def hand_scene() -> tuple[np.ndarray, np.ndarray]:
    """6 steps, R = 1: 0 at the origin, 1 at (0.5, 0), 2 far away until it steps to (0, 0.8)
    at step 3, 3 a static object at (0, -1) (distance exactly R from 0)."""
    t = np.zeros((6, 4, 2))
    t[:, 1] = (0.5, 0.0)
    t[:3, 2] = (3.0, 0.0)
    t[3:, 2] = (0.0, 0.8)
    t[:, 3] = (0.0, -1.0)
    return t, np.array([False, False, False, True])


def test_hand_scene_history_membership():
    tracks, static = hand_scene()
    s = build_samples(tracks, 1.0, 2, 2, static=static)
    # Windows of 4 steps in 6: starts 0, 1, 2; egos 0, 1, 2 (3 is static) -> 9 samples.
    assert len(s) == 9
    assert s.start.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2]
    assert s.ego.tolist() == [0, 1, 2] * 3
    assert s.n_members == 3 and s.window == 4 and s.n_steps == 6
    assert s.members.tolist() == [
        [1, 3, -1],
        [0, -1, -1],
        [-1, -1, -1],
        [1, 3, -1],
        [0, -1, -1],
        [-1, -1, -1],
        # Start 2: history steps 2, 3; ordered by distance at step 3.
        [1, 2, 3],
        [0, 2, -1],
        [0, 1, -1],
    ]
    assert s.ego.dtype == s.start.dtype == s.members.dtype == np.int64


def test_a_pair_exactly_r_apart_across_the_zero_cell_edge_is_a_cluster():
    """-4e-17 and R rounded into grid cells two apart: the kernel missed the pair (the
    reference found it)."""
    tracks = np.array([[[5.0, -4e-17], [5.0, 1.2]]] * 2)
    got = build_samples(tracks, 1.2, 1, 1)
    want = ref.build_samples(tracks, 1.2, 1, 1)
    assert got.members.tolist() == want.members.tolist() == [[1], [0]]
    online = masi_fast.frame_samples(tracks, 1.2, 1)
    assert online.members.tolist() == [[1], [0]]


def test_hand_scene_window_membership_stride_and_cap():
    tracks, static = hand_scene()
    s = build_samples(tracks, 1.0, 2, 2, stride=2, membership="window", static=static)
    assert s.start.tolist() == [0, 0, 0, 2, 2, 2]
    # Start 0: agent 2 enters at step 3 (future) -> a member, ordered at step 1 (d = 3, 2.5).
    assert s.members[:3].tolist() == [[1, 3, 2], [0, 2, -1], [1, 0, -1]]
    capped = build_samples(tracks, 1.0, 2, 2, max_members=1, static=static)
    assert capped.members[:, 0].tolist() == [1, 0, -1, 1, 0, -1, 1, 0, 0]
    assert capped.n_members == 1
    big = build_samples(tracks, 1.0, 2, 2, max_members=5, static=static)
    assert big.members.shape == (9, 5) and (big.members[:, 3:] == -1).all()


def test_hand_scene_qtc_and_coords():
    tracks, static = hand_scene()
    s = build_samples(tracks, 1.0, 2, 2, static=static)
    q = qtc_windows(tracks, s, "c1")
    assert q.shape == (9, 4, 3) and q.dtype == np.uint16
    # Sample 0 (start 0, ego 0, members 1, 3, fake): step 0 impossible, then still pairs.
    assert q[0, :, 0].tolist() == [IMP1, STILL, STILL, STILL]
    assert q[0, :, 1].tolist() == [IMP1, STILL, STILL, STILL]  # at exactly R: inside
    assert (q[0, :, 2] == IMP1).all()  # fake member
    # Start 1: step 1 already has a predecessor.
    assert q[3, 0, 0] == STILL
    # Sample 6 (start 2, ego 0, member 2 second): outside R at step 2, then it steps in at 3
    # moving west and north towards the still ego: (0, -, 0, +) = 1*27 + 0*9 + 1*3 + 2 = 32.
    assert q[6, :, 1].tolist() == [IMP1, 32, STILL, STILL]
    c = coord_windows(tracks, s)
    assert c.shape == (9, 4, 4, 2) and c.dtype == np.float64
    # Relative to the ego at the last history step (the ego never moves): absolute positions.
    np.testing.assert_array_equal(c[6, :, 2], tracks[2:6, 2])
    assert np.isnan(c[0, :, 3]).all()
    # Ego 1 at (0.5, 0) is the origin of its windows.
    np.testing.assert_array_equal(c[1, :, 0], np.zeros((4, 2)))
    np.testing.assert_array_equal(c[1, 0, 1], [-0.5, 0.0])


def test_qtc_windows_future_equals_qtc_from_coords():
    rng = np.random.default_rng(3)
    tracks = np.cumsum(rng.normal(0, 0.3, (40, 12, 2)), axis=0) + rng.uniform(0, 4, (12, 2))
    tracks[rng.random((40, 12)) < 0.05] = np.nan
    s = build_samples(tracks, 2.0, 5, 4, stride=2)
    assert len(s) > 0
    for variant in ("b", "c1", "c2"):
        q = qtc_windows(tracks, s, variant)
        c = coord_windows(tracks, s)
        f = qtc_from_coords(c[:, s.history - 1 :], variant, s.radius)
        np.testing.assert_array_equal(q[:, s.history :], f)


def test_rows_select_samples():
    tracks, static = hand_scene()
    s = build_samples(tracks, 1.0, 2, 2, static=static)
    rows = np.array([6, 0, 6])
    want_q, want_c = qtc_windows(tracks, s)[rows], coord_windows(tracks, s)[rows]
    np.testing.assert_array_equal(qtc_windows(tracks, s, rows=rows), want_q)
    np.testing.assert_array_equal(coord_windows(tracks, s, rows=rows), want_c)
    assert qtc_windows(tracks, s, rows=[]).shape == (0, 4, 3)


def test_matches_reference_small_random():
    rng = np.random.default_rng(7)
    tracks = np.round(rng.uniform(0, 3, (15, 7, 2)), 1)
    tracks[rng.random((15, 7)) < 0.1] = np.nan
    static = np.zeros(7, bool)
    static[6] = True
    for membership in ("history", "window"):
        got = build_samples(tracks, 1.0, 3, 2, membership=membership, static=static)
        want = ref.build_samples(tracks, 1.0, 3, 2, membership=membership, static=static)
        for name in ("ego", "start", "members"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
        np.testing.assert_array_equal(coord_windows(tracks, got), ref.coord_windows(tracks, want))
        np.testing.assert_array_equal(
            qtc_windows(tracks, got, "c2"), ref.qtc_windows(tracks, want, "c2")
        )


def test_inputs_not_modified_and_strided_float32():
    rng = np.random.default_rng(1)
    base = rng.uniform(0, 3, (12, 5, 2))
    tracks = np.asfortranarray(base)
    copy = tracks.copy()
    s = build_samples(tracks, 1.5, 3, 3)
    qtc_windows(tracks, s)
    assert np.array_equal(tracks, copy)
    s32 = build_samples(base.astype(np.float32), 1.5, 3, 3)
    s64 = build_samples(base.astype(np.float32).astype(np.float64), 1.5, 3, 3)
    np.testing.assert_array_equal(s32.members, s64.members)


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"radius": 0.0}, ValueError, "radius"),
        ({"radius": -1.0}, ValueError, "radius"),
        ({"radius": float("nan")}, ValueError, "radius"),
        ({"history": 0}, ValueError, "history"),
        ({"future": 0}, ValueError, "future"),
        ({"history": 1.5}, TypeError, "history"),
        ({"history": 4, "future": 3}, ValueError, "longer than the scene"),
        ({"max_members": 0}, ValueError, "max_members"),
        ({"stride": 0}, ValueError, "stride"),
        ({"membership": "future"}, ValueError, "membership"),
        ({"static": np.zeros(3, bool)}, ValueError, "static"),
        ({"static": np.zeros(4) + 0.5}, TypeError, "static"),
    ],
)
def test_bad_build_arguments(kwargs, err, match):
    tracks = np.zeros((6, 4, 2))
    args = {"radius": 1.0, "history": 2, "future": 2} | kwargs
    radius, history, future = args.pop("radius"), args.pop("history"), args.pop("future")
    with pytest.raises(err, match=match):
        build_samples(tracks, radius, history, future, **args)


def test_bad_tracks_and_windows():
    with pytest.raises(ValueError, match=r"\(T, N, 2\)"):
        build_samples(np.zeros((6, 4)), 1.0, 2, 2)
    with pytest.raises(TypeError, match="dtype"):
        build_samples(np.zeros((6, 4, 2), dtype=complex), 1.0, 2, 2)
    with pytest.raises(ValueError, match="inf"):
        build_samples(np.full((6, 4, 2), np.inf), 1.0, 2, 2)
    tracks, static = hand_scene()
    s = build_samples(tracks, 1.0, 2, 2, static=static)
    with pytest.raises(TypeError, match="Samples"):
        qtc_windows(tracks, (s.ego, s.start, s.members))
    with pytest.raises(ValueError, match="rows"):
        qtc_windows(tracks, s, rows=[9])
    with pytest.raises(ValueError, match="rows"):
        coord_windows(tracks, s, rows=[-1])
    with pytest.raises(ValueError, match="variant"):
        qtc_windows(tracks, s, "c3")
    # Samples of another (shorter / narrower) scene are refused, not read out of bounds.
    with pytest.raises(ValueError, match="does not fit"):
        coord_windows(tracks[:4], s)
    with pytest.raises(ValueError, match="agent column"):
        qtc_windows(tracks[:, :2], s)
    huge = dataclasses.replace(s, start=np.full_like(s.start, 2**62))
    with pytest.raises(ValueError, match="does not fit"):
        qtc_windows(tracks, huge)
    bad_member = dataclasses.replace(s, members=np.full_like(s.members, -2))
    with pytest.raises(ValueError, match="members"):
        coord_windows(tracks, bad_member)
    with pytest.raises(ValueError, match=r"\(B, T, 1 \+ n\*, 2\)"):
        qtc_from_coords(np.zeros((2, 3, 2)), "c1", 1.0)
    with pytest.raises(ValueError, match="radius"):
        qtc_from_coords(np.zeros((2, 3, 2, 2)), "c1", 0.0)


def test_one_agent_and_empty_scene():
    one = np.zeros((5, 1, 2))
    s = build_samples(one, 1.0, 2, 1)
    assert len(s) == 3 and s.n_members == 1 and (s.members == -1).all()
    assert (qtc_windows(one, s) == IMP1).all()
    empty = np.zeros((5, 0, 2))
    e = build_samples(empty, 1.0, 2, 1)
    assert len(e) == 0 and e.members.shape == (0, 1)
    assert qtc_windows(empty, e).shape == (0, 3, 1)
    assert coord_windows(empty, e).shape == (0, 3, 2, 2)
    gone = np.full((5, 3, 2), np.nan)
    assert len(build_samples(gone, 1.0, 2, 1)) == 0


def test_absent_at_last_history_step_ordered_after_present():
    # Ego 0 at the origin; 1 and 2 close at step 0 but absent at step 1 (the last history
    # step); 3 at distance 1.5 throughout. Absentees go last, by column, whatever their
    # earlier distance (2 was the closest).
    t = np.zeros((3, 4, 2))
    t[:, 1] = (1.0, 0.0)
    t[:, 2] = (0.5, 0.0)
    t[:, 3] = (1.5, 0.0)
    t[1, 1:3] = np.nan
    s = build_samples(t, 2.0, 2, 1)
    assert s.ego.tolist() == [0, 3]  # 1 and 2 miss a step of the window
    assert s.members.tolist() == [[3, 1, 2], [0, 1, 2]]
    q = qtc_windows(t, s, "c1")
    # Absent at step 1 -> impossible at steps 1 (t-1 = 0 -> 1) and 2 (1 -> 2).
    assert (q[0, :, 1:] == IMP1).all()
    assert q[0, :, 0].tolist() == [IMP1, STILL, STILL]


def _ethucy_tracks(path) -> np.ndarray:
    """(T, N, 2) of a `frame id x y` ETH/UCY file (frames every 10), NaN where absent."""
    raw = np.loadtxt(path)
    frames, f_idx = np.unique(raw[:, 0], return_inverse=True)
    _, p_idx = np.unique(raw[:, 1], return_inverse=True)
    tracks = np.full((len(frames), p_idx.max() + 1, 2), np.nan)
    tracks[f_idx, p_idx] = raw[:, 2:4]
    return tracks


def test_real_scene_matches_reference(excerpts):
    # Frames 0-2990 of crowds_zara01 (shipped in tests/data): 286 frames with people.
    tracks = _ethucy_tracks(excerpts / "ethucy" / "crowds_zara01_excerpt.txt")
    assert tracks.shape[0] == 286
    for radius in (1.2, 3.7):
        got = build_samples(tracks, radius, 8, 12, stride=2)
        want = ref.build_samples(tracks, radius, 8, 12, stride=2)
        assert len(got) > 100
        np.testing.assert_array_equal(got.members, want.members)
        np.testing.assert_array_equal(got.ego, want.ego)
        np.testing.assert_array_equal(got.start, want.start)
        rows = np.linspace(0, len(got) - 1, 40).astype(np.int64)
        expected = ref.qtc_windows(tracks, want, "c2", rows=rows)
        np.testing.assert_array_equal(qtc_windows(tracks, got, "c2", rows=rows), expected)
        q = qtc_windows(tracks, got, "c1")
        # Real interactions exist: not everything is impossible inside the clusters.
        assert (q[:, 1:] != IMP1).mean() > 0.05
