"""Model selection by the validation scores (``select = "metric"``): the untrained model is
exactly its baseline, it is the first candidate, and the kept weights are never worse than it
on validation. On a real scene (the shipped crowds_zara01 excerpt)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

import masi_fast  # noqa: E402
from masi_model.evaluation import evaluate  # noqa: E402
from masi_model.evaluation.baselines import ConstantVelocity, Persistence  # noqa: E402
from masi_model.training import TrainConfig, build_model, fit  # noqa: E402
from masi_model.training.selection import relative_score, start_model, validation_scores  # noqa: E402
from masi_model.windows.build import cluster_dataset  # noqa: E402
from masi_model.windows.dataset import split_rows  # noqa: E402

EXCERPT = Path(__file__).parent / "data" / "ethucy" / "crowds_zara01_excerpt.txt"
KEYS = {"QTC-4": "qtc4", "QTC-6": "qtc6", "ts": "ts"}


def _parts(framework: str, radius: float = 3.7, history: int = 8, future: int = 8):
    """(train, val, test, all) of the excerpt: 300 steps, split 60/20/20 in time (at 80/10/10
    the last 30 steps hold no whole window)."""
    scene = masi_fast.load_ethucy(EXCERPT)
    samples = masi_fast.build_samples(scene.tracks, radius, history, future, max_members=8)
    rows = split_rows(samples, "chronological", (0.6, 0.2, 0.2), seed=0, n_steps=scene.n_frames)
    parts = [cluster_dataset(KEYS[framework], scene.tracks, samples, rows=r) for r in rows]
    return (*parts, cluster_dataset(KEYS[framework], scene.tracks, samples))


def _by_name(entries):
    return {e["framework"]: e for e in entries}


@pytest.mark.parametrize(
    "framework, options",
    [
        ("QTC-4", {}),
        ("QTC-6", {}),
        ("QTC-4", {"output": "dictionary"}),
        ("QTC-6", {"decode": "argmax"}),
    ],
)
def test_the_untrained_qtc_model_is_persistence(framework, options):
    *_, test = _parts(framework)
    cfg = TrainConfig.recommended(framework, history=8, future=8, **options)
    model = start_model(build_model(cfg, test))
    ours = _by_name(evaluate(model, test, device="cpu"))[framework]
    base = evaluate(Persistence(), test, device="cpu")[0]
    assert ours["samples"] == base["samples"] > 50
    assert ours["d_qtc_mean"] == base["d_qtc_mean"]
    assert ours["accuracy"] == base["accuracy"]


def test_the_untrained_ts_model_is_constant_velocity():
    *_, test = _parts("ts")
    model = start_model(build_model(TrainConfig.recommended("ts", history=8, future=8), test))
    ours = _by_name(evaluate(model, test, device="cpu"))
    base = _by_name(evaluate(ConstantVelocity(), test, device="cpu"))
    assert ours["ts,1"]["ade_ego"] == pytest.approx(base["cv,1"]["ade_ego"], abs=1e-6)
    for v in ("1", "2"):  # float32 rotation noise may flip a symbol at threshold 0, rarely
        assert ours[f"ts,{v}"]["d_qtc_mean"] == pytest.approx(
            base[f"cv,{v}"]["d_qtc_mean"], rel=0.01
        )


def test_relative_score_refuses_any_worse_score():
    start = {"a": 2.0, "b": 1.0}
    assert relative_score(start, start) == 1.0
    assert relative_score({"a": 1.0, "b": 0.5}, start) == 0.5
    assert math.isinf(relative_score({"a": 0.1, "b": 1.01}, start))
    assert math.isinf(relative_score({"a": float("nan"), "b": 0.5}, start))


@pytest.mark.parametrize("framework", ["QTC-4", "ts"])
def test_the_kept_model_is_never_worse_than_its_start_on_validation(tmp_path, framework):
    train, val, *_ = _parts(framework)
    cfg = TrainConfig.recommended(
        framework, history=8, future=8, epochs=3, batch_size=64, progress=False, num_threads=1
    )
    res = fit(cfg, train, val, tmp_path / "run")
    assert res.start_scores is not None and res.best_scores is not None
    for key, start in res.start_scores.items():
        assert res.best_scores[key] <= start, key
    again = validation_scores(res.model, val, cfg, res.model.v_y.weight.device)
    assert again == pytest.approx(res.best_scores, rel=1e-9)


def test_a_diverging_training_keeps_the_untrained_model(tmp_path):
    """An absurd learning rate makes every epoch worse than persistence: the kept model is the
    untrained one (best epoch 0), which scores exactly as persistence on the validation set."""
    train, val, *_ = _parts("QTC-6")
    cfg = TrainConfig.recommended(
        "QTC-6",
        history=8,
        future=8,
        epochs=2,
        batch_size=32,
        lr=50.0,
        grad_clip=None,
        progress=False,
        num_threads=1,
    )
    res = fit(cfg, train, val, tmp_path / "run")
    assert res.best_epoch == 0
    assert all(not math.isfinite(r["val_score"]) or r["val_score"] >= 1.0 for r in res.history)
    ours = _by_name(evaluate(res.model, val, device="cpu"))["QTC-6"]
    assert ours["d_qtc_mean"] == evaluate(Persistence(), val, device="cpu")[0]["d_qtc_mean"]
    assert np.isfinite(ours["d_qtc_mean"])
