"""Scores: the paper's d_QTC statistics, categorical accuracy, per-step curves and ADE/FDE.

d_QTC is ``masi_fast.conceptual_distance`` (impossible symbols taken literally as 10, as in the
paper); its mean and std are normalised over labels (series), T_f and samples
(``masi_fast.distance_stats``). The masked variant keeps only positions whose *true* state is
not impossible (the true member is inside the cluster).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import masi_fast


def _finite_or_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _stats(d: np.ndarray) -> masi_fast.DistanceStats:
    if d.size == 0:
        return masi_fast.DistanceStats(float("nan"), float("nan"), 0)
    return masi_fast.DistanceStats(float(d.mean()), float(d.std()), int(d.size))


def label_scores(true_idx: Any, pred_idx: Any, variant: str) -> dict[str, Any]:
    """d_QTC statistics, accuracy and per-step curves for (S, T_f, n*) index arrays.

    Returns a dict with d_qtc_mean, d_qtc_std, d_qtc_masked_mean, d_qtc_masked_std,
    d_qtc_masked_count, accuracy, accuracy_masked, d_qtc_per_step, d_qtc_masked_per_step,
    accuracy_per_step (lists of T_f floats; None where a step has no position) and labels
    (number of scored positions).
    """
    t = np.asarray(true_idx)
    p = np.asarray(pred_idx)
    if t.shape != p.shape or t.ndim != 3:
        raise ValueError(
            f"true_idx and pred_idx must both be (S, T_f, n*), got {t.shape} and {p.shape}"
        )
    # one distance pass; the statistics as masi_fast.distance_stats takes them
    d = masi_fast.conceptual_distance(t, p, variant).astype(np.float64)
    real = t != masi_fast.impossible_index(variant)
    full = _stats(d)
    masked = _stats(d[real])
    hit = t == p
    steps = t.shape[1]
    per_step, per_step_masked, acc_step = [], [], []
    for k in range(steps):
        dk, rk, hk = d[:, k], real[:, k], hit[:, k]
        per_step.append(_finite_or_none(dk.mean()) if dk.size else None)
        per_step_masked.append(_finite_or_none(dk[rk].mean()) if rk.any() else None)
        acc_step.append(_finite_or_none(hk.mean()) if hk.size else None)
    return {
        "d_qtc_mean": _finite_or_none(full.mean),
        "d_qtc_std": _finite_or_none(full.std),
        "d_qtc_masked_mean": _finite_or_none(masked.mean),
        "d_qtc_masked_std": _finite_or_none(masked.std),
        "d_qtc_masked_count": masked.count,
        "accuracy": _finite_or_none(hit.mean()) if hit.size else None,
        "accuracy_masked": _finite_or_none(hit[real].mean()) if real.any() else None,
        "d_qtc_per_step": per_step,
        "d_qtc_masked_per_step": per_step_masked,
        "accuracy_per_step": acc_step,
        "labels": int(t.size),
    }


def displacement_errors(pred: Any, true: Any, mask: Any) -> dict[str, float | None]:
    """ADE/FDE in metres for the ego (slot 0) and the members (slots 1..).

    Args:
        pred, true: (S, T_f, 1 + n*, 2) coordinates; mask: (S, T_f, 1 + n*) True where the
            position is scored (the evaluation: the truth is real and the series was seen in
            the history). ADE averages over every scored position; FDE over those at the
            last step. A non-finite prediction at a scored position (a diverged network)
            makes the score None: none is left out, which would score the rest alone.
    """
    p = np.asarray(pred, dtype=np.float64)
    y = np.asarray(true, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    err = np.linalg.norm(p - y, axis=-1)
    out: dict[str, float | None] = {}
    for name, sl in (("ego", slice(0, 1)), ("members", slice(1, None))):
        e, mk = err[:, :, sl], m[:, :, sl]
        out[f"ade_{name}"] = _finite_or_none(e[mk].mean()) if mk.any() else None
        last, mk_last = e[:, -1], mk[:, -1]
        out[f"fde_{name}"] = _finite_or_none(last[mk_last].mean()) if mk_last.any() else None
    return out


__all__ = ["displacement_errors", "label_scores"]
