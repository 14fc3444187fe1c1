"""Coordinates -> QTC labels of the pairs (ego, member), the rule shared by truth and predictions.

:func:`qtc_from_coords` is ``masi_fast.qtc_from_coords`` (the Rust kernel) for the scoring: for a
window (B, T, 1 + n*, 2) the label of pair (slot 0, slot 1 + j) at step t = 1..T-1 describes the
motion from t-1 to t; it is impossible where one of the four points is NaN, and where the
ego-member distance at step t is larger than ``radius``. Non-finite predicted coordinates (a
diverged network) count as absent, and only the C1 / C2 variants are scored.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import masi_fast


def qtc_from_coords(
    coords: Any,
    variant: str,
    radius: float,
    *,
    definition: str = "paper",
    threshold: float = 0.0,
) -> np.ndarray:
    """QTC indices (uint16, (B, T-1, n*)) of the pairs (slot 0, slot 1+j) of a window.

    Args:
        coords: (B, T, 1 + n*, 2) float coordinates, ego in slot 0, NaN where absent/fake.
        variant: "c1" or "c2".
        radius: cluster radius R in metres; a member farther than R at step t is impossible.
            Non-finite coordinates (a diverged prediction) count as absent.
        definition, threshold: as :func:`masi_fast.encode_qtc`.
    """
    arr = np.asarray(coords, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[-1] != 2 or arr.shape[2] < 1:
        raise ValueError(f"coords must have shape (B, T, 1 + n*, 2), got {arr.shape}")
    if np.isinf(arr).any():
        arr = np.where(np.isinf(arr), np.nan, arr)  # a diverged prediction: no position
    if variant not in ("c1", "c2"):
        raise ValueError(f"variant must be 'c1' or 'c2', got {variant!r}")
    return masi_fast.qtc_from_coords(
        arr, variant, float(radius), definition=definition, threshold=threshold
    )


__all__ = ["qtc_from_coords"]
