"""Bad input to the public wrappers gets a Python error naming the argument and what was
expected, never a bare numpy message (or a silent truthiness test) that names nothing."""

from __future__ import annotations

import numpy as np
import pytest

import masi_fast as mf
from masi_fast.arguments import non_negative, positive

HUGE = 10**400  # an int past float's range: float() raises OverflowError


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"threshold": HUGE}, "threshold"),
        ({"angle_threshold": HUGE}, "angle_threshold"),
        ({"distance_threshold": HUGE}, "distance_threshold"),
    ],
)
def test_thresholds_past_float_range_are_value_errors(kwargs, name):
    for encode in (mf.encode_qtc, mf.encode_qtc_indices):
        with pytest.raises(ValueError, match=f"^{name} must be a finite number >= 0, got 1000"):
            encode(np.zeros((2, 2, 2)), "bc", **kwargs)


def test_number_helpers_refuse_ints_past_float_range():
    with pytest.raises(ValueError, match="x must be a finite number >= 0"):
        non_negative(HUGE, "x")
    with pytest.raises(ValueError, match=r"x must be a finite number > 0 \(metres\)"):
        positive(HUGE, "x", "metres")
    with pytest.raises(ValueError, match="x must be a finite number > 0"):
        positive(-HUGE, "x")
    assert non_negative(2**70, "x") == 2.0**70
    assert positive(2**70, "x") == 2.0**70


def test_dictionary_shapes_match_the_docstring():
    for variant, shape in {"b": (10, 2), "c1": (82, 4), "c2": (730, 6), "bc": (91, 4)}.items():
        assert mf.dictionary(variant).shape == shape
    doc = mf.dictionary.__doc__
    assert "(91, 4)" in doc and "3**m + 1" in doc


@pytest.mark.parametrize("masked", ["no", 1, None, np.array([True])])
def test_masked_must_be_a_bool(masked):
    for fn in (mf.conceptual_distance, mf.distance_stats):
        with pytest.raises(TypeError, match="^masked must be a bool, got "):
            fn([9], [0], "b", masked=masked)


def test_masked_accepts_numpy_bools():
    assert mf.conceptual_distance([9], [0], "b", masked=np.True_).tolist() == [0]
    assert mf.distance_stats([9], [0], "b", masked=np.True_).count == 0
    assert mf.conceptual_distance([9], [0], "b", masked=np.False_).tolist() != [0]


def test_ragged_tracks_name_tracks_and_the_shape():
    ragged = [[[0, 0], [1, 1]], [[1, 1, 3], [2, 2]]]
    with pytest.raises(mf.ShapeError, match=r"^tracks must have shape \(T, N, 2\).*ragged"):
        mf.encode_qtc(ragged)


def test_ragged_integer_arrays_name_the_argument():
    with pytest.raises(mf.ShapeError, match="^indices must be a rectangular array.*ragged"):
        mf.qtc_symbols([[1, 2], [3]], "b")
    with pytest.raises(mf.ShapeError, match="^indices must be a rectangular array.*ragged"):
        mf.qtc_chains([[1, 2], [3]], "b")
    with pytest.raises(mf.ShapeError, match="^symbols must be a rectangular array.*ragged"):
        mf.qtc_index([[1, 0], [1]])


def test_empty_arrays_too_large_as_int64_name_the_argument():
    with pytest.raises(MemoryError, match=r"^indices: an int64 array of shape \(0, 115"):
        mf.qtc_symbols(np.zeros((0, 2**60), np.int8), "c2")
    big = np.zeros((0, 2**61), np.uint16)
    with pytest.raises(MemoryError, match=r"^a: an int64 array of shape \(0, 230"):
        mf.conceptual_distance(big, big, "b")


def test_times_refuses_non_numbers_by_name():
    chains = mf.qtc_chains(np.zeros((2, 3), np.uint16), "b")
    with pytest.raises(mf.DTypeError, match="^timestamps must be real numbers, one per step"):
        chains.times(["a", "b"])
    with pytest.raises(mf.ShapeError, match="^timestamps must be one time per step.*ragged"):
        chains.times([[0.0], [1.0, 2.0]])
    first, last = chains.times([0, 1])  # integers are fine
    assert first.dtype == np.float64 and last.dtype == np.float64


@pytest.mark.parametrize("ids", [5, np.array(5), 2.5])
def test_chain_records_ids_must_be_a_sequence(ids):
    chains = mf.qtc_chains(np.zeros((2, 2, 2), np.uint16), "b")
    with pytest.raises(TypeError, match="^ids must be a sequence of agent ids, one per column"):
        mf.chain_records(chains, ids=ids)


def test_chain_records_ids_refuses_one_string():
    # "ab" would otherwise name agent 0 "a" and agent 1 "b"
    chains = mf.qtc_chains(np.zeros((2, 2, 2), np.uint16), "b")
    with pytest.raises(TypeError, match="^ids must be a sequence of agent ids.*got str"):
        mf.chain_records(chains, ids="ab")
    records = mf.chain_records(chains, ids=np.array([7, 8]))
    assert {(r["k"], r["l"]) for r in records} == {("7", "7"), ("7", "8"), ("8", "7"), ("8", "8")}


@pytest.mark.parametrize("value", [100, np.int64(100), np.uint16(100), 3, np.array(-1)])
def test_scalar_indices_are_shape_errors_whatever_their_value(value):
    with pytest.raises(mf.ShapeError, match="^indices must have a step axis first"):
        mf.qtc_chains(value, "b")
