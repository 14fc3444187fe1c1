"""masi_fast's exception classes: wrong shapes raise ShapeError (a ValueError) and wrong dtypes
DTypeError (a TypeError), from the public wrappers and from the raw extension alike, so that
existing ``except ValueError`` / ``except TypeError`` code keeps working."""

from __future__ import annotations

import numpy as np
import pytest

import masi_fast as mf
from masi_fast import _masi_fast as rs


def test_the_classes_are_value_and_type_errors_and_public():
    assert issubclass(mf.ShapeError, ValueError)
    assert issubclass(mf.DTypeError, TypeError)
    assert mf.ShapeError is rs.ShapeError and mf.DTypeError is rs.DTypeError
    assert {"ShapeError", "DTypeError"} <= set(mf.__all__)
    assert mf.ShapeError.__module__ == "masi_fast"


TRACKS = np.zeros((3, 2, 2))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: mf.encode_qtc(np.zeros((3, 2, 3))), r"tracks must have shape \(T, N, 2\)"),
        (lambda: mf.encode_qtc(TRACKS, pairs=[[0, 1, 1]]), r"pairs must have shape \(P, 2\)"),
        (lambda: mf.qtc_index(np.zeros((2, 3), dtype=int)), "last axis of 2, 4 or 6"),
        (lambda: mf.qtc_index(np.zeros((2, 4), dtype=int), "b"), "last axis of 2"),
        (
            lambda: mf.conceptual_distance(np.zeros((2, 3)), np.zeros((3, 2)), "c1"),
            r"same shape, got \(2, 3\) and \(3, 2\)",
        ),
        (lambda: mf.to_world(TRACKS, np.zeros((3, 2))), r"poses must have shape \(T, 3\)"),
        (lambda: mf.to_world(TRACKS, np.zeros((2, 3))), "one row per frame"),
        (lambda: mf.yaw_from_quaternion(np.zeros((2, 3))), r"shape \(\.\.\., 4\)"),
        (lambda: mf.build_samples(TRACKS, 1.0, 1, 1, static=[True]), r"static must have shape"),
        (lambda: mf.frame_samples(TRACKS, 1.0, 1, egos=[True]), r"egos must have shape"),
        (lambda: mf.qtc_from_coords(np.zeros((1, 2, 2, 3)), "c1", 1.0), r"coords must have"),
        (lambda: mf.qtc_chains(np.uint16(3), "b"), "step axis first"),
    ],
)
def test_wrong_shapes_through_the_wrappers(call, match):
    with pytest.raises(mf.ShapeError, match=match):
        call()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: rs.encode(np.zeros((3, 2, 3)), None, "c1", "paper", 0.0, 0.0, 0.0, True),
            r"tracks must have shape \(T, N, 2\)",
        ),
        (
            lambda: rs.encode(TRACKS, np.zeros((1, 3), np.int64), "c1", "paper", 0, 0, 0, True),
            r"pairs must have shape \(P, 2\) of agent columns \(k, l\), got \(1, 3\)",
        ),
        (lambda: rs.qtc_index(np.zeros((2, 3), np.int8)), r"got shape \(2, 3\)"),
        (
            lambda: rs.conceptual_distance(
                np.zeros(2, np.uint16), np.zeros(3, np.uint16), "c1", False
            ),
            r"a and b must have the same shape, got \(2,\) and \(3,\)",
        ),
        (lambda: rs.to_local(TRACKS, np.zeros((3, 4))), r"poses must have shape \(T, 3\)"),
        (lambda: rs.to_local(TRACKS, np.zeros((2, 3))), "expected 3 rows, got 2"),
        (lambda: rs.yaw_from_quaternion(np.zeros((2, 3))), r"shape \(\.\.\., 4\)"),
        (
            lambda: rs.build_samples(
                np.zeros((3, 2, 3)), np.zeros(2, bool), 1.0, 1, 1, 1, None, "history"
            ),
            r"tracks must have shape",
        ),
        (
            lambda: rs.build_samples(TRACKS, np.zeros(3, bool), 1.0, 1, 1, 1, None, "history"),
            r"static must have shape \(N,\) = \(2,\)",
        ),
        (
            lambda: rs.frame_samples(TRACKS, np.zeros(1, bool), 1.0, 1, None),
            r"egos must have shape \(N,\) = \(2,\)",
        ),
        (
            lambda: rs.qtc_from_coords(np.zeros((1, 0, 2, 2)), 1.0, "c1", "paper", 0.0, 0.0),
            "T >= 1",
        ),
        (
            lambda: rs.SampleIndex(
                TRACKS,
                np.zeros(2, np.int64),
                np.zeros(1, np.int64),
                np.zeros((2, 1), np.int64),
                1,
                1,
                1.0,
            ),
            "samples are inconsistent",
        ),
    ],
)
def test_wrong_shapes_through_the_raw_extension(call, match):
    with pytest.raises(mf.ShapeError, match=match):
        call()


@pytest.mark.parametrize(
    "call",
    [
        lambda: mf.encode_qtc(np.zeros((3, 2, 2), dtype=complex)),
        lambda: mf.encode_qtc(TRACKS, pairs=[[0.5, 1.0]]),
        lambda: mf.qtc_index(np.zeros((2, 4))),
        lambda: mf.qtc_symbols(["a"], "c1"),
        lambda: mf.build_samples(TRACKS, 1.0, 1, 1, static=[0.5, 1.0]),
        lambda: mf.frame_samples(TRACKS, 1.0, 1, egos=[0, 1]),
        lambda: mf.to_world(TRACKS, np.zeros((3, 3), dtype=object)),
        lambda: mf.yaw_from_quaternion(np.zeros(4, dtype=complex)),
        lambda: mf.qtc_from_coords(np.zeros((1, 2, 2, 2), dtype=str), "c1", 1.0),
    ],
)
def test_wrong_dtypes_are_dtype_errors(call):
    with pytest.raises(mf.DTypeError):
        call()


def test_values_stay_plain_value_errors_and_sizes_memory_errors():
    # Not a shape: a pair column out of range, an unknown name, an impossible output size.
    for call in (
        lambda: mf.encode_qtc(TRACKS, pairs=[[0, 2]]),
        lambda: rs.encode(TRACKS, None, "c3", "paper", 0.0, 0.0, 0.0, True),
        lambda: mf.build_samples(TRACKS, 1.0, 2, 2),  # window longer than the scene
    ):
        with pytest.raises(ValueError) as info:
            call()
        assert not isinstance(info.value, mf.ShapeError), info.value
    with pytest.raises(MemoryError):
        mf.build_samples(TRACKS, 1.0, 1, 1, max_members=2**62)
    with pytest.raises(MemoryError, match="cannot hold"):  # was an abort: a broadcast view
        mf.encode_qtc_indices(TRACKS, pairs=np.broadcast_to(np.array([[0, 1]]), (2**40, 2)))
    # except ValueError still catches a ShapeError.
    try:
        mf.encode_qtc(np.zeros((3, 2, 3)))
    except ValueError as err:
        assert isinstance(err, mf.ShapeError)


def test_huge_counts_and_negative_radius_are_clear_errors():
    """Counts past 64 bits: a window length is refused naming the value given (not an
    OverflowError naming nothing, nor the 2**63 the kernels would be given), a stride acts as
    2**63, a member count is refused as memory; a negative radius is told R > 0, not >= 0."""
    tracks = np.zeros((10, 3, 2))
    assert len(mf.build_samples(tracks, 1.2, 3, 2, stride=2**64)) == 3  # start 0 only
    told = f"history = {10**30} steps is longer than any scene"
    with pytest.raises(ValueError, match=told):
        mf.build_samples(tracks, 1.2, 10**30, 2)
    with pytest.raises(ValueError, match=f"future = {2**64} steps is longer than any scene"):
        mf.build_samples(tracks, 1.2, 3, 2**64)
    with pytest.raises(ValueError, match=told):
        mf.frame_samples(tracks, 1.2, 10**30)
    with pytest.raises(ValueError, match=told):
        mf.velocity_states(np.zeros((1, 3, 2, 2)), 10**30, 1, "c1", 1.0)
    with pytest.raises(MemoryError, match="velocity_states"):  # a future is only output
        mf.velocity_states(np.zeros((1, 3, 2, 2)), 2, 10**30, "c1", 1.0)
    with pytest.raises(ValueError, match="longer than the scene"):
        mf.build_samples(tracks, 1.2, 2**63 - 1, 2)  # the kernel's own check
    with pytest.raises(MemoryError):
        mf.build_samples(tracks, 1.2, 3, 2, max_members=2**64)
    told = r"radius must be a finite number > 0 \(metres\), got -1.0"
    with pytest.raises(ValueError, match=told):
        mf.build_samples(tracks, -1.0, 3, 2)
