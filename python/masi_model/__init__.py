"""masi_model: the DA-RNN and the paper's three frameworks (torch), training and evaluation.

Needs the ``model`` extra: ``pip install 'masi[model]'``.

Rooms (imported lazily, so that ``import masi_model`` does not need torch)::

    model       the DA-RNN and its parts            from masi_model.model import DARNN
    training    settings, loop, checkpoints         from masi_model.training import fit
    evaluation  baselines, scores, result files     from masi_model.evaluation import evaluate
    windows     the windows a model reads           masi_model.windows.dataset.ClusterDataset
    pipeline    the ``masi`` steps over a run directory (:mod:`masi_model.rundir`)
    stream      the online predictor                from masi_model.stream import Predictor
    replay      animations through the predictor    from masi_model.replay import replay
    config      the typed run config (TOML)         from masi_model.config import load
    frameworks  the three frameworks and result names (FRAMEWORKS, RESULT_NAMES)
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
