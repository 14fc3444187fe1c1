"""Training: the settings (:class:`TrainConfig`), the loop (:func:`fit`), the data loaders,
losses, augmentation, checkpoints (resume, best model) and torch's CPU threads."""

from __future__ import annotations

from .. import require_torch

require_torch()

# Public names, imported after the torch check.
from .checkpoints import ResumeMismatch, load_checkpoint, load_model  # noqa: E402
from .loop import TrainResult, build_model, fit, learning_rate  # noqa: E402
from .settings import TrainConfig  # noqa: E402

__all__ = [
    "ResumeMismatch",
    "TrainConfig",
    "TrainResult",
    "build_model",
    "fit",
    "learning_rate",
    "load_checkpoint",
    "load_model",
]
