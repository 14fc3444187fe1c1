"""The training objective: the loss of a batch (cross-entropy over the QTC dictionary, or the
RMSE / L2 error of the coordinates, plus the optional cluster-membership term of F^ts) and of a
validation pass."""

from __future__ import annotations

import math
from typing import Any

import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from ..frameworks import Framework
from .collective import summed
from .settings import TrainConfig


def _outputs(
    model: torch.nn.Module,
    batch: dict[str, torch.Tensor],
    spec: Framework,
    teacher_forcing: float,
    generator: torch.Generator | None,
    dev: torch.device,
) -> torch.Tensor:
    x = batch["x"].to(dev)
    y = batch["y"].to(dev)
    extra: dict[str, Any] = {}
    if not spec.categorical and "x_mask" in batch:
        extra["x_mask"] = batch["x_mask"].to(dev)
    if spec.categorical and "prior" in batch:
        extra["prior"] = batch["prior"].to(dev)
    if _head(model) is not None:
        extra["raw"] = True  # symbol scores: the loss needs no dictionary-wide softmax
    return model(x, y=y, teacher_forcing=teacher_forcing, generator=generator, **extra)


def _head(model: torch.nn.Module) -> Any:
    """The factored QTC head of a (possibly DDP-wrapped) DA-RNN, or None."""
    return getattr(getattr(model, "module", model), "head", None)


def _main_terms(
    out: torch.Tensor,
    batch: dict[str, torch.Tensor],
    spec: Framework,
    mask_fake: bool,
    ts_loss: str,
    dev: torch.device,
    head: Any = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    x = batch["x"].to(dev)
    y = batch["y"].to(dev)
    if spec.categorical:
        if head is not None:
            ce = head.nll(out, y)
        else:
            c = out.shape[-1]
            ce = F.cross_entropy(out.reshape(-1, c), y.reshape(-1), reduction="none")
            ce = ce.view(y.shape)
        if mask_fake:
            imp = spec.n_classes - 1
            real = ~((x == imp).all(dim=1) & (y == imp).all(dim=1))  # (B, n)
            w = real.unsqueeze(1).expand_as(y).to(ce.dtype)
            return (ce * w).sum(), w.sum()
        return ce.sum(), torch.tensor(float(ce.numel()), device=dev)
    if ts_loss == "l2":
        # Per position, not per coordinate; the epsilon keeps the gradient finite at 0.
        err = torch.sqrt(((out - y) ** 2).sum(dim=-1) + 1e-12)
        w = batch["y_mask"].to(dev).to(err.dtype) if mask_fake else torch.ones_like(err)
        return (err * w).sum(), w.sum()
    se = (out - y) ** 2
    if mask_fake:
        w = batch["y_mask"].to(dev).unsqueeze(-1).expand_as(se).to(se.dtype)
        return (se * w).sum(), w.sum()
    return se.sum(), torch.tensor(float(se.numel()), device=dev)


def membership_term(
    out: torch.Tensor, batch: dict[str, torch.Tensor], radius: float, tau: float
) -> torch.Tensor:
    """Mean logistic loss of "member j is inside R of the ego (and present) at step t".

    The truth: the true ego-member distance is at most ``radius`` and both are present; a
    member that is gone or outside counts as outside. The prediction: ``radius`` minus the
    predicted distance, in units of ``tau`` metres (the ego's predicted position is held
    fixed, so this term moves members only). Only members seen in the history count.
    """
    dev = out.device
    y, ym = batch["y"].to(dev), batch["y_mask"].to(dev)
    seen = batch["x_mask"].to(dev)[:, :, 1:].any(dim=1)  # (B, n*): not fake
    pred = (out[:, :, 1:] - out[:, :, :1].detach()).norm(dim=-1)
    true = (y[:, :, 1:] - y[:, :, :1]).norm(dim=-1)
    inside = ym[:, :, 1:] & ym[:, :, :1] & (true <= radius)
    sign = torch.where(inside, 1.0, -1.0).to(out.dtype)
    loss = F.softplus(sign * (pred - radius) / tau)
    w = seen.unsqueeze(1).expand_as(loss).to(out.dtype)
    return (loss * w).sum() / w.sum().clamp_min(1.0)


def loss_terms(
    model: torch.nn.Module,
    batch: dict[str, torch.Tensor],
    spec: Framework,
    *,
    mask_fake: bool = False,
    teacher_forcing: float = 0.0,
    generator: torch.Generator | None = None,
    device: torch.device | None = None,
    ts_loss: str = "rmse",
) -> tuple[torch.Tensor, torch.Tensor]:
    """(sum of per-element losses, element count) of one batch.

    Cross-entropy over the dictionary for QTC (per label); for ts the squared error per
    coordinate (``ts_loss="rmse"``: the RMSE is sqrt(sum / count)) or the Euclidean error per
    position (``"l2"``: the loss is sum / count).
    """
    dev = device or torch.device("cpu")
    out = _outputs(model, batch, spec, teacher_forcing, generator, dev)
    return _main_terms(out, batch, spec, mask_fake, ts_loss, dev, _head(model))


def objective(
    model: torch.nn.Module,
    batch: dict[str, torch.Tensor],
    cfg: TrainConfig,
    *,
    radius: float | None,
    generator: torch.Generator | None = None,
    device: torch.device | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(training loss to minimise, its main term) of one batch under ``cfg``: the main term is
    :func:`batch_loss` of :func:`loss_terms`; F^ts adds ``membership_weight`` times
    :func:`membership_term`."""
    spec = cfg.spec
    dev = device or torch.device("cpu")
    out = _outputs(model, batch, spec, cfg.teacher_forcing, generator, dev)
    total, count = _main_terms(out, batch, spec, cfg.mask_fake, cfg.ts_loss, dev, _head(model))
    main = batch_loss(total, count, spec, cfg.ts_loss)
    loss = main
    if not spec.categorical and cfg.membership_weight > 0:
        if radius is None:
            raise ValueError("membership_weight > 0 needs the dataset's radius")
        loss = main + cfg.membership_weight * membership_term(
            out, batch, radius, cfg.membership_tau
        )
    return loss, main


def batch_loss(
    total: torch.Tensor, count: torch.Tensor, spec: Framework, ts_loss: str = "rmse"
) -> torch.Tensor:
    """The loss of a batch from its :func:`loss_terms`."""
    mean = total / count.clamp_min(1.0)
    if spec.loss == "rmse" and ts_loss == "rmse":
        return torch.sqrt(mean + 1e-12)
    return mean


def validation_loss(
    net: torch.nn.Module,
    loader: DataLoader | None,
    spec: Framework,
    cfg: TrainConfig,
    device: torch.device,
    world: int,
) -> float | None:
    """The main loss term over the validation set (RMSE, mean L2 error or cross-entropy)."""
    if loader is None:
        return None

    net.eval()
    module = net.module if hasattr(net, "module") else net
    sums = torch.zeros(2, dtype=torch.float64)
    with torch.no_grad():
        for batch in loader:
            total, count = loss_terms(
                module, batch, spec, mask_fake=cfg.mask_fake, device=device, ts_loss=cfg.ts_loss
            )
            sums += torch.tensor([float(total), float(count)], dtype=torch.float64)
    if world > 1:
        sums = summed(sums)
    mean = float(sums[0] / max(float(sums[1]), 1.0))
    return math.sqrt(mean) if spec.loss == "rmse" and cfg.ts_loss == "rmse" else mean
