"""Evaluation: the baselines (constant velocity, QTC persistence), QTC labels of predicted
coordinates, the d_QTC and displacement scores, the scoring of a model on a test set, and the
files that show the results (metrics.json / .csv, report.md tables)."""

from __future__ import annotations

from .. import require_torch

require_torch()

from .baselines import ConstantVelocity, Persistence  # noqa: E402  (after the torch check)
from .scoring import compare_to_baselines, evaluate, predict, predict_batch  # noqa: E402

__all__ = [
    "ConstantVelocity",
    "Persistence",
    "compare_to_baselines",
    "evaluate",
    "predict",
    "predict_batch",
]
