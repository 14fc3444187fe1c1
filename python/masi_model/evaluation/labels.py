"""Coordinates -> QTC labels of the pairs (ego, member), the rule shared by truth and predictions.

:func:`qtc_from_coords` is ``masi_fast.qtc_from_coords`` (the Rust kernel) for the scoring: for a
window (B, T, 1 + n*, 2) the label of pair (slot 0, slot 1 + j) at step t = 1..T-1 describes the
motion from t-1 to t; it is impossible where one of the four points is NaN, and where the
ego-member distance at step t is larger than ``radius``. Non-finite predicted coordinates (a
diverged network) count as absent, and only the C1 / C2 variants are scored.

:class:`QtcOptions` are the QTC options a run's labels are made with (``[samples]``
``definition``, ``threshold``, ``angle_threshold``): a dataset holds them, and every label made
for it -- the true labels, the labels of predicted coordinates, persistence -- uses the same.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

import masi_fast
from masi_fast.arguments import choice, non_negative


@dataclass(frozen=True)
class QtcOptions:
    """How coordinates become QTC symbols (see :func:`masi_fast.encode_qtc`).

    Attributes:
        definition: "paper" or "qsrlib" (which pairs of points the symbols compare).
        threshold: metres of distance change counted as 0 (QSRlib's ``quantisation_factor``;
            a real tracker's jitter needs a few centimetres per step).
        angle_threshold: q6's dead zone (radians of relative angle counted as 0), as
            :func:`masi_fast.encode_qtc`.
    """

    definition: str = "paper"
    threshold: float = 0.0
    angle_threshold: float = 0.0

    def __post_init__(self) -> None:
        choice(self.definition, "definition", masi_fast.DEFINITIONS)
        object.__setattr__(self, "threshold", non_negative(self.threshold, "threshold"))
        object.__setattr__(
            self, "angle_threshold", non_negative(self.angle_threshold, "angle_threshold")
        )

    def as_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``masi_fast.qtc_from_coords`` / ``ClusterDataset``."""
        return asdict(self)

    @classmethod
    def of(cls, ds: Any) -> QtcOptions:
        """The options a dataset holds (looking through ``Subset`` wrappers); the defaults for
        one without them (e.g. a synthetic dataset, labelled with the defaults)."""
        base = ds
        while not hasattr(base, "definition") and hasattr(base, "dataset"):
            base = base.dataset
        return cls(
            getattr(base, "definition", "paper"),
            getattr(base, "threshold", 0.0),
            getattr(base, "angle_threshold", 0.0),
        )


DEFAULT_OPTIONS = QtcOptions()


def qtc_from_coords(
    coords: Any,
    variant: str,
    radius: float,
    options: QtcOptions = DEFAULT_OPTIONS,
) -> np.ndarray:
    """QTC indices (uint16, (B, T-1, n*)) of the pairs (slot 0, slot 1+j) of a window.

    Args:
        coords: (B, T, 1 + n*, 2) float coordinates, ego in slot 0, NaN where absent/fake.
        variant: "c1" or "c2".
        radius: cluster radius R in metres; a member farther than R at step t is impossible.
            Non-finite coordinates (a diverged prediction) count as absent.
        options: the run's :class:`QtcOptions` (the defaults: the paper's, thresholds 0).
    """
    arr = np.asarray(coords, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[-1] != 2 or arr.shape[2] < 1:
        raise ValueError(f"coords must have shape (B, T, 1 + n*, 2), got {arr.shape}")
    if np.isinf(arr).any():
        arr = np.where(np.isinf(arr), np.nan, arr)  # a diverged prediction: no position
    if variant not in ("c1", "c2"):
        raise ValueError(f"variant must be 'c1' or 'c2', got {variant!r}")
    if not isinstance(options, QtcOptions):
        raise TypeError(f"options must be a QtcOptions, got {type(options).__name__}")
    return masi_fast.qtc_from_coords(arr, variant, float(radius), **options.as_kwargs())


__all__ = ["DEFAULT_OPTIONS", "QtcOptions", "qtc_from_coords"]
