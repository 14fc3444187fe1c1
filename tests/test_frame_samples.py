"""The online samples (frame_samples: the window ending at the last step, no future) against
the reference on random scenes, and against the offline samples of the same window."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import masi_fast
from masi_fast import SampleIndex, build_samples, frame_samples
from masi_fast.reference import cluster as ref

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def buffers(draw):
    """A buffer of steps on a 0.5 m lattice (ties, points at exactly R) or random walks, with
    gaps, frozen agents, static objects, optional ego flags; one agent and none included."""
    n_steps = draw(st.integers(1, 8))
    n = draw(st.integers(0, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        tracks = rng.integers(-6, 7, (n_steps, n, 2)) * 0.5
    else:
        tracks = np.cumsum(rng.normal(0, 0.4, (n_steps, n, 2)), axis=0) + rng.uniform(-2, 2, (n, 2))
    frozen = rng.random(n) < 0.25
    tracks[:, frozen] = tracks[:1, frozen]
    tracks[rng.random((n_steps, n)) < draw(st.sampled_from([0.0, 0.1, 0.3]))] = np.nan
    static = rng.random(n) < 0.2
    egos = rng.random(n) < 0.7 if draw(st.booleans()) else None
    history = draw(st.integers(1, n_steps))
    max_members = draw(st.one_of(st.none(), st.integers(1, 4)))
    radius = draw(st.sampled_from([0.5, 1.0, 1.5, 2.3]))
    return tracks, radius, history, {"max_members": max_members, "static": static, "egos": egos}


@SETTINGS
@given(buffers())
def test_frame_samples_match_reference(buf):
    tracks, radius, history, kwargs = buf
    got = frame_samples(tracks, radius, history, **kwargs)
    want = ref.frame_samples(tracks, radius, history, **kwargs)
    np.testing.assert_array_equal(got.ego, want.ego)
    np.testing.assert_array_equal(got.start, want.start)
    np.testing.assert_array_equal(got.members, want.members)
    assert got.future == 0 and got.window == history and got.n_steps == len(tracks)
    assert (got.start == len(tracks) - history).all()
    may_lead = ~kwargs["static"] if kwargs["egos"] is None else kwargs["egos"]
    assert may_lead[got.ego].all()
    # Every ego is present throughout the window.
    window = tracks[len(tracks) - history :, got.ego, 0]
    assert not np.isnan(window).any()


@SETTINGS
@given(buffers(), st.sampled_from(["c1", "c2"]))
def test_frame_windows_match_reference(buf, variant):
    """SampleIndex takes the future-less samples: (B, history, ...) windows as the reference."""
    tracks, radius, history, kwargs = buf
    s = frame_samples(tracks, radius, history, **kwargs)
    index = SampleIndex(tracks, s)
    coords = index.coord_windows()
    assert coords.shape == (len(s), history, 1 + s.n_members, 2)
    np.testing.assert_array_equal(coords, ref.coord_windows(tracks, s))
    np.testing.assert_array_equal(index.qtc_windows(variant), ref.qtc_windows(tracks, s, variant))


@SETTINGS
@given(buffers(), st.integers(1, 4))
def test_frame_samples_are_the_offline_samples_of_the_window(buf, future):
    """Append `future` steps: every offline sample of the window ending at the buffer's last
    step is an online sample with the same members and the same history windows."""
    tracks, radius, history, kwargs = buf
    n = tracks.shape[1]
    rng = np.random.default_rng(7)
    tail = rng.normal(0, 0.3, (future, n, 2)) + tracks[-1]
    tail[:, np.isnan(tracks[-1, :, 0])] = np.nan
    scene = np.concatenate([tracks, tail])
    n_star = kwargs["max_members"] or 3
    offline = build_samples(
        scene, radius, history, future, max_members=n_star, static=kwargs["static"]
    )
    online = frame_samples(tracks, radius, history, max_members=n_star, static=kwargs["static"])
    start = len(tracks) - history
    rows = np.flatnonzero(offline.start == start)
    pos = {int(e): i for i, e in enumerate(online.ego)}
    assert set(offline.ego[rows].tolist()) <= set(pos)
    if not len(rows):
        return
    at = np.array([pos[int(e)] for e in offline.ego[rows]])
    np.testing.assert_array_equal(online.members[at], offline.members[rows])
    off_c = SampleIndex(scene, offline).coord_windows(rows)[:, :history]
    np.testing.assert_array_equal(SampleIndex(tracks, online).coord_windows(at), off_c)
    off_q = SampleIndex(scene, offline).qtc_windows("c1", rows=rows)[:, :history]
    np.testing.assert_array_equal(SampleIndex(tracks, online).qtc_windows("c1", rows=at), off_q)


def test_frame_samples_bad_input_is_a_clear_error():
    tracks = np.zeros((3, 2, 2))
    with pytest.raises(ValueError, match="history = 4 steps is longer than the buffer"):
        frame_samples(tracks, 1.0, 4)
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        frame_samples(tracks, 0.0, 2)
    with pytest.raises(ValueError, match="history must be >= 1"):
        frame_samples(tracks, 1.0, 0)
    with pytest.raises(TypeError, match="egos must be a bool array"):
        frame_samples(tracks, 1.0, 2, egos=[1, 0])
    with pytest.raises(ValueError, match=r"egos must have shape \(N,\) = \(2,\)"):
        frame_samples(tracks, 1.0, 2, egos=np.ones(3, bool))
    with pytest.raises(ValueError, match="tracks"):
        frame_samples(np.zeros((3, 2)), 1.0, 2)
    with pytest.raises(ValueError, match="max_members must be >= 1"):
        frame_samples(tracks, 1.0, 2, max_members=0)
    # A static object named as an ego leads a cluster; by default it never does.
    s = frame_samples(tracks, 1.0, 2, static=[True, False])
    assert s.ego.tolist() == [1] and s.members.tolist() == [[0]]
    s = frame_samples(tracks, 1.0, 2, static=[True, False], egos=np.array([True, False]))
    assert s.ego.tolist() == [0] and s.members.tolist() == [[1]]
    assert masi_fast.frame_samples is frame_samples
