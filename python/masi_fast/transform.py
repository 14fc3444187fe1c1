"""Frame transforms between a robot's local frame and the fixed world frame (Rust kernels).

A pose is the robot's ``(x, y, yaw)`` in the world frame at one frame of a scene. A point seen by
the robot at ``p_local`` (x forward, y left) is in the world at ``R(yaw) @ p_local + (x, y)``.
NaN points stay NaN; a frame whose pose holds a NaN maps every point to NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .arguments import as_tracks


def _as_poses(value: Any, name: str = "poses") -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(
            f"{name} must be a real float array of shape (T, 3), got dtype {arr.dtype}"
        )
    if arr.ndim != 2:
        raise ShapeError(f"{name} must have shape (T, 3) (x, y, yaw per frame), got {arr.shape}")
    # The kernel checks the 3 columns and the one row per frame of points (ShapeError).
    arr = np.asarray(arr, dtype=np.float64)
    if np.isinf(arr).any():
        raise ValueError(f"{name} must hold finite values or NaN, found inf")
    return arr


def to_world(points: Any, poses: Any) -> np.ndarray:
    """Map robot-local points to the world frame.

    Args:
        points: (T, N, 2) positions in the robot's frame at each step (x forward, y left),
            NaN where absent.
        poses: (T, 3) robot pose (x, y, yaw) in the world frame per step; yaw in radians.

    Returns:
        New float64 array (T, N, 2): ``R(yaw_t) @ p + (x_t, y_t)``. Inputs are not modified.
    """
    pts = as_tracks(points, "points")
    return _rs.to_world(pts, _as_poses(poses))


def to_local(points: Any, poses: Any) -> np.ndarray:
    """Map world points to the robot's local frame: the inverse of :func:`to_world`.

    Args:
        points: (T, N, 2) world positions, NaN where absent.
        poses: (T, 3) robot pose (x, y, yaw) in the world frame per step.

    Returns:
        New float64 array (T, N, 2): ``R(yaw_t)^T @ (p - (x_t, y_t))``.
    """
    pts = as_tracks(points, "points")
    return _rs.to_local(pts, _as_poses(poses))


def yaw_from_quaternion(
    quaternions: Any, y: Any = None, z: Any = None, w: Any = None
) -> np.ndarray | float:
    """Yaw (rotation about z, radians in [-pi, pi]) of unit quaternions ``(x, y, z, w)``.

    ``yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))``, the z angle of the ZYX (roll-pitch-yaw)
    decomposition. Call it with one quaternion (shape (4,)) -> float, an array (..., 4) ->
    array of shape (...), or the four components ``yaw_from_quaternion(x, y, z, w)`` (scalars
    or arrays that broadcast). Quaternions far from unit norm raise a ValueError (1e-6
    tolerance); NaN rows give NaN.
    """
    parts = (y, z, w)
    if any(p is not None for p in parts):
        if any(p is None for p in parts):
            raise TypeError("yaw_from_quaternion takes one (..., 4) array or all of x, y, z, w")
        comps = [np.asarray(c) for c in (quaternions, *parts)]
        for name, c in zip("xyzw", comps, strict=True):
            if c.dtype.kind not in "fiu":
                raise DTypeError(f"quaternion component {name} must be real, got dtype {c.dtype}")
        quaternions = np.stack(np.broadcast_arrays(*comps), axis=-1)
    arr = np.asarray(quaternions)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(
            f"quaternions must be a real float array of shape (..., 4), got dtype {arr.dtype}"
        )
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ShapeError(f"quaternions must have shape (..., 4) (x, y, z, w), got {arr.shape}")
    flat = np.ascontiguousarray(arr.reshape(-1, 4), dtype=np.float64)
    if np.isinf(flat).any():
        raise ValueError("quaternions must hold finite values or NaN, found inf")
    norm = np.sqrt((flat**2).sum(axis=1))
    bad = np.isfinite(norm) & (np.abs(norm - 1.0) > 1e-6)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"quaternions must be unit quaternions (x, y, z, w): row {i} has norm {norm[i]:.9g}"
        )
    out = _rs.yaw_from_quaternion(flat).reshape(arr.shape[:-1])
    return float(out) if arr.ndim == 1 else out
