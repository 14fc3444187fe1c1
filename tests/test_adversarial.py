"""Adversarial inputs: each must raise a clear ValueError/TypeError/MemoryError, never reach a
Rust panic, an abort or a silently wrong value."""

from __future__ import annotations

import numpy as np
import pytest

import masi_fast as mf
from masi_fast import _masi_fast as rs

I64_MAX = 2**63 - 1


@pytest.fixture
def scene():
    tracks = np.random.default_rng(0).normal(size=(6, 4, 2))
    return tracks, mf.build_samples(tracks, 2.0, 2, 2)


def _with(s: mf.Samples, **changes) -> mf.Samples:
    fields = {
        "ego": s.ego,
        "start": s.start,
        "members": s.members,
        "radius": s.radius,
        "history": s.history,
        "future": s.future,
        "stride": s.stride,
        "membership": s.membership,
    }
    fields.update(changes)
    return mf.Samples(**fields)


# start + window must not wrap around i64 (passing the bounds check, then reading outside).
@pytest.mark.parametrize("start", [I64_MAX, I64_MAX - 2, 3, -1, -(2**63)])
@pytest.mark.parametrize("fn", [mf.coord_windows, mf.qtc_windows])
def test_start_out_of_range_or_overflowing(scene, fn, start):
    tracks, s = scene
    bad = _with(s, start=np.full_like(s.start, start))
    with pytest.raises(ValueError, match=r"samples\.start\[0\]"):
        fn(tracks, bad)


def test_start_at_the_last_window_is_accepted(scene):
    tracks, s = scene
    last = _with(s, start=np.full_like(s.start, 2))  # T = 6, window 4: starts 0..2
    assert mf.coord_windows(tracks, last).shape == (len(s), 4, 1 + s.n_members, 2)


# history + future must not overflow usize (a small window, then a bad anchor).
@pytest.mark.parametrize(
    ("history", "future"), [(2**64 - 1, 2), (2**63, 2**63), (I64_MAX, I64_MAX)]
)
def test_window_length_overflow(scene, history, future):
    tracks, s = scene
    with pytest.raises(ValueError, match="history|window"):
        mf.coord_windows(tracks, _with(s, history=history, future=future))
    with pytest.raises(ValueError, match="history|window"):
        mf.build_samples(tracks, 2.0, history, future)
    # The extension itself refuses it too (no wrap-around in the binding).
    flags = np.zeros(tracks.shape[1], bool)
    with pytest.raises(ValueError, match="overflows|longer"):
        rs.build_samples(tracks, flags, 2.0, history, future, 1, None, "history")


@pytest.mark.parametrize(
    ("changes", "error"),
    [
        ({"history": 0}, ValueError),
        ({"future": -1}, ValueError),
        ({"history": 2.0}, TypeError),
        ({"radius": -1.0}, ValueError),
        ({"radius": float("nan")}, ValueError),
    ],
)
def test_hand_made_samples_scalars_checked(scene, changes, error):
    tracks, s = scene
    with pytest.raises(error, match="history|future|radius"):
        mf.qtc_windows(tracks, _with(s, **changes))


# An (S, n*) member array whose size overflows: MemoryError, not a process abort.
@pytest.mark.parametrize("n_star", [2**60, 2**62, I64_MAX])
def test_huge_max_members_is_a_memory_error(scene, n_star):
    tracks, _ = scene
    with pytest.raises(MemoryError, match="build_samples"):
        mf.build_samples(tracks, 2.0, 2, 2, max_members=n_star)


def test_huge_broadcast_coords_do_not_abort():
    # 8 PiB as one zero-stride view: beyond any address space, so numpy's contiguous copy
    # raises MemoryError before Rust sees it (a copy made by Rust would abort the process).
    huge = np.broadcast_to(np.zeros(1), (2**20, 2**20, 2**9, 2))
    with pytest.raises((ValueError, MemoryError)):
        mf.qtc_from_coords(huge, "c1", 1.0)


# uint64 values above int64 max must not wrap to negative numbers: -1 is a *fake member*.
def test_uint64_beyond_int64_is_refused(scene):
    tracks, s = scene
    members = s.members.astype(np.uint64)
    members[0, 0] = 2**64 - 1
    with pytest.raises(ValueError, match="samples.members"):
        mf.coord_windows(tracks, _with(s, members=members))
    with pytest.raises(ValueError, match="pairs"):
        mf.encode_qtc(tracks, pairs=np.array([[0, 2**64 - 1]], dtype=np.uint64))
    with pytest.raises(ValueError, match="indices"):
        mf.qtc_symbols(np.array([2**64 - 1], dtype=np.uint64), "c1")
    with pytest.raises(ValueError, match="rows"):
        mf.coord_windows(tracks, s, rows=np.array([2**64 - 1], dtype=np.uint64))
    # In range, uint64 is fine and gives the same answer as int64.
    np.testing.assert_array_equal(
        mf.qtc_symbols(np.array([5, 81], dtype=np.uint64), "c1"),
        mf.qtc_symbols(np.array([5, 81]), "c1"),
    )


def test_whole_floats_beyond_int64_are_refused():
    with pytest.raises(ValueError, match="indices"):
        mf.qtc_symbols(np.array([1e30]), "c1")
    with pytest.raises(ValueError, match="pairs"):
        mf.encode_qtc(np.zeros((2, 2, 2)), pairs=np.array([[0.0, 2.0**63]]))


@pytest.mark.parametrize("dtype", [">f8", ">f4"])
def test_big_endian_input_equals_native(scene, dtype):
    tracks, s = scene
    native = tracks.astype(dtype).astype(np.float64)
    swapped = tracks.astype(dtype)
    np.testing.assert_array_equal(mf.encode_qtc(swapped), mf.encode_qtc(native))
    got = mf.build_samples(swapped, 2.0, 2, 2)
    want = mf.build_samples(native, 2.0, 2, 2)
    np.testing.assert_array_equal(got.members, want.members)
    be = _with(s, ego=s.ego.astype(">i8"), start=s.start.astype(">i8"))
    np.testing.assert_array_equal(mf.qtc_windows(swapped, be), mf.qtc_windows(native, s))


def test_read_only_and_negative_stride_inputs(scene):
    tracks, s = scene
    ro = tracks.copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(mf.coord_windows(ro, s), mf.coord_windows(tracks, s))
    rev = tracks[::-1].copy()[::-1]  # a negative-stride view of the same values
    assert rev.strides[0] < 0
    np.testing.assert_array_equal(mf.qtc_windows(rev, s), mf.qtc_windows(tracks, s))


# Frame numbers beyond int64 must be named with the file and line (not a bare OverflowError),
# and two within int64 but 2**63 apart must not wrap around in `frames - first_frame`.
@pytest.mark.parametrize(
    ("loader", "name", "text", "line"),
    [
        (mf.load_csv, "a.csv", "frame,agent_id,x,y\n9223372036854775807,1,0,0\n0,1,1,0\n", 2),
        (
            mf.load_csv,
            "b.csv",
            "frame,agent_id,x,y\n0,1,0,0\n4611686018427387904,1,1,0\n-4611686018427387904,2,1,0\n",
            3,
        ),
        (mf.load_ethucy, "c.txt", "0 1 0 0\n9e18 1 1 1\n", 2),
        (
            mf.load_trajnet,
            "d.ndjson",
            '{"track": {"f": 99999999999999999999, "p": 1, "x": 0, "y": 0}}\n',
            1,
        ),
    ],
)
def test_loaders_refuse_out_of_range_frames(tmp_path, loader, name, text, line):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"{name}:{line}: field 'frame'"):
        if loader is mf.load_csv:
            loader(path, fps=10.0)
        else:
            loader(path)


def test_loaders_accept_frames_up_to_2_pow_53(tmp_path):
    path = tmp_path / "ok.csv"
    big = 2**53
    path.write_text(f"frame,agent_id,x,y\n{big - 2},1,0,0\n{big},1,1,0\n")
    s = mf.load_csv(path, fps=10.0)
    assert s.tracks.shape == (2, 1, 2) and s.meta["first_frame"] == big - 2
    np.testing.assert_array_equal(s.tracks[:, 0, 0], [0.0, 1.0])
