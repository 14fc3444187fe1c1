"""The skips of the categorical frameworks: learned weights on one-hot states added to the
output layer, so that a network whose output layer is zero is a baseline exactly.

- persistence skip: ``w * onehot(last observed state)`` at every future step (zero output =
  QTC persistence);
- velocity skip: ``w_v * onehot(prior[t])`` at future step t, where ``prior`` (B, T_f, n) are
  the QTC states of the members' constant-velocity extrapolation, labelled exactly as the
  ``cv,1`` / ``cv,2`` baselines are (:func:`masi_model.evaluation.baselines.velocity_prior`;
  a ``ClusterDataset`` built with ``velocity_prior=True`` puts them in its batches as
  ``"prior"``). Zero output without the persistence skip = the QTC labels of constant
  velocity.

Each starts where its state has about 90 % of the probability (per symbol with the factored
output, whose "impossible" score has its own weight). With both, the network learns how much
to trust each.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

#: (attribute of the flag, weight, weight of "impossible" (factored output)) per skip.
SKIPS = (
    ("persistence_skip", "skip_weight", "skip_impossible"),
    ("velocity_skip", "vskip_weight", "vskip_impossible"),
)


def init_skips(model: nn.Module) -> None:
    """The learned weights of the model's skips (None for a skip it does not have)."""
    factored = model.head is not None
    for flag, weight, impossible in SKIPS:
        setattr(model, weight, None)
        setattr(model, impossible, None)
        if not getattr(model, flag):
            continue
        # the skip's state starts with ~90 % (per symbol, for the factored output)
        w = math.log(9.0 * (2 if factored else model.n_classes - 1))
        setattr(model, weight, nn.Parameter(torch.tensor(w)))
        if factored:
            w_imp = math.log(9.0 * (model.n_classes - 1))
            setattr(model, impossible, nn.Parameter(torch.tensor(w_imp)))


def _one(model: nn.Module, states: torch.Tensor, weight: str, impossible: str) -> torch.Tensor:
    w = getattr(model, weight)
    if model.head is None:
        return w * nn.functional.one_hot(states.long(), model.n_classes)
    hot = model.head.skip(states)
    return hot * torch.cat([w.expand(hot.shape[-1] - 1), getattr(model, impossible)[None]])


def skip_scores(
    model: nn.Module, last: torch.Tensor, prior: torch.Tensor | None
) -> torch.Tensor | None:
    """What the skips add to the output layer: (B, S, n, out) with S = 1 (the persistence
    skip alone: the same at every step) or T_f; None without skips. ``last`` (B, n) are the
    last observed states, ``prior`` (B, T_f, n) the velocity skip's states."""
    total = None
    if model.skip_weight is not None:
        total = _one(model, last, "skip_weight", "skip_impossible").unsqueeze(1)
    if model.vskip_weight is not None:
        if prior is None:
            raise _missing_prior()
        v = _one(model, prior, "vskip_weight", "vskip_impossible")
        total = v if total is None else total + v
    return total


def _missing_prior() -> ValueError:
    return ValueError(
        "this model has the velocity skip: it needs prior (B, T_f, n), the QTC states "
        "of constant velocity (batch['prior'] of a ClusterDataset built with "
        "velocity_prior=True)"
    )


def _table(model: nn.Module, weight: str, impossible: str) -> np.ndarray:
    """(C, out) float32: row c is what :func:`_one` makes of state c (its weighted one-hot)."""
    c = np.arange(model.n_classes)
    with torch.no_grad():
        return _one(model, torch.from_numpy(c), weight, impossible).float().numpy()


def skip_tables(model: nn.Module) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The (C, out) float32 tables of the velocity skip and of the persistence skip (None
    for a skip the model lacks): row c is what the skip adds for state c. They change only
    with the weights (``masi_model.model.fast`` keeps them beside the exported kernel)."""
    velocity = persistence = None
    if model.vskip_weight is not None:
        velocity = _table(model, "vskip_weight", "vskip_impossible")
    if model.skip_weight is not None:
        persistence = _table(model, "skip_weight", "skip_impossible")
    return velocity, persistence


def skip_rows(
    model: nn.Module,
    last: np.ndarray,
    prior: np.ndarray | None,
    tables: tuple[np.ndarray | None, np.ndarray | None] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """:func:`skip_scores` as the Rust kernel takes it (``skip_rows``): 1 or 2 pairs (table
    (C, out) float32, states (B, S, n) int64), the velocity skip's first; the kernel adds,
    per step, each pair's table row of its state, two rows summed first — the float32 values
    of :func:`skip_scores` (a one-hot times its weight is exact, and the two skips' sum is
    commutative), without making the (B, T_f, n, out) array. None without skips.
    ``tables``: the model's :func:`skip_tables` if already made."""
    velocity, persistence = skip_tables(model) if tables is None else tables
    parts = []
    if velocity is not None:
        if prior is None:
            raise _missing_prior()
        parts.append((velocity, prior))
    if persistence is not None:
        parts.append((persistence, last[:, None]))
    return [(t, np.ascontiguousarray(s, dtype=np.int64)) for t, s in parts] or None


__all__ = ["SKIPS", "init_skips", "skip_rows", "skip_scores", "skip_tables"]
