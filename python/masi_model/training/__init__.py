"""Training: the settings (:class:`TrainConfig`), the loop (:func:`fit`), the data loaders,
losses, augmentation, checkpoints (resume, best model) and torch's CPU threads.

``training.settings`` needs no torch (the run config reads its defaults from it); the public
names below are imported on first use, after the torch check."""

from __future__ import annotations

from importlib import import_module
from typing import Any

#: Public names and the module that defines each.
_HOMES = {
    "ResumeMismatch": "checkpoints",
    "load_checkpoint": "checkpoints",
    "load_model": "checkpoints",
    "TrainResult": "loop",
    "build_model": "loop",
    "fit": "loop",
    "learning_rate": "loop",
    "TrainConfig": "settings",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    if _HOMES[name] != "settings":
        from .. import require_torch

        require_torch()
    return getattr(import_module(f"{__name__}.{_HOMES[name]}"), name)
