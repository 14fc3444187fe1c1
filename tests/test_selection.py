"""Model selection by the validation scores (``select = "metric"``): the untrained model is
exactly its baseline, it is the first candidate, and the kept weights are never worse than it
on validation. On a real scene (the shipped crowds_zara01 excerpt)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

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


def _parts_of(**scores):
    """Per-window parts: each key's windows all equal to its value (no spread)."""
    return {k: (np.full(10, float(v)), np.ones(10)) for k, v in scores.items()}


def test_relative_score_refuses_any_worse_score_and_lucky_ones():
    start = _parts_of(a=2.0, b=1.0)
    assert math.isinf(relative_score(start, start))  # nothing better: not a replacement
    assert relative_score(_parts_of(a=1.0, b=0.5), start) == 0.5
    assert math.isinf(relative_score(_parts_of(a=0.1, b=1.01), start))
    assert math.isinf(relative_score(_parts_of(a=float("nan"), b=0.5), start))
    # better on average by 0.1, but the windows disagree: +-1 around it
    rng = np.random.default_rng(0)
    noisy = rng.choice([-1.0, 1.0], 10) - 0.1
    lucky = {"a": (start["a"][0] + noisy, np.ones(10)), "b": start["b"]}
    assert relative_score(lucky, start, margin=0.0) < 1.0
    assert math.isinf(relative_score(lucky, start, margin=2.0))


def test_validation_scores_are_the_evaluations_numbers():
    train, val, *_ = _parts("ts")
    model = build_model(TrainConfig.recommended("ts", history=8, future=8), val)
    got = validation_scores(model, val, TrainConfig.recommended("ts", history=8, future=8), "cpu")
    entries = _by_name(evaluate(model, val, device="cpu"))
    assert got["ts,1 d_qtc_mean"] == pytest.approx(entries["ts,1"]["d_qtc_mean"], rel=1e-12)
    assert got["ts,2 d_qtc_mean"] == pytest.approx(entries["ts,2"]["d_qtc_mean"], rel=1e-12)
    assert got["ts,1 ade_ego"] == pytest.approx(entries["ts,1"]["ade_ego"], rel=1e-9)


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
    assert all(r["val_score"] is None or not math.isfinite(r["val_score"]) for r in res.history)
    ours = _by_name(evaluate(res.model, val, device="cpu"))["QTC-6"]
    assert ours["d_qtc_mean"] == evaluate(Persistence(), val, device="cpu")[0]["d_qtc_mean"]
    assert np.isfinite(ours["d_qtc_mean"])


@pytest.mark.parametrize("framework, baseline", [("QTC-4", "persist,1"), ("QTC-6", "persist,2")])
def test_trained_qtc_is_not_worse_than_persistence_on_a_held_out_real_scene(
    tmp_path, framework, baseline
):
    """The shipped zara01 excerpt: trained on its first 60 %, chosen on the next 20 %, scored on
    the last 20 % (never seen): at most 2 % above persistence (the issue's bound), and the
    kept model is at or below it on validation."""
    train, val, test, _ = _parts(framework, radius=1.2)
    cfg = TrainConfig.recommended(
        framework, history=8, future=8, epochs=10, batch_size=64, progress=False, num_threads=1
    )
    res = fit(cfg, train, val, tmp_path / "run")
    ours = _by_name(evaluate(res.model, test, device="cpu"))[framework]["d_qtc_mean"]
    base = _by_name(evaluate(Persistence(), test, device="cpu"))[baseline]["d_qtc_mean"]
    assert ours <= 1.02 * base, (ours, base, res.best_epoch)
    val_ours = _by_name(evaluate(res.model, val, device="cpu"))[framework]["d_qtc_mean"]
    assert val_ours <= evaluate(Persistence(), val, device="cpu")[0]["d_qtc_mean"]


def test_fake_series_are_predicted_absent_whatever_the_network_says():
    from masi_model.evaluation import predict_batch

    *_, ds = _parts("QTC-6")
    model = build_model(TrainConfig.recommended("QTC-6", history=8, future=8), ds)
    with torch.no_grad():  # a network that calls every series "all 0", loudly
        model.v_y.weight.zero_()
        model.v_y.bias.fill_(0.0)
        model.v_y.bias.view(model.n_series, -1)[:, 1::3] = 100.0  # the "0" of each symbol
    batch = ds.get_batch(np.arange(len(ds)))
    imp = masi_fast.impossible_index("c2")
    fake = (batch["x"] == imp).all(dim=1).numpy()
    assert 0 < fake.mean() < 1
    got = predict_batch(model, batch, framework="qtc6", radius=3.7, future=8, with_probs=True)
    pred = got.labels["QTC-6"]
    assert (pred.transpose(0, 2, 1)[fake] == imp).all()
    assert (pred.transpose(0, 2, 1)[~fake] != imp).all()
    assert np.allclose(got.probs.transpose(0, 2, 1, 3)[fake][..., imp], 1.0)


def test_fine_tuning_starts_from_the_init_checkpoint_and_records_it(tmp_path):
    """``init``: the weights come from the checkpoint, the run records which file (and its
    hash), and the checkpoint itself is a candidate: with no epochs to train it is kept when
    it beats the baseline on validation."""
    import json

    train, val, *_ = _parts("QTC-4")
    small = dict(history=8, future=8, batch_size=64, progress=False, num_threads=1)
    first = fit(TrainConfig.recommended("QTC-4", epochs=4, **small), train, val, tmp_path / "a")
    ck = str(first.best_checkpoint)
    cfg = TrainConfig.recommended("QTC-4", epochs=0, init=ck, **small)
    again = fit(cfg, train, val, tmp_path / "b")
    record = json.loads((tmp_path / "b" / "config.json").read_text())["init"]
    assert record["checkpoint"] == ck and len(record["sha256"]) == 64
    if first.kept == "trained":  # the first run beat the baseline: its weights are kept
        assert again.kept == "init"
        assert again.best_scores == pytest.approx(first.best_scores)
        for a, b in zip(again.model.state_dict().values(), first.model.state_dict().values()):
            assert torch.equal(a, b)
    else:
        assert again.kept == "baseline"
    with pytest.raises(ValueError, match="hidden"):
        fit(
            TrainConfig.recommended("QTC-4", epochs=1, init=ck, hidden=8, **small),
            train,
            val,
            tmp_path / "c",
        )


def test_the_baseline_of_a_fine_tuning_is_persistence_whatever_its_checkpoints_skips():
    """A shipped checkpoint that kept its velocity start has its persistence skip at zero: the
    fine-tuning's "baseline" candidate (a copy of it, output layer zeroed) was then a model of
    all-zero logits, not persistence. The start candidates take the untrained skips."""
    import torch

    train, val, *_ = _parts("QTC-6")
    cfg = TrainConfig.recommended("QTC-6", history=8, future=8, progress=False)
    untrained = build_model(cfg, train)
    loaded = build_model(cfg, train)
    with torch.no_grad():
        loaded.skip_weight.zero_()
        loaded.skip_impossible.zero_()
    cpu = torch.device("cpu")
    want = validation_scores(start_model(untrained), val, cfg, cpu)
    assert validation_scores(start_model(loaded), val, cfg, cpu) == want
    persistence = evaluate(Persistence(), val, batch_size=64)
    assert want["QTC-6 d_qtc_mean"] == pytest.approx(
        _by_name(persistence)["persist,2"]["d_qtc_mean"]
    )


def test_a_kept_baseline_is_scored_as_the_baseline(tmp_path):
    """A run whose trainings all diverge (an absurd learning rate) keeps every untrained
    baseline; the evaluation then reports exactly the baselines' numbers for the models."""
    from masi_model import pipeline
    from masi_model.pipeline.demo import demo_config

    cfg = demo_config(quick=True).updated(
        {"train": {"lr": 50.0, "grad_clip": 0.0}, "report": {"replay": False}}
    )
    out = tmp_path / "run"
    pipeline.preprocess(cfg, out)
    pipeline.train(cfg, out)
    results = pipeline.evaluate(cfg, out)
    models = [r for r in results if not r["framework"].startswith(("cv", "persist"))]
    assert models and all(r["kept"] == "baseline" for r in models)
    twin = {"QTC-4": "persist,1", "QTC-6": "persist,2", "ts,1": "cv,1", "ts,2": "cv,2"}
    for r in models:
        base = next(
            b
            for b in results
            if b["framework"] == twin[r["framework"]]
            and (b["radius_m"], b["horizon_s"]) == (r["radius_m"], r["horizon_s"])
        )
        assert r["d_qtc_mean"] == base["d_qtc_mean"], r["framework"]
