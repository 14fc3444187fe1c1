"""The run's QTC options (``[samples]`` definition, threshold, angle_threshold) reach every
label: the true labels, the labels of predicted coordinates (constant velocity, F^ts) and
persistence. People drifting 1 cm per step, with a 5 cm threshold: every true state is "all
0"; labelled with the default threshold 0, constant velocity and persistence would call them
moving, and score badly against a truth they predict exactly."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

import masi_fast  # noqa: E402
from masi_model import config  # noqa: E402
from masi_model.evaluation import evaluate  # noqa: E402
from masi_model.evaluation.baselines import ConstantVelocity, Persistence  # noqa: E402
from masi_model.evaluation.labels import QtcOptions  # noqa: E402
from masi_model.windows.build import cluster_dataset, limit  # noqa: E402
from masi_model.windows.dataset import ClusterDataset  # noqa: E402


def _drifting(n_agents: int = 5, steps: int = 40, seed: int = 0) -> np.ndarray:
    """Agents near each other, each at its own constant 1 cm per step."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-0.8, 0.8, (n_agents, 2))
    angle = rng.uniform(0, 2 * np.pi, n_agents)
    vel = 0.01 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    t = np.arange(steps, dtype=np.float64)[:, None, None]
    return start[None] + t * vel[None]


def _samples(tracks: np.ndarray) -> masi_fast.Samples:
    return masi_fast.build_samples(tracks, 3.0, 5, 6, max_members=4)


def _scores(ds):
    baselines = (ConstantVelocity(), Persistence())
    return {r["framework"]: r for b in baselines for r in evaluate(b, ds, device="cpu")}


@pytest.mark.parametrize("definition", ["paper", "qsrlib"])
def test_baselines_label_with_the_datasets_threshold(definition):
    tracks = _drifting()
    ds = ClusterDataset(tracks, _samples(tracks), "ts", definition=definition, threshold=0.05)
    assert len(ds) > 10
    truth = ds.get_batch(np.arange(len(ds)))
    real = truth["y_qtc1"] != masi_fast.impossible_index("c1")
    assert real.any()
    all_zero = masi_fast.qtc_index(np.zeros((1, 4), dtype=np.int8), "c1")[0]
    assert (truth["y_qtc1"].numpy()[real.numpy()] == all_zero).all()
    scores = _scores(ds)
    # nobody moves by more than the threshold: every state is "0" and persists, and constant
    # velocity (exact on straight, steady tracks) says so too
    for name in ("cv,1", "cv,2", "persist,1", "persist,2"):
        assert scores[name]["d_qtc_mean"] == 0.0, name
    # labelled with threshold 0, the same drift is motion: the scores of the same baselines
    # would be far from 0 (what the evaluation gave before it read the dataset's options)
    ds0 = ClusterDataset(tracks, _samples(tracks), "ts", definition=definition)
    moving = ds0.get_batch(np.arange(len(ds0)))["y_qtc1"].numpy()
    assert (moving[real.numpy()] != all_zero).mean() > 0.9


def test_qtc_options_follow_subsets_and_concatenations():
    tracks = _drifting()
    ds = cluster_dataset("ts", tracks, _samples(tracks), options=QtcOptions("qsrlib", 0.05, 0.1))
    sub = limit(ds, 5, seed=0)
    assert QtcOptions.of(sub) == QtcOptions("qsrlib", 0.05, 0.1)
    assert QtcOptions.of(object()) == QtcOptions()


def test_the_run_config_carries_the_options_to_the_datasets():
    cfg = config.resolve({"samples": {"threshold": 0.05, "definition": "qsrlib"}})
    assert cfg.samples.qtc_options() == QtcOptions("qsrlib", 0.05, 0.0)
    assert config.resolve().samples.qtc_options() == QtcOptions()
    for bad in ({"threshold": -0.1}, {"angle_threshold": float("nan")}, {"definition": "x"}):
        with pytest.raises(config.ConfigError, match="samples\\."):
            config.resolve({"samples": bad})


def test_qtc_options_refuse_bad_values():
    with pytest.raises(ValueError, match="threshold"):
        QtcOptions(threshold=-1.0)
    with pytest.raises(ValueError, match="definition"):
        QtcOptions(definition="nope")
