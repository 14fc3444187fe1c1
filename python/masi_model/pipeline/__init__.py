"""The experiment pipeline behind ``masi``: preprocess -> train -> evaluate -> report.

A run directory (:mod:`.rundir`) holds everything a step needs from the one before it, so each
step can be rerun alone and an interrupted run resumes. One job per module:

- :mod:`.scenes` loads the scenes of a config (the one dispatcher from a source to a loader);
- :mod:`.experiments` plans the experiments (T_h, T_f, n*: worked out once, by preprocess);
- :mod:`.samples` and :mod:`.datasets` turn scenes into the model's datasets;
- :mod:`.preprocessing`, :mod:`.training`, :mod:`.evaluation`, :mod:`.reporting` are the steps
  and :mod:`.running` runs them in a row; :mod:`.figures` draws the report's plots;
- :mod:`.demo` holds the settings of ``masi demo``.

Nothing here imports torch until a step needs it.
"""

from __future__ import annotations

from pathlib import Path

from ..config import RunConfig
from ..rundir import RunDir
from .datasets import datasets
from .demo import demo_config
from .evaluation import evaluate
from .experiments import Experiment, experiments
from .preprocessing import preprocess
from .reporting import report
from .running import run_all
from .training import train, training_settings


def saved_config(out: Path | str) -> RunConfig:
    """The config saved in a run directory by an earlier step."""
    return RunDir(out).saved_config()


__all__ = [
    "Experiment",
    "RunDir",
    "datasets",
    "demo_config",
    "evaluate",
    "experiments",
    "preprocess",
    "report",
    "run_all",
    "saved_config",
    "train",
    "training_settings",
]
