"""Property tests: the Rust sample/window kernels against the O(N^2) reference on random scenes
with gaps, static objects, stationary agents, coincident points, ties, one agent and none."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from masi_fast import (
    build_samples,
    coord_windows,
    qtc_from_coords,
    qtc_windows,
    velocity_states,
)
from masi_fast.reference import cluster as ref

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def scenes(draw):
    """Tracks on a 0.5 m lattice (ties and points at exactly R), random gaps, some agents
    frozen in place, optional static objects, and window parameters that fit the scene."""
    n_steps = draw(st.integers(2, 12))
    n = draw(st.integers(0, 8))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    lattice = draw(st.booleans())
    if lattice:
        tracks = rng.integers(-6, 7, (n_steps, n, 2)) * 0.5
    else:
        tracks = np.cumsum(rng.normal(0, 0.4, (n_steps, n, 2)), axis=0) + rng.uniform(-2, 2, (n, 2))
    frozen = rng.random(n) < 0.25
    tracks[:, frozen] = tracks[:1, frozen]
    gaps = rng.random((n_steps, n)) < draw(st.sampled_from([0.0, 0.1, 0.3]))
    tracks[gaps] = np.nan
    half = rng.random((n_steps, n)) < 0.05  # half-missing points count as absent
    tracks[half, 1] = np.nan
    static = rng.random(n) < 0.2
    history = draw(st.integers(1, max(1, n_steps - 1)))
    future = draw(st.integers(1, n_steps - history))
    kwargs = {
        "stride": draw(st.integers(1, 3)),
        "max_members": draw(st.one_of(st.none(), st.integers(1, 4))),
        "membership": draw(st.sampled_from(["history", "window"])),
        "static": static,
    }
    radius = draw(st.sampled_from([0.5, 1.0, 1.5, 2.3]))
    return tracks, radius, history, future, kwargs


@SETTINGS
@given(scenes())
def test_samples_match_reference(scene):
    tracks, radius, history, future, kwargs = scene
    got = build_samples(tracks, radius, history, future, **kwargs)
    want = ref.build_samples(tracks, radius, history, future, **kwargs)
    np.testing.assert_array_equal(got.ego, want.ego)
    np.testing.assert_array_equal(got.start, want.start)
    np.testing.assert_array_equal(got.members, want.members)
    assert got.n_members == want.n_members >= 1
    # Invariants of the definition, checked directly.
    assert not kwargs["static"][got.ego].any()
    assert (got.start % kwargs["stride"] == 0).all()
    order = np.lexsort((got.ego, got.start))
    np.testing.assert_array_equal(order, np.arange(len(got)))
    for row, e in zip(got.members, got.ego, strict=True):
        real = row[row >= 0]
        assert e not in real and len(set(real.tolist())) == len(real)
        assert (row[len(real) :] == -1).all()  # padding only at the end


@SETTINGS
@given(
    scenes(),
    st.sampled_from(["b", "c1", "c2"]),
    st.sampled_from(["paper", "qsrlib"]),
    # On the 0.5 m lattice, thresholds of 0.25 and 0.5 m hit exact ties.
    st.sampled_from([0.0, 0.25, 0.5]),
    st.sampled_from([0.0, 0.3]),
)
def test_windows_match_reference(scene, variant, definition, threshold, angle_threshold):
    tracks, radius, history, future, kwargs = scene
    opts = {"definition": definition, "threshold": threshold, "angle_threshold": angle_threshold}
    s = build_samples(tracks, radius, history, future, **kwargs)
    c = coord_windows(tracks, s)
    np.testing.assert_array_equal(c, ref.coord_windows(tracks, s))
    q = qtc_windows(tracks, s, variant, **opts)
    np.testing.assert_array_equal(q, ref.qtc_windows(tracks, s, variant, **opts))
    # The contract: future labels are exactly qtc_from_coords of the relative coordinates.
    f = qtc_from_coords(c[:, history - 1 :], variant, radius, **opts)
    np.testing.assert_array_equal(q[:, history:], f)
    if len(s):
        rows = np.random.default_rng(0).integers(0, len(s), 5)
        np.testing.assert_array_equal(qtc_windows(tracks, s, variant, rows=rows, **opts), q[rows])


def test_thresholds_change_the_window_labels():
    """The thresholds reach the window kernel: on slow motion they turn symbols into 0."""
    rng = np.random.default_rng(5)
    tracks = np.cumsum(rng.normal(0, 0.05, (20, 6, 2)), axis=0) + rng.uniform(0, 2, (6, 2))
    s = build_samples(tracks, 3.0, 4, 3)
    plain = qtc_windows(tracks, s, "c2")
    for opts in ({"threshold": 0.05}, {"angle_threshold": 0.5}):
        q = qtc_windows(tracks, s, "c2", **opts)
        assert (q != plain).mean() > 0.05, opts
        np.testing.assert_array_equal(q, ref.qtc_windows(tracks, s, "c2", **opts))


@SETTINGS
@given(
    st.integers(0, 4),
    st.integers(1, 6),
    st.integers(1, 5),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["c1", "c2"]),
    st.floats(0.0, 0.3),
)
def test_qtc_from_coords_matches_reference(b, t, slots, seed, variant, threshold):
    rng = np.random.default_rng(seed)
    coords = rng.integers(-3, 4, (b, t, slots, 2)) * 0.5
    coords[rng.random((b, t, slots)) < 0.15] = np.nan
    got = qtc_from_coords(coords, variant, 1.5, threshold=threshold)
    want = ref.qtc_from_coords(coords, variant, 1.5, threshold=threshold)
    assert got.shape == (b, t - 1, slots - 1) and got.dtype == np.uint16
    np.testing.assert_array_equal(got, want)


@SETTINGS
@given(
    st.integers(0, 4),
    st.integers(1, 5),
    st.integers(0, 4),
    st.integers(1, 5),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["c1", "c2"]),
    st.sampled_from(["paper", "qsrlib"]),
    st.floats(0.0, 0.3),
)
def test_velocity_states_match_reference(
    b, history, extra, slots, seed, variant, definition, threshold
):
    """Constant velocity's states (the velocity skip's prior) equal the pure-Python twin: a
    coarse lattice makes stationary series and coincident points common, NaN gaps make
    series that appear, vanish or miss the step before; one agent (slots 1), no samples (b
    0), a history of one step and windows longer than the history included."""
    rng = np.random.default_rng(seed)
    windows = rng.integers(-3, 4, (b, history + extra, slots, 2)) * 0.5
    windows[rng.random(windows.shape[:3]) < 0.2] = np.nan
    future = int(rng.integers(0, 6))
    kw = {"definition": definition, "threshold": threshold}
    got = velocity_states(windows, history, future, variant, 1.5, **kw)
    want = ref.velocity_states(windows, history, future, variant, 1.5, **kw)
    assert got.shape == (b, future, slots - 1) and got.dtype == np.uint16
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(
    "options",
    [{}, {"definition": "qsrlib", "threshold": 0.05, "angle_threshold": 0.1}],
)
def test_velocity_states_are_the_labels_of_the_extrapolated_coordinates(options):
    """The kernel equals masi_model's own route (extrapolate, then the true labels' rule)
    on random-walk windows with whole-point gaps and half-missing points (x or y alone NaN),
    enough samples for the kernel's parallel split, at float32-rounded coordinates."""
    pytest.importorskip("torch")
    from masi_model.evaluation.baselines import extrapolate
    from masi_model.evaluation.labels import QtcOptions
    from masi_model.evaluation.scoring import coords_to_labels

    rng = np.random.default_rng(3)
    windows = np.cumsum(rng.normal(0, 0.37, (300, 9, 6, 2)), axis=1)
    windows[rng.random((300, 9, 6)) < 0.15] = np.nan
    windows[..., 0][rng.random((300, 9, 6)) < 0.03] = np.nan  # x alone missing
    windows[..., 1][rng.random((300, 9, 6)) < 0.03] = np.nan  # y alone missing
    hist = windows[:, :5].astype(np.float32)
    mask = ~np.isnan(hist[..., 0])
    pred = extrapolate(hist.astype(np.float64), mask, 7)
    opts = QtcOptions(**options)
    for variant in ("c1", "c2"):
        want = coords_to_labels(hist[:, -1], mask[:, -1], pred, mask, variant, 3.0, opts)
        got = velocity_states(windows, 5, 7, variant, 3.0, **options)
        np.testing.assert_array_equal(got, want)
        assert (got != 3 ** (4 if variant == "c1" else 6)).mean() > 0.3  # real states


def test_velocity_states_refuse_bad_input():
    ok = np.zeros((2, 3, 2, 2))
    with pytest.raises(ValueError, match=r"windows must have shape \(B, T >= history = 4"):
        velocity_states(ok, 4, 2, "c1", 1.0)
    with pytest.raises(TypeError, match="windows must be a real float array"):
        velocity_states(ok.astype(str), 2, 2, "c1", 1.0)
    with pytest.raises(ValueError, match="found inf"):
        velocity_states(np.full((1, 2, 2, 2), np.inf), 2, 2, "c1", 1.0)
    with pytest.raises(ValueError, match="history must be >= 1"):
        velocity_states(ok, 0, 2, "c1", 1.0)
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        velocity_states(ok, 2, 2, "c1", 0.0)
    with pytest.raises(ValueError, match="variant"):
        velocity_states(ok, 2, 2, "c3", 1.0)
    for future in (2**40, 2**63 + 1):  # too long for memory, or its size overflows
        with pytest.raises(MemoryError, match="velocity_states"):
            velocity_states(ok, 2, future, "c1", 1.0)


def test_reference_never_calls_the_extension(monkeypatch):
    """The oracle must not depend on the code under test: with every function of the compiled
    extension replaced by one that fails, the reference still gives the Rust answers."""
    from masi_fast import _masi_fast as rs

    rng = np.random.default_rng(7)
    tracks = np.cumsum(rng.normal(0, 0.3, (9, 5, 2)), axis=0)
    tracks[3, 2] = np.nan
    s = build_samples(tracks, 1.5, 3, 2)
    want = (coord_windows(tracks, s), qtc_windows(tracks, s, "c2"))
    want_cv = velocity_states(want[0], 3, 2, "c1", 1.5)
    assert len(s) > 0 and (want[1] != 3**6).any()  # real states, not only impossible ones

    def boom(*args, **kwargs):
        raise AssertionError("the reference called the Rust extension")

    for name in dir(rs):
        if callable(getattr(rs, name)) and not name.startswith("_"):
            monkeypatch.setattr(rs, name, boom)
    r = ref.build_samples(tracks, 1.5, 3, 2)
    np.testing.assert_array_equal(r.members, s.members)
    np.testing.assert_array_equal(ref.coord_windows(tracks, r), want[0])
    np.testing.assert_array_equal(ref.qtc_windows(tracks, r, "c2"), want[1])
    np.testing.assert_array_equal(ref.velocity_states(want[0], 3, 2, "c1", 1.5), want_cv)
