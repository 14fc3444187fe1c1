"""Argument checks shared by the public wrappers (clear errors before any Rust call) and by the
torch layer (the run config, training, evaluation, datasets).

The wrappers check here what a user can get wrong: dtypes (:class:`DTypeError`, a
``TypeError``), array shapes (:class:`ShapeError`, a ``ValueError``) and values, with messages
that name the argument. The Rust kernels keep only what they need to run safely (the axis
lengths they index, agent columns, windows that fit, valid states), raising the same classes
with the same wording through the extension's one error adapter."""

from __future__ import annotations

import math
import numbers
import operator
from typing import Any

import numpy as np

from ._masi_fast import DTypeError, ShapeError


def as_tracks(value: Any, name: str = "tracks") -> np.ndarray:
    """Return ``value`` as a float64 (T, N, 2) array (zero-copy when it already is one)."""
    arr = as_array(value, name, "must have shape (T, N, 2) (steps, agents, xy)")
    if arr.dtype.kind not in "fiu":
        raise DTypeError(
            f"{name} must be a real float array of shape (T, N, 2), got dtype {arr.dtype}"
        )
    if arr.ndim != 3 or arr.shape[2] != 2:
        raise ShapeError(f"{name} must have shape (T, N, 2) (steps, agents, xy), got {arr.shape}")
    arr = np.asarray(arr, dtype=np.float64)
    if np.isinf(arr).any():
        raise ValueError(f"{name} must hold finite coordinates or NaN (absent), found inf")
    return arr


def as_int_array(value: Any, name: str) -> np.ndarray:
    """Return ``value`` as an int64 array, refusing floats with a fractional part."""
    arr = as_array(value, name, "must be a rectangular array of integers")
    if arr.dtype.kind == "u" and arr.dtype.itemsize >= 8 and arr.size:
        if arr.max() > np.iinfo(np.int64).max:
            # astype(int64) would wrap these to negative numbers (-1 = a fake member!).
            raise ValueError(f"{name} holds {arr.max()}, too large for an int64 index")
    if arr.dtype.kind in "iu":
        return _int64(arr, name)
    if arr.dtype.kind == "b" or arr.dtype.kind not in "f":
        raise DTypeError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.size and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
        raise DTypeError(f"{name} must hold whole numbers, got non-integer floats")
    if arr.size and np.abs(arr).max() >= 2.0**63:
        raise ValueError(f"{name} holds {np.abs(arr).max()}, too large for an int64 index")
    return _int64(arr, name)


def as_array(value: Any, name: str, expected: str) -> np.ndarray:
    """``np.asarray(value)``, naming ``name`` and what it ``expected`` (e.g. "must have shape
    (T, N, 2)") when numpy cannot make one array of it (rows of different lengths)."""
    try:
        return np.asarray(value)
    except ValueError as err:  # numpy's "inhomogeneous shape" names no argument
        raise ShapeError(f"{name} {expected}, got a ragged sequence: {err}") from None


def _int64(arr: np.ndarray, name: str) -> np.ndarray:
    """``arr`` as int64; an empty array whose int64 strides overflow (shape (0, 2**61)) is
    refused as too large, as numpy refuses it, but naming the argument."""
    try:
        return arr.astype(np.int64, copy=False)
    except ValueError:  # numpy's "array is too big"
        raise MemoryError(f"{name}: an int64 array of shape {arr.shape} is too large") from None


def non_negative(value: float, name: str) -> float:
    """Check a threshold-like scalar: a real number (not a string or bool), finite and >= 0."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    # _isfinite first: float() of an int past float's range raises OverflowError
    if not _isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def positive(value: Any, name: str, unit: str = "") -> float:
    """``value`` as a float after checking it is a finite number > 0 (``unit``, e.g.
    "metres", is named in the messages)."""
    what = f" ({unit})" if unit else ""
    # float(True) == 1.0 and float("1.2") == 1.2: neither is a number a caller meant
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise TypeError(f"{name} must be a number{what}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number{what}, got {value!r}") from None
    except OverflowError:  # an int past float's range: a number, but not a finite one
        v = math.inf
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0{what}, got {value!r}")
    return v


def whole_number(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int after checking it is an integer (not a bool) >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be an integer, got bool")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}") from None
    if v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    return int(v)


def flag(value: Any, name: str) -> bool:
    """``value`` as a bool after checking it is one (numpy's bool too): ``"no"`` or 1 would
    pass a truthiness test unnoticed."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} must be a bool, got {type(value).__name__}")
    return bool(value)


def choice(value: Any, name: str, options: tuple[str, ...]) -> str:
    """Check a string option."""
    if not isinstance(value, str):
        raise TypeError(
            f"{name} must be a string, one of {', '.join(map(repr, options))}; "
            f"got {type(value).__name__}"
        )
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, options))}; got {value!r}")
    return value


def is_number(value: Any) -> bool:
    """A real number that is not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _isfinite(value: Any) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int past float's range (e.g. 400 digits in a JSON file)
        return False


def is_finite_number(value: Any) -> bool:
    """A real number, not a bool, that is finite (the test of every score before it is shown);
    an int too large for a float is not."""
    return is_number(value) and _isfinite(value)


def is_positive_number(value: Any, *, finite: bool = True) -> bool:
    """A real number > 0, not a bool; finite too unless ``finite=False``."""
    return is_number(value) and value > 0 and (not finite or _isfinite(value))
