"""Scene: validation, save/load, resample, slice, select, static objects."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import masi_fast
from masi_fast import Scene


def make(t=5, n=3, fps=2.0, **kw):
    rng = np.random.default_rng(0)
    tracks = rng.normal(size=(t, n, 2))
    return Scene(tracks=tracks, ids=[str(i) for i in range(n)], kinds=["person"] * n, fps=fps, **kw)


def test_fields_and_defaults():
    s = make()
    assert s.tracks.shape == (5, 3, 2) and s.tracks.dtype == np.float64
    assert s.ids.tolist() == ["0", "1", "2"]
    assert s.kinds.tolist() == ["person"] * 3
    np.testing.assert_array_equal(s.timestamps, np.arange(5) / 2.0)
    assert (s.n_frames, s.n_agents, s.duration_s) == (5, 3, 2.0)
    assert not s.static.any()
    assert "5 frames at 2 fps" in s.summary() and "Scene(" in repr(s)


def test_ints_become_str_ids_and_input_is_copied():
    tracks = np.zeros((2, 2, 2))
    s = Scene(tracks=tracks, ids=np.array([7, 10]), kinds=["person", "robot"], fps=1)
    assert s.ids.tolist() == ["7", "10"]
    s.tracks[0, 0] = 5.0
    assert tracks[0, 0, 0] == 0.0


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        ({"tracks": np.zeros((2, 2))}, ValueError, r"tracks must have shape \(T, N, 2\)"),
        ({"tracks": np.full((2, 3, 2), np.inf)}, ValueError, "finite coordinates"),
        ({"ids": ["a", "a", "b"]}, ValueError, "'a' appears more than once"),
        ({"ids": ["a", "b"]}, ValueError, "one entry per column"),
        ({"ids": np.array([1.5, 2.0, 3.0])}, TypeError, "float dtype"),
        ({"kinds": ["person", "dog", "robot"]}, ValueError, "'dog'"),
        ({"fps": 0}, ValueError, "fps must be a finite number > 0"),
        ({"fps": "fast"}, TypeError, "fps must be a number"),
        ({"fps": True}, TypeError, "fps must be a number"),  # was read as 1 fps
        ({"timestamps": [0, 1, 1, 2, 3]}, ValueError, "strictly increasing: frame 2"),
        ({"timestamps": [0, 1, 2]}, ValueError, r"timestamps must have shape \(T,\)"),
        ({"objects": {"door": (1.0, 2.0)}}, ValueError, "'door' has no column of kind 'object'"),
        ({"meta": {"x": object()}}, TypeError, "JSON-serialisable"),
    ],
)
def test_bad_construction(kw, exc, match):
    base = {
        "tracks": np.zeros((5, 3, 2)),
        "ids": ["0", "1", "2"],
        "kinds": ["person"] * 3,
        "fps": 2.0,
    }
    base.update(kw)
    with pytest.raises(exc, match=match):
        Scene(**base)


def test_bytes_ids_are_text():
    scene = Scene(np.zeros((2, 2, 2)), np.array([b"a", b"b"]), ["person"] * 2, 1.0)
    assert scene.ids.tolist() == ["a", "b"]  # was ["b'a'", "b'b'"]
    with pytest.raises(ValueError, match="UTF-8 bytes ids"):
        Scene(np.zeros((2, 2, 2)), np.array([b"\xff", b"b"], dtype=object), ["person"] * 2, 1.0)


def test_half_nan_point_is_refused():
    tracks = np.zeros((2, 1, 2))
    tracks[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"tracks\[1, 0\] has one NaN"):
        Scene(tracks=tracks, ids=["a"], kinds=["person"], fps=1)


def test_objects_are_static_columns():
    s = make().with_objects({"door": (0.0, 1.0), "till": (3.0, -2.5)})
    assert s.n_agents == 5
    assert s.static.tolist() == [False, False, False, True, True]
    assert s.kinds[-2:].tolist() == ["object", "object"]
    assert s.ids[-2:].tolist() == ["door", "till"]
    assert (s.tracks[:, 3] == [0.0, 1.0]).all() and (s.tracks[:, 4] == [3.0, -2.5]).all()
    assert s.objects == {"door": (0.0, 1.0), "till": (3.0, -2.5)}
    with pytest.raises(ValueError, match="already used as ids"):
        s.with_objects({"door": (1.0, 1.0)})
    with pytest.raises(ValueError, match=r"objects\['x'\] must be a finite"):
        s.with_objects({"x": (np.nan, 1.0)})
    # An object column that moves is refused.
    t = s.tracks.copy()
    t[2, 3] = [0.5, 1.0]
    with pytest.raises(ValueError, match="'door' must sit at"):
        Scene(tracks=t, ids=s.ids, kinds=s.kinds, fps=s.fps, objects=s.objects)


def test_save_load_is_lossless(tmp_path):
    rng = np.random.default_rng(1)
    tracks = rng.normal(size=(7, 4, 2)) * 1e3
    tracks[2:5, 1] = np.nan
    s = Scene(
        tracks=tracks,
        ids=["pedestrian:3", "pedestrian:10", "ünï", "robot"],
        kinds=["person", "person", "person", "robot"],
        fps=15.0,
        timestamps=1550000000.0 + np.cumsum(rng.uniform(0.05, 0.08, size=7)),
        name="seq",
        source="/some/where",
        meta={"skipped_frames": 3, "nested": {"a": [1, 2]}},
    ).with_objects({"order_point": (1.0 / 3.0, 2.0)})
    path = s.save(tmp_path / "scene.npz")
    assert os.listdir(tmp_path) == ["scene.npz"]  # no temp file left behind
    r = Scene.load(path)
    assert r.tracks.tobytes() == s.tracks.tobytes()
    assert r.timestamps.tobytes() == s.timestamps.tobytes()
    assert r.ids.tolist() == s.ids.tolist() and r.kinds.tolist() == s.kinds.tolist()
    assert (r.fps, r.name, r.source) == (s.fps, s.name, s.source)
    assert r.objects == s.objects and r.meta == s.meta
    # Overwriting works and stays atomic.
    s.select([0]).save(path)
    assert Scene.load(path).n_agents == 1


def test_load_refuses_other_files(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a masi scene"):
        Scene.load(bad)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"hello")
    with pytest.raises(ValueError, match="junk.npz"):
        Scene.load(junk)


def test_slice_by_time_and_frame():
    s = make(t=10, fps=2.0)  # timestamps 0, 0.5, ..., 4.5
    a = s.slice(1.0, 3.0)
    np.testing.assert_array_equal(a.timestamps, [1.0, 1.5, 2.0, 2.5])
    np.testing.assert_array_equal(a.tracks, s.tracks[2:6])
    assert s.slice(start_s=4.0).n_frames == 2 and s.slice(stop_s=0.4).n_frames == 1
    b = s.slice(start_frame=3, stop_frame=-2)
    np.testing.assert_array_equal(b.tracks, s.tracks[3:8])
    assert s.slice(9.0, 10.0).n_frames == 0
    assert s.slice(np.float32(1.0), np.int64(3)).n_frames == 4
    with pytest.raises(ValueError, match="not both"):
        s.slice(1.0, start_frame=2)
    with pytest.raises(ValueError, match="start_s must be a finite"):
        s.slice(float("nan"))


def test_select():
    s = make(n=4).with_objects({"door": (0.0, 0.0)})
    a = s.select([3, 0])
    assert a.ids.tolist() == ["3", "0"]
    np.testing.assert_array_equal(a.tracks, s.tracks[:, [3, 0]])
    assert a.objects == {}
    b = s.select(s.static)
    assert b.ids.tolist() == ["door"] and b.objects == {"door": (0.0, 0.0)}
    assert s.select(["door", "1"]).ids.tolist() == ["door", "1"]
    assert s.select([]).n_agents == 0
    with pytest.raises(ValueError, match="out of range"):
        s.select([5])
    with pytest.raises(ValueError, match="unknown ids"):
        s.select(["nobody"])
    with pytest.raises(ValueError, match="mask must have shape"):
        s.select(np.array([True, False]))


def test_resample_linear_inside_tracks():
    # One agent moving at 1 m/s along x at 2 fps, absent at frame 3 (t = 1.5 s).
    t = np.arange(6) / 2.0
    tracks = np.stack([t, np.zeros(6)], axis=1)[:, None, :].copy()
    tracks[3] = np.nan
    s = Scene(tracks=tracks, ids=["a"], kinds=["person"], fps=2.0)
    r = s.resample(4.0)
    np.testing.assert_allclose(r.timestamps, np.arange(11) / 4.0)
    x = r.tracks[:, 0, 0]
    # Interpolated at 0.25, 0.75, 2.25; around the missing frame (1.0 .. 2.0 = 1 s gap) NaN.
    np.testing.assert_allclose(x[[0, 1, 2, 3, 4]], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert np.isnan(x[[5, 6, 7]]).all()
    np.testing.assert_allclose(x[8:], [2.0, 2.25, 2.5])
    # A longer allowed gap bridges it.
    r2 = s.resample(4.0, max_gap_s=1.0)
    np.testing.assert_allclose(r2.tracks[:, 0, 0], np.arange(11) / 4.0)
    with pytest.raises(ValueError, match="fps must be a finite number > 0"):
        s.resample(-1)
    with pytest.raises(ValueError, match="max_gap_s"):
        s.resample(4.0, max_gap_s=-1)


def _resample_reference(scene: Scene, fps: float, gap: float) -> np.ndarray:
    """Point by point: interpolate between the two own samples around each new time."""
    ts = scene.timestamps
    count = math.floor((ts[-1] - ts[0]) * fps + 1e-9) + 1
    new = ts[0] + np.arange(count) / fps
    out = np.full((count, scene.n_agents, 2), np.nan)
    for j in range(scene.n_agents):
        samples = [(ts[i], scene.tracks[i, j]) for i in range(len(ts))]
        samples = [(t, p) for t, p in samples if not np.isnan(p).any()]
        for k, tau in enumerate(new):
            for (t0, p0), (t1, p1) in zip(samples, samples[1:] + [(None, None)], strict=False):
                if t0 == tau:
                    out[k, j] = p0
                    break
                if t1 is not None and t0 < tau < t1:
                    if t1 - t0 <= gap + 1e-12:
                        out[k, j] = p0 + (tau - t0) / (t1 - t0) * (p1 - p0)
                    break
    return out


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(
        np.float64,
        st.tuples(st.integers(1, 8), st.integers(0, 3), st.just(2)),
        elements=st.one_of(st.floats(-50, 50), st.just(np.nan)),
    ),
    st.sampled_from([1.0, 2.5, 3.0, 7.5, 15.0]),
    st.sampled_from([1.0, 2.5, 15.0]),
    st.floats(0.0, 2.0),
)
def test_resample_matches_reference(tracks, fps_in, fps_out, gap):
    tracks[np.isnan(tracks).any(axis=2)] = np.nan
    n = tracks.shape[1]
    s = Scene(tracks=tracks, ids=list(map(str, range(n))), kinds=["person"] * n, fps=fps_in)
    r = s.resample(fps_out, max_gap_s=gap)
    want = _resample_reference(s, fps_out, gap)
    assert r.tracks.shape == want.shape
    np.testing.assert_allclose(r.tracks, want, rtol=1e-12, atol=1e-12)
    # Never extrapolates: a new frame outside a track's own time span is NaN.
    for j in range(n):
        have = ~np.isnan(tracks[:, j, 0])
        if have.any():
            lo, hi = s.timestamps[have][[0, -1]]
            outside = (r.timestamps < lo - 1e-12) | (r.timestamps > hi + 1e-12)
            assert np.isnan(r.tracks[outside, j]).all()


def test_resample_keeps_objects_everywhere():
    s = make(t=4, fps=1.0).with_objects({"door": (2.0, 3.0)})
    r = s.resample(10.0)
    assert r.n_frames == 31
    assert (r.tracks[:, -1] == [2.0, 3.0]).all() and r.objects == s.objects


def test_empty_scene():
    s = Scene(tracks=np.zeros((0, 0, 2)), ids=[], kinds=[], fps=15.0)
    assert (s.n_frames, s.n_agents, s.duration_s) == (0, 0, 0.0)
    assert s.resample(5.0).n_frames == 0
    assert "0 frames" in s.summary()


def test_public_names():
    for name in (
        "Scene",
        "to_world",
        "to_local",
        "yaw_from_quaternion",
        "load_jrdb",
        "load_ethucy",
        "load_trajnet",
        "load_csv",
        "load_objects",
        "simulate_cafe",
    ):
        assert name in masi_fast.__all__ and hasattr(masi_fast, name)


@pytest.mark.parametrize("name", ["biwi_eth_excerpt.txt", "crowds_zara01_excerpt.txt"])
def test_resampling_at_its_own_rate_keeps_every_sample(name):
    """A grid time one rounding step off a sample is at it: resampling a real file at its own
    fps gives it back (biwi_eth's excerpt lost 6 of 448 samples, the first of tracks, whose
    frame time f / 25 and grid time t0 + k / 2.5 differ in the last bit)."""
    from pathlib import Path

    path = Path(__file__).parent / "data" / "ethucy" / name
    s = masi_fast.load_ethucy(path)
    r = s.resample(s.fps)
    np.testing.assert_array_equal(r.present, s.present)
    np.testing.assert_array_equal(r.tracks[r.present], s.tracks[s.present])


def test_a_15_hz_stream_resampled_to_2_5_hz_takes_every_sixth_frame_as_it_is():
    f = np.arange(61)
    tracks = np.stack([np.sin(f / 7.0), np.cos(f / 5.0)], -1)[:, None]  # one wandering walker
    s = Scene(tracks, ["a"], ["person"], 15.0, timestamps=1.7e9 + f / 15.0)
    r = s.resample(2.5)
    assert r.n_frames == 11
    np.testing.assert_array_equal(r.tracks[:, 0], tracks[::6, 0])


@pytest.mark.parametrize("meta", [{1: "a"}, {"pair": (1, 2)}, {"x": float("nan")}])
def test_meta_that_would_not_load_back_the_same_is_refused(meta, tmp_path):
    """save / load are lossless: a meta JSON changes on the way (int keys become str, tuples
    lists, NaN is not equal to itself) is refused when the scene is made, not altered."""
    with pytest.raises(TypeError, match="meta must be JSON's own types"):
        Scene(np.zeros((2, 1, 2)), ["a"], ["person"], fps=2.5, meta=meta)
    ok = Scene(
        np.zeros((2, 1, 2)), ["a"], ["person"], fps=2.5, meta={"pair": [1, 2], "n": {"k": 3.5}}
    )
    ok.save(tmp_path / "s.npz")
    assert Scene.load(tmp_path / "s.npz").meta == ok.meta


def test_a_damaged_scene_file_is_a_value_error_naming_it(tmp_path):
    """Truncated, a bare .npy, an entry missing or of another shape: each a ValueError naming
    the file (were zipfile's BadZipFile, a TypeError, a KeyError, numpy's unpacking)."""
    scene = masi_fast.Scene(np.zeros((3, 2, 2)), ["a", "b"], ["person", "person"], 2.5)
    good = scene.save(tmp_path / "good.npz")
    raw = good.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    np.save(tmp_path / "bare.npy", np.zeros(3))
    arrays = dict(np.load(good, allow_pickle=False))
    np.savez(tmp_path / "no_names.npz", **{k: v for k, v in arrays.items() if k != "object_names"})
    np.savez(tmp_path / "meta_list.npz", **{**arrays, "meta": np.array('[["a", 1]]')})
    for name, told in (
        ("cut.npz", "not a readable masi scene"),
        ("bare.npy", "not a readable masi scene"),
        ("no_names.npz", "a damaged masi scene file: KeyError"),
        ("meta_list.npz", "'meta' must be a JSON object, got list"),
    ):
        with pytest.raises(ValueError, match=told) as err:
            masi_fast.Scene.load(tmp_path / name)
        assert name in str(err.value)
    assert masi_fast.Scene.load(good).n_frames == 3
