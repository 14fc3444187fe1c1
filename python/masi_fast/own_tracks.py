"""F^ts's strangers in their own frame (``masi_model.evaluation.own_frame``), in one Rust pass.

A member that never came within ``near_m`` of the ego over the history (both seen at a step)
and that is itself the ego of a window of the same part and start takes that window's ego
track, moved by its position relative to this ego (``anchor``); every other track is copied.
``masi_fast.reference.cluster.strangers_own_tracks`` is its numpy twin.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .arguments import as_int_array, non_negative


def _real(value: Any, name: str, ndim: int, dtype: Any) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(f"{name} must be a real float array, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise ShapeError(f"{name} must have {ndim} axes, got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=dtype)


def _ints(value: Any, name: str, ndim: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu" and arr.size:
        raise DTypeError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise ShapeError(f"{name} must have {ndim} axes, got shape {arr.shape}")
    # as_int_array: a uint64 too large for int64 is refused, not wrapped to -1 (a fake member)
    return np.ascontiguousarray(as_int_array(arr, name))


def strangers_own_tracks(
    coords: Any,
    x: Any,
    x_mask: Any,
    anchor: Any,
    part: Any,
    ego: Any,
    start: Any,
    members: Any,
    near_m: float = 1.2,
) -> np.ndarray:
    """Predicted tracks with every stranger's taken from its own window.

    Args:
        coords: (B, T_f, 1 + n*, 2) predicted positions relative to each ego's last observed
            position (slot 0 the ego).
        x, x_mask: the windows' histories (B, T_h, 1 + n*, 2), rounded to float32 as a batch
            holds them, and where each series is seen (B, T_h, 1 + n*) bool.
        anchor: (B, 1 + n*, 2) each series' position at the last observed step, float32.
        part, ego, start: (B,) integers, which window each row is (scene, ego column, first
            step); the first row of a (part, ego, start) is that ego's own window.
        members: (B, n*) integers, the members' columns (-1 a fake series).
        near_m: a member seen within this distance of the ego at some step is a companion.

    Returns:
        float64 (B, T_f, 1 + n*, 2), a new array.
    """
    c = _real(coords, "coords", 4, np.float64)
    if np.isinf(c).any():
        raise ValueError("coords must hold finite positions or NaN (absent), found inf")
    xs = _real(x, "x", 4, np.float32)
    a = _real(anchor, "anchor", 3, np.float32)
    m = np.asarray(x_mask)
    if m.dtype != np.bool_:
        raise DTypeError(f"x_mask must be a bool array, got dtype {m.dtype}")
    if m.ndim != 3:
        raise ShapeError(f"x_mask must be a (B, T_h, 1 + n*) bool array, got shape {m.shape}")
    m = np.ascontiguousarray(m)
    ids = [_ints(v, k, 1) for k, v in (("part", part), ("ego", ego), ("start", start))]
    mem = _ints(members, "members", 2)
    near = non_negative(near_m, "near_m")
    return _rs.strangers_own_tracks(c, xs, m, a, *ids, mem, near)


__all__ = ["strangers_own_tracks"]
