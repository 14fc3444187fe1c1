"""Each framework, trained briefly with masi's recommended settings on synthetic clusters,
beats its baseline on held-out samples by a stated margin (turning walkers: constant velocity
and "nothing changes" are good, but not the best, forecasts)."""

from __future__ import annotations

import pytest

from masi_model.evaluation import evaluate
from masi_model.evaluation.baselines import ConstantVelocity, Persistence
from masi_model.training import TrainConfig, fit
from masi_model.windows.synthetic import SyntheticClusters

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SHAPE = dict(history=6, future=6, n_members=3, radius=3.0, turn_std=0.15)


def _data(key: str) -> tuple[SyntheticClusters, SyntheticClusters, SyntheticClusters]:
    return tuple(
        SyntheticClusters(n, key, seed=s, **SHAPE) for n, s in ((768, 1), (256, 2), (256, 3))
    )


def _fit(framework: str, key: str, tmp_path, lr: float):
    """The last epoch of the lowest validation loss: what the network learns (the choice by
    the validation scores, masi's default, is tested in test_selection.py; on 256 validation
    samples it follows their noise, a few per cent either way)."""
    train, val, test = _data(key)
    cfg = TrainConfig.recommended(
        framework,
        history=6,
        epochs=8,
        batch_size=32,
        hidden=32,
        lr=lr,
        progress=False,
        select="loss",
    )
    return fit(cfg, train, val, tmp_path).model, test


def _score(rows: list[dict], name: str, key: str = "d_qtc_mean") -> float:
    return next(r[key] for r in rows if r["framework"] == name)


def test_ts_beats_constant_velocity_on_held_out_turns(tmp_path):
    model, test = _fit("ts", "ts", tmp_path, lr=2e-3)
    ts, cv = evaluate(model, test), evaluate(ConstantVelocity(), test)
    assert _score(ts, "ts,1", "ade_ego") < 0.9 * _score(cv, "cv,1", "ade_ego")
    assert _score(ts, "ts,1") < _score(cv, "cv,1")
    assert _score(ts, "ts,2") < _score(cv, "cv,2")


# Measured margins on these held-out samples: QTC-4 about 5 %, QTC-6 about 1 % below
# persistence (whose masked d_QTC stays lower: the models trade in-cluster accuracy for
# predicting who leaves the cluster, which the unmasked d_QTC rewards).
@pytest.mark.parametrize(
    "framework, key, name, bound",
    [("QTC-4", "qtc4", "persist,1", 0.97), ("QTC-6", "qtc6", "persist,2", 0.995)],
)
def test_qtc_beats_persistence_on_held_out_samples(tmp_path, framework, key, name, bound):
    model, test = _fit(framework, key, tmp_path, lr=1e-2)
    got = _score(evaluate(model, test), framework)
    base = _score(evaluate(Persistence(), test), name)
    assert got < bound * base, (got, base)
