"""Reference frame transforms: one point at a time, straight from the definition.

world = R(yaw) @ local + (x, y), R(yaw) = [[cos yaw, -sin yaw], [sin yaw, cos yaw]];
local = R(yaw)^T @ (world - (x, y)). NaN points, and every point of a frame whose pose holds a
NaN, are NaN.
"""

from __future__ import annotations

import math

import numpy as np


def _frame(points: np.ndarray, pose: np.ndarray, inverse: bool) -> np.ndarray:
    out = np.full(points.shape, np.nan)
    x, y, yaw = (float(v) for v in pose)
    if math.isnan(x) or math.isnan(y) or math.isnan(yaw):
        return out
    c, s = math.cos(yaw), math.sin(yaw)
    for i, (px, py) in enumerate(points):
        if math.isnan(px) or math.isnan(py):
            continue
        if inverse:
            dx, dy = px - x, py - y
            out[i] = (c * dx + s * dy, -s * dx + c * dy)
        else:
            out[i] = (c * px - s * py + x, s * px + c * py + y)
    return out


def to_world(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T, N, 2) local points -> world, with poses (T, 3)."""
    pts = np.asarray(points, dtype=np.float64)
    out = np.full(pts.shape, np.nan)
    for t in range(pts.shape[0]):
        out[t] = _frame(pts[t], poses[t], False)
    return out


def to_local(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T, N, 2) world points -> robot-local, with poses (T, 3)."""
    pts = np.asarray(points, dtype=np.float64)
    out = np.full(pts.shape, np.nan)
    for t in range(pts.shape[0]):
        out[t] = _frame(pts[t], poses[t], True)
    return out


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw of the unit quaternion (x, y, z, w): atan2(2(wz + xy), 1 - 2(y^2 + z^2))."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
