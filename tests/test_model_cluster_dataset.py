"""Training, evaluation and the baselines on real ``ClusterDataset`` items (masi_model.windows).

Consistency checks of the model layer (Rust kernels against Rust kernels, through two data
paths); the independent oracle of the kernels is ``masi_fast.reference`` (test_samples*.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import masi_fast
from masi_model.evaluation import evaluate
from masi_model.evaluation.baselines import ConstantVelocity, Persistence
from masi_model.training import TrainConfig, fit
from masi_model.windows import dataset as data

pytestmark = pytest.mark.usefixtures("one_torch_thread")


HISTORY, FUTURE, RADIUS = 4, 3, 2.0


def _scene(seed: int = 0, steps: int = 40, agents: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    vel = rng.normal(0, 0.1, (1, agents, 2)) + rng.normal(0, 0.02, (steps, agents, 2))
    tracks = rng.uniform(-1.5, 1.5, (1, agents, 2)) + np.cumsum(vel, axis=0)
    tracks[:5, 4] = np.nan  # an agent entering late
    tracks[30:, 5] = np.nan  # and one leaving
    return tracks


@pytest.fixture(scope="module")
def datasets():
    tracks = _scene()
    samples = masi_fast.build_samples(tracks, RADIUS, HISTORY, FUTURE)
    return {fw: data.ClusterDataset(tracks, samples, fw) for fw in ("qtc4", "qtc6", "ts")}


def test_contract_attributes(datasets):
    for fw, ds in datasets.items():
        assert ds.framework == fw and ds.history == HISTORY and ds.future == FUTURE
        assert ds.radius == pytest.approx(RADIUS)
        assert ds.n_series == ds.n_members + (fw == "ts")
        assert ds.n_classes == {"qtc4": 82, "qtc6": 730, "ts": None}[fw]
        assert len(ds) > 0


def test_persistence_agrees_between_index_and_coordinate_items(datasets):
    r = {x["framework"]: x for x in evaluate(Persistence(), datasets["ts"])}
    for fw, name in (("qtc4", "persist,1"), ("qtc6", "persist,2")):
        q = evaluate(Persistence(), datasets[fw])[0]
        assert q["framework"] == name
        assert q["d_qtc_mean"] == pytest.approx(r[name]["d_qtc_mean"])
        assert q["accuracy"] == pytest.approx(r[name]["accuracy"])


def test_train_and_evaluate_every_framework(datasets, tmp_path):
    for fw, name in (("qtc4", "QTC-4"), ("qtc6", "QTC-6"), ("ts", "ts")):
        cfg = TrainConfig(
            framework=name,
            batch_size=4,
            epochs=1,
            hidden=8,
            embedding_dim=4,
            max_batches_per_epoch=3,
            progress=False,
        )
        res = fit(cfg, datasets[fw], datasets[fw], tmp_path / fw)
        for row in evaluate(res.model, datasets[fw]):
            assert math.isfinite(row["d_qtc_mean"]) and row["samples"] == len(datasets[fw])
    cv = evaluate(ConstantVelocity(), datasets["ts"])
    assert {r["framework"] for r in cv} == {"cv,1", "cv,2"}
    assert all(math.isfinite(r["ade_ego"]) for r in cv)


def test_true_future_reproduces_true_labels(datasets):
    from masi_model.evaluation.scoring import coords_to_labels

    ds = datasets["ts"]
    items = [ds[i] for i in range(min(len(ds), 32))]
    b = {k: torch.stack([it[k] for it in items]) for k in items[0] if k in ds[0]}
    y = np.where(b["y_mask"].numpy()[..., None], b["y"].numpy(), np.nan)
    for v in ("c1", "c2"):
        lab = coords_to_labels(
            b["anchor"].numpy(), b["anchor_mask"].numpy(), y, b["x_mask"].numpy(), v, ds.radius
        )
        np.testing.assert_array_equal(lab, b[f"y_qtc{v[1]}"].numpy())
