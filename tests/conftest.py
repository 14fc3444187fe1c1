"""Shared fixtures: where the data is, and one torch thread for the small model tests.

Real data comes in two sizes: the excerpts shipped in ``tests/data`` (always there) and the full
data sets in ``$MASI_SHARED_DATA`` or the checkout's sibling ``../shared/data`` (tests that
need them skip without them).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXCERPTS = ROOT / "tests" / "data"


def _shared_data() -> Path:
    env = os.environ.get("MASI_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


SHARED_DATA = _shared_data()
SHARED_SETS = ("ethucy", "jrdb_format_sample", "qsrlib_vectors")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the full shared data; skips the test when it is absent."""
    missing = [name for name in SHARED_SETS if not (SHARED_DATA / name).is_dir()]
    if missing:
        pytest.skip(f"shared data not found at {SHARED_DATA} (no {', '.join(missing)})")
    return SHARED_DATA


@pytest.fixture(scope="session")
def excerpts() -> Path:
    """Path of the real-data excerpts shipped with the repository (``tests/data``)."""
    return EXCERPTS


@pytest.fixture
def one_torch_thread():
    """Small models on a small shared CPU: one torch thread is faster and steadier."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def quick_demo(tmp_path_factory):
    """A ``masi demo --quick`` run directory (trained once for the whole session)."""
    from masi_model.cli import main

    out = tmp_path_factory.mktemp("demo") / "run"
    assert main(["demo", "--quick", "--out", str(out)]) == 0
    return out


def trained_models(run_dir: Path, windows: int):
    """(experiment, trained model, batch of its first ``windows`` test windows) of every
    experiment of a run directory."""
    import numpy as np

    from masi_model.pipeline.datasets import datasets
    from masi_model.pipeline.experiments import planned
    from masi_model.rundir import RunDir

    run = RunDir(run_dir)
    cfg = run.saved_config()
    roles = run.load_scenes(cfg)
    for exp in planned(cfg, roles, run.preprocess_record()):
        test = datasets(cfg, roles, exp)["test"]
        yield exp, run.load_model(cfg, exp.key), test.get_batch(np.arange(min(len(test), windows)))


@pytest.fixture(scope="session")
def load_bench():
    """``load_bench(name)``: the script ``benches/<name>.py`` loaded as a module (benches are
    scripts, not a package)."""
    import importlib.util

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, ROOT / "benches" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load
