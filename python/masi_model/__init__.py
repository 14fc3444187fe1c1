"""masi_model: the DA-RNN and the paper's three frameworks (torch), training and evaluation.

Needs the ``model`` extra: ``pip install 'masi[model]'``.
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
