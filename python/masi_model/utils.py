"""Small helpers shared by training and evaluation: device choice, GPU sync, dataset attributes
(atomic writes live in :mod:`masi_model.files`)."""

from __future__ import annotations

from typing import Any

import torch


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """``"auto"`` -> CUDA when available, else CPU; anything else is passed to torch.device."""
    if isinstance(device, torch.device):
        return device
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(
            f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got {device!r}"
        ) from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} asked for CUDA but no GPU is visible; use 'cpu'")
    return dev


def sync(device: torch.device) -> None:
    """Wait for queued GPU work (for honest timings); no-op on the CPU."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def dataset_attr(ds: Any, name: str, what: str = "the dataset") -> Any:
    """Attribute ``name`` of a ClusterDataset-like dataset, looking through Subsets."""
    from torch.utils.data import Subset

    base = ds
    while isinstance(base, Subset):
        base = base.dataset
    if not hasattr(base, name):
        raise TypeError(f"{what} must be a ClusterDataset-like dataset with .{name}")
    return getattr(base, name)


def default_threads() -> int:
    """torch CPU threads for training when the config leaves it open: 1, because the small
    batches of the DA-RNN gain little from a second thread and lose much when another
    process shares the cores."""
    return 1
