"""masi_model: the DA-RNN and the paper's three frameworks (torch), training and evaluation.

Needs the ``model`` extra: ``pip install 'masi[model]'``.

Rooms (imported lazily so that ``import masi_model`` does not need torch)::

    masi_model.model        the DA-RNN and its parts             from masi_model.model import DARNN
    masi_model.training     settings, loop, checkpoints          from masi_model.training import TrainConfig, fit, load_model
    masi_model.evaluation   baselines, scores, result files      from masi_model.evaluation import evaluate, ConstantVelocity
    masi_model.windows      the windows a model reads            from masi_model.windows.dataset import ClusterDataset
    masi_model.pipeline     the `masi` steps over a run directory (masi_model.rundir)
    masi_model.stream       the online predictor                 from masi_model.stream import Predictor
    masi_model.replay       animations through the predictor     from masi_model.replay import replay
    masi_model.config       the run config (TOML)                masi_model.frameworks: FRAMEWORKS, RESULT_NAMES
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
