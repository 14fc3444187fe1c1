"""masi_model: the DA-RNN and the paper's three frameworks (torch), training and evaluation.

Needs the ``model`` extra: ``pip install 'masi[model]'``.

Main entry points (imported lazily so that ``import masi_model`` does not need torch)::

    from masi_model.train import TrainConfig, fit, load_model
    from masi_model.evaluate import evaluate
    from masi_model.baselines import ConstantVelocity, Persistence
    from masi_model.frameworks import FRAMEWORKS, RESULT_NAMES
"""

from __future__ import annotations


def require_torch():
    """Import torch or fail with the install command."""
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "masi_model needs PyTorch: install it with  pip install 'masi[model]'"
        ) from exc
    return torch
