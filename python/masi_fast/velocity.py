"""Constant velocity's QTC states: what a QTC model's velocity skip starts from.

:func:`velocity_states` extrapolates the history of coordinate windows (the layout of
:func:`masi_fast.coord_windows`) at each series' last velocity and labels the result by the
true labels' rule (:func:`masi_fast.qtc_from_coords`), in one Rust pass: the ``cv,1`` /
``cv,2`` labels of the same windows. ``masi_fast.reference.cluster.velocity_states`` is its
pure-Python twin.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .qtc import _options as _qtc_options
from .samples import _count, _radius, _steps


def velocity_states(
    windows: Any,
    history: int,
    future: int,
    variant: str,
    radius: float,
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
) -> np.ndarray:
    """QTC indices of constant velocity over the ``future`` steps after the history.

    Args:
        windows: (B, T >= history, 1 + n*, 2) coordinates, slot 0 the ego, NaN = absent or
            fake (steps after ``history`` are ignored). They are rounded to float32 first, as
            a model's batch holds them.
        history: T_h, the steps observed; the last one is where the prediction starts.
        future: T_f, the steps predicted.
        variant: "b", "c1" or "c2"; ``radius``: R, beyond which a pair is impossible.

    Every series present at the last history step (x not NaN) moves on by its last step
    (zero when it was missing the step before); a series missing there is absent over the
    whole horizon.

    Returns:
        uint16 (B, future, n*): entry [b, t, j] the state of (ego, member j) for the motion
        from predicted step t - 1 (the last observed step for t = 0) to step t.
    """
    arr = np.asarray(windows)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(f"windows must be a real float array (B, T, 1 + n*, 2), got {arr.dtype}")
    # the history lies in the windows; the future is only the output's length (a huge one is
    # a MemoryError naming the output)
    h, f = _steps(history, "history"), _count(future, "future", minimum=0)
    if arr.ndim != 4 or arr.shape[3] != 2 or arr.shape[2] < 1 or arr.shape[1] < h:
        raise ShapeError(
            f"windows must have shape (B, T >= history = {h}, 1 + n*, 2), got {arr.shape}"
        )
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if np.isinf(arr[:, :h]).any():
        raise ValueError("windows must hold finite coordinates or NaN (absent), found inf")
    opts = _qtc_options(variant, definition, threshold, angle_threshold)
    return _rs.velocity_states(arr, h, f, _radius(radius), *opts)


__all__ = ["velocity_states"]
