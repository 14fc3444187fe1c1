"""Which epoch's weights a training keeps (``TrainConfig.select``).

``"loss"`` keeps the lowest validation loss. ``"metric"`` keeps the best validation *scores*,
the numbers the user is shown: μ(d_QTC) for F^QTC-4 / F^QTC-6; μ(d_QTC) of F^ts,1 and F^ts,2
and the ego's ADE for F^ts. The untrained model is the first candidate, its output layer set
to zero (:func:`start_model`): for masi's models that is exactly QTC persistence (the
persistence skip alone decides) / constant velocity (the "velocity" residual rule). A QTC
model with the velocity skip has a second untrained candidate, the velocity skip alone (the
QTC states of constant velocity, ``kept = "velocity"``), which replaces persistence as the
starting point when it beats it on validation by the same rule as a trained epoch. A trained
epoch can replace it only when none of its scores is worse than the untrained model's and at
least one is better by more than ``select_margin`` standard errors of the paired per-window
difference (validation sets of a small scene are a few hundred overlapping windows: a lucky
epoch must not pass for a better model); among those, the lowest mean of the scores relative
to the untrained model's wins. So the evaluated model is never worse than its starting point
on validation. F^ts's epochs are candidates with their correction to constant velocity
shrunk too (``TrainConfig.shrink``: the output layer scaled by each factor), a path from the
trained model to its baseline that a small validation set can choose on.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ..frameworks import RESULT_VARIANT
from .settings import TrainConfig

#: Per score, the per-window (numerator, denominator) whose sums' ratio is the score.
Parts = dict[str, tuple[np.ndarray, np.ndarray]]

#: The validation scores of each framework (result name, key of the evaluation entry).
SCORES: dict[str, tuple[tuple[str, str], ...]] = {
    "QTC-4": (("QTC-4", "d_qtc_mean"),),
    "QTC-6": (("QTC-6", "d_qtc_mean"),),
    "ts": (("ts,1", "d_qtc_mean"), ("ts,2", "d_qtc_mean"), ("ts,1", "ade_ego")),
}


def is_its_baseline_at_zero(model: torch.nn.Module) -> bool:
    """Whether a zero output layer makes ``model`` exactly its baseline: QTC persistence (the
    persistence skip) or constant velocity (the "velocity" residual rule)."""
    return bool(getattr(model, "persistence_skip", False)) or (
        getattr(model, "residual", "none") == "velocity"
    )


def start_model(model: torch.nn.Module, kind: str = "baseline") -> torch.nn.Module:
    """An untrained candidate: a copy of the untrained ``model`` whose output layer is zero
    when that makes it a baseline. ``kind`` "baseline": its baseline
    (:func:`is_its_baseline_at_zero`; the velocity skip, if any, set to zero); "velocity":
    the velocity skip alone (the persistence skip set to zero), the QTC states of constant
    velocity. Training itself starts from the random output layer, which learns faster than
    a zero one (the layers below it get no gradient while it is zero)."""
    import copy

    from ..model.skips import SKIPS, init_skips

    off = {"baseline": "velocity_skip", "velocity": "persistence_skip"}.get(kind)
    if off is None:
        raise ValueError(f"kind must be 'baseline' or 'velocity', got {kind!r}")
    if kind == "velocity" and not getattr(model, "velocity_skip", False):
        raise ValueError("kind='velocity' needs a model with the velocity skip")
    start = copy.deepcopy(model)
    init_skips(start)  # the untrained skips: a fine-tuning's model holds its checkpoint's
    if kind == "velocity" or is_its_baseline_at_zero(start):
        # the skip's own weights: those of the flag being switched off
        names = next(names for flag, *names in SKIPS if flag == off)
        with torch.no_grad():
            for p in (start.v_y.weight, start.v_y.bias, *(getattr(start, n, None) for n in names)):
                if p is not None:
                    p.zero_()
    return start


def start_kinds(model: torch.nn.Module) -> tuple[str, ...]:
    """The untrained candidates of ``model`` (:func:`start_model`'s kinds), the first the
    default starting point."""
    velocity = bool(getattr(model, "velocity_skip", False))
    if not velocity:
        return ("baseline",)
    return ("baseline", "velocity") if model.persistence_skip else ("velocity",)


def validation_parts(
    model: torch.nn.Module, val_ds: Dataset, cfg: TrainConfig, device: torch.device
) -> Parts:
    """The selection scores of ``model`` on ``val_ds`` window by window, scored exactly as
    the test split is (:func:`masi_model.evaluation.predict`): per score key ("QTC-4
    d_qtc_mean", ...) the per-window sums and counts (of label distances, or of the ego's
    position errors)."""
    import masi_fast

    from ..evaluation.scoring import predict

    got = predict(model, val_ds, batch_size=cfg.eval_batch_size, device=device)
    parts: Parts = {}
    for name, key in SCORES[cfg.spec.name]:
        if key == "ade_ego":
            err = np.linalg.norm(got["pred_coords"][:, :, 0] - got["true_coords"][:, :, 0], axis=-1)
            # a non-finite prediction stays in (a diverged epoch's score is not finite and
            # cannot replace the start; left out, the rest alone could look better)
            mask = got["coord_mask"][:, :, 0]
            num, den = np.where(mask, err, 0.0).sum(axis=1), mask.sum(axis=1).astype(np.float64)
        else:
            true, pred = got["labels"][name]
            d = masi_fast.conceptual_distance(true, pred, RESULT_VARIANT[name])
            d = d.astype(np.float64)
            num = d.reshape(d.shape[0], -1).sum(axis=1)
            den = np.full(d.shape[0], float(d[0].size))
        parts[f"{name} {key}"] = (num, den)
    return parts


def scores_of(parts: Parts) -> dict[str, float]:
    """The scores of :func:`validation_parts` (sum of numerators / sum of denominators)."""
    return {k: float(num.sum() / max(den.sum(), 1e-300)) for k, (num, den) in parts.items()}


def validation_scores(
    model: torch.nn.Module, val_ds: Dataset, cfg: TrainConfig, device: torch.device
) -> dict[str, float]:
    """The selection scores of ``model`` on ``val_ds`` ({"QTC-4 d_qtc_mean": ..., ...}),
    equal to :func:`masi_model.evaluation.evaluate`'s numbers of the same names."""
    return scores_of(validation_parts(model, val_ds, cfg, device))


def relative_score(parts: Parts, start: Parts, margin: float = 0.0) -> float:
    """The mean of the scores of ``parts`` relative to the untrained model's ``start`` (1.0 =
    the start), or inf when the candidate may not replace the start: a score worse than the
    start's (or not finite), or none better by more than ``margin`` standard errors of the
    paired per-window difference."""
    ratios, better = [], False
    for key, (base_num, den) in start.items():
        num = parts[key][0]
        total = den.sum()
        diff = float((num - base_num).sum() / total)
        if not math.isfinite(diff) or diff > 0:
            return math.inf
        n = len(num)
        se = math.sqrt(n * float(np.var(num - base_num))) / total if n > 1 else 0.0
        better = better or diff + margin * se < 0
        base, value = float(base_num.sum() / total), float(num.sum() / total)
        ratios.append(value / base if base > 0 else (0.0 if value == 0 else math.inf))
    if not better:
        return math.inf
    return float(sum(ratios) / len(ratios))


def parts_to_lists(parts: Parts) -> dict[str, Any]:
    """``parts`` as plain lists (for a checkpoint: ``torch.load(weights_only=True)``)."""
    return {k: [num.tolist(), den.tolist()] for k, (num, den) in parts.items()}


def parts_from_lists(data: dict[str, Any]) -> Parts:
    """Inverse of :func:`parts_to_lists`."""
    return {
        k: (np.asarray(num, dtype=np.float64), np.asarray(den, dtype=np.float64))
        for k, (num, den) in data.items()
    }


def first_candidates(
    cfg: TrainConfig,
    model: torch.nn.Module,
    val_ds: Dataset,
    device: torch.device,
    progress: Any,
    out: Any,
    rank: int,
) -> None:
    """select = "metric": the untrained baselines (and the ``init`` checkpoint) as the first
    candidates, ``best.pt`` the better of them. The starting point every later candidate
    must beat is the first baseline, or the second (the velocity skip alone) where it beats
    the first by the selection's rule."""
    kinds = start_kinds(model)
    start = start_model(model, kinds[0])
    start_parts = validation_parts(start, val_ds, cfg, device)
    kept = kinds[0]
    for kind in kinds[1:]:
        cand = start_model(model, kind)
        parts = validation_parts(cand, val_ds, cfg, device)
        if relative_score(parts, start_parts, cfg.select_margin) < math.inf:
            start, start_parts, kept = cand, parts, kind
    progress.start_parts = parts_to_lists(start_parts)
    progress.best_scores = scores_of(start_parts)
    progress.best_val, progress.best_epoch, progress.kept = 1.0, -1, kept
    progress.start = kept
    best = start
    if cfg.init:
        parts = validation_parts(model, val_ds, cfg, device)
        score = relative_score(parts, start_parts, cfg.select_margin)
        if score < progress.best_val:
            progress.best_val, progress.best_scores, progress.kept = score, scores_of(parts), "init"
            best = model
    if rank == 0:
        from .checkpoints import save_start

        save_start(out, cfg, best, progress)


def shrunk(model: torch.nn.Module, factor: float) -> torch.nn.Module:
    """A copy of ``model`` whose output layer (``v_y``) is scaled by ``factor``: with the
    "velocity" rule, each step's predicted change of velocity shrunk towards constant
    velocity (``factor`` 0 is constant velocity exactly, 1 the model)."""
    import copy

    out = copy.deepcopy(model)
    with torch.no_grad():
        out.v_y.weight.mul_(factor)
        out.v_y.bias.mul_(factor)
    return out


def epoch_scores(
    model: torch.nn.Module, val_ds: Dataset, cfg: TrainConfig, device: Any, progress: Any
) -> tuple[dict[str, float], float, torch.nn.Module, float]:
    """A trained epoch's candidate: its validation scores, its :func:`relative_score` against
    the untrained model's (kept in ``progress``), the model and its shrink factor -- the
    epoch's weights (1.0) or the copy :func:`shrunk` by the factor of ``cfg.shrink`` whose
    relative score is lowest (a tie keeps the larger). ``TrainConfig`` holds () wherever
    shrinking does not apply (F^QTC, another rule, fine-tuning)."""
    start = parts_from_lists(progress.start_parts or {})

    def scored(factor: float) -> tuple[dict[str, float], float, torch.nn.Module, float]:
        cand = model if factor == 1.0 else shrunk(model, factor)
        parts = validation_parts(cand, val_ds, cfg, device)
        return scores_of(parts), relative_score(parts, start, cfg.select_margin), cand, factor

    best = scored(1.0)
    for factor in sorted(cfg.shrink, reverse=True):
        cand = scored(factor)
        if cand[1] < best[1]:
            best = cand
    return best


def uses_metric(cfg: TrainConfig, val_ds: Dataset | None) -> bool:
    """Whether this training selects by the validation scores."""
    return cfg.select == "metric" and val_ds is not None and len(val_ds) > 0


__all__ = [
    "SCORES",
    "Parts",
    "is_its_baseline_at_zero",
    "epoch_scores",
    "first_candidates",
    "parts_from_lists",
    "parts_to_lists",
    "relative_score",
    "scores_of",
    "shrunk",
    "start_kinds",
    "start_model",
    "uses_metric",
    "validation_parts",
    "validation_scores",
]
