"""The training objective: the loss of a batch (cross-entropy over the QTC dictionary, or the
RMSE of the coordinates) and of a validation pass."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from .frameworks import Framework
from .train_config import TrainConfig


def loss_terms(
    model: torch.nn.Module,
    batch: dict[str, torch.Tensor],
    spec: Framework,
    *,
    mask_fake: bool = False,
    teacher_forcing: float = 0.0,
    generator: torch.Generator | None = None,
    device: torch.device | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(sum of per-element losses, element count) of one batch.

    Cross-entropy over the dictionary for QTC (per label), squared error per coordinate for ts
    (the RMSE is sqrt(sum / count)).
    """
    dev = device or torch.device("cpu")
    x = batch["x"].to(dev)
    y = batch["y"].to(dev)
    out = model(x, y=y, teacher_forcing=teacher_forcing, generator=generator)
    if spec.categorical:
        c = out.shape[-1]
        ce = F.cross_entropy(out.reshape(-1, c), y.reshape(-1), reduction="none").view(y.shape)
        if mask_fake:
            imp = spec.n_classes - 1
            real = ~((x == imp).all(dim=1) & (y == imp).all(dim=1))  # (B, n)
            w = real.unsqueeze(1).expand_as(y).to(ce.dtype)
            return (ce * w).sum(), w.sum()
        return ce.sum(), torch.tensor(float(ce.numel()), device=dev)
    se = (out - y) ** 2
    if mask_fake:
        w = batch["y_mask"].to(dev).unsqueeze(-1).expand_as(se).to(se.dtype)
        return (se * w).sum(), w.sum()
    return se.sum(), torch.tensor(float(se.numel()), device=dev)


def batch_loss(total: torch.Tensor, count: torch.Tensor, spec: Framework) -> torch.Tensor:
    mean = total / count.clamp_min(1.0)
    return torch.sqrt(mean + 1e-12) if spec.loss == "rmse" else mean


def validation_loss(
    net: torch.nn.Module,
    loader: DataLoader | None,
    spec: Framework,
    cfg: TrainConfig,
    device: torch.device,
    world: int,
) -> float | None:
    if loader is None:
        return None
    import torch.distributed as dist

    net.eval()
    module = net.module if hasattr(net, "module") else net
    sums = torch.zeros(2, dtype=torch.float64)
    with torch.no_grad():
        for batch in loader:
            total, count = loss_terms(module, batch, spec, mask_fake=cfg.mask_fake, device=device)
            sums += torch.tensor([float(total), float(count)], dtype=torch.float64)
    if world > 1:
        dist.all_reduce(sums)
    mean = float(sums[0] / max(float(sums[1]), 1.0))
    return math.sqrt(mean) if spec.loss == "rmse" else mean
