"""Which epoch's weights a training keeps (``TrainConfig.select``).

``"loss"`` keeps the lowest validation loss. ``"metric"`` keeps the best validation *scores*,
the numbers the user is shown: μ(d_QTC) for F^QTC-4 / F^QTC-6; μ(d_QTC) of F^ts,1 and F^ts,2
and the ego's ADE for F^ts. The untrained model is the first candidate, its output layer set to zero
(:func:`start_model`): for masi's models that is exactly QTC persistence (the persistence
skip alone decides) / constant velocity (the "velocity" residual rule), and a trained epoch replaces
the kept one only when none of its scores is worse than the untrained model's and the mean
of its scores relative to the untrained model's is lower. So the evaluated model is never
worse than its starting point on validation.
"""

from __future__ import annotations

import math

import torch
from torch.utils.data import Dataset

from .settings import TrainConfig

#: The validation scores of each framework (result name, key of the evaluation entry).
SCORES: dict[str, tuple[tuple[str, str], ...]] = {
    "QTC-4": (("QTC-4", "d_qtc_mean"),),
    "QTC-6": (("QTC-6", "d_qtc_mean"),),
    "ts": (("ts,1", "d_qtc_mean"), ("ts,2", "d_qtc_mean"), ("ts,1", "ade_ego")),
}


def start_model(model: torch.nn.Module) -> torch.nn.Module:
    """The first candidate: a copy of the untrained ``model`` whose output layer is zero when
    that makes it its baseline (the persistence skip, a residual rule). Training itself starts
    from the random output layer, which learns faster than a zero one (the layers below it
    get no gradient while it is zero)."""
    import copy

    start = copy.deepcopy(model)
    if getattr(start, "persistence_skip", False) or getattr(start, "residual", "none") != "none":
        with torch.no_grad():
            start.v_y.weight.zero_()
            start.v_y.bias.zero_()
    return start


def validation_scores(
    model: torch.nn.Module, val_ds: Dataset, cfg: TrainConfig, device: torch.device
) -> dict[str, float]:
    """The selection scores of ``model`` on ``val_ds`` ({"QTC-4 d_qtc_mean": ..., ...}),
    scored exactly as the test split is (:func:`masi_model.evaluation.evaluate`)."""
    from ..evaluation.scoring import evaluate

    entries = {
        e["framework"]: e
        for e in evaluate(model, val_ds, batch_size=cfg.eval_batch_size, device=device)
    }
    return {f"{name} {key}": float(entries[name][key]) for name, key in SCORES[cfg.spec.name]}


def relative_score(scores: dict[str, float], start: dict[str, float]) -> float:
    """The mean of ``scores`` relative to the untrained model's (1.0 = the start), or inf
    when any score is worse than the start's (or not finite): such a model is never kept."""
    ratios = []
    for key, base in start.items():
        value = scores[key]
        if not math.isfinite(value) or value > base:
            return math.inf
        ratios.append(value / base if base > 0 else (0.0 if value == 0 else math.inf))
    return sum(ratios) / len(ratios)


def uses_metric(cfg: TrainConfig, val_ds: Dataset | None) -> bool:
    """Whether this training selects by the validation scores."""
    return cfg.select == "metric" and val_ds is not None and len(val_ds) > 0


__all__ = ["SCORES", "relative_score", "start_model", "uses_metric", "validation_scores"]
