"""F^ts's shrunk candidates (``TrainConfig.shrink``): an epoch's output layer scaled towards
zero is a path from the trained model to constant velocity, and the selection may keep a
point on it. On the shipped crowds_zara01 excerpt."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from masi_model.training import (  # noqa: E402
    TrainConfig,
    build_model,
    fit,
    selection,  # noqa: E402
)
from masi_model.training.checkpoints import Progress, load_model, save_epoch  # noqa: E402
from masi_model.training.selection import (  # noqa: E402
    epoch_scores,
    parts_to_lists,
    shrunk,
    start_model,
)
from test_selection import _parts  # noqa: E402

SMALL = dict(history=8, future=8, progress=False, num_threads=1)


def _ts_model(val, seed: int = 0):
    """An F^ts model whose output layer is not zero (as after training)."""
    torch.manual_seed(seed)
    model = build_model(TrainConfig.recommended("ts", **SMALL), val)
    with torch.no_grad():
        model.v_y.weight.normal_(0.0, 0.05)
        model.v_y.bias.normal_(0.0, 0.05)
    return model.eval()


def _predict(model, ds):
    from masi_model.evaluation.scoring import predict

    return predict(model, ds, batch_size=64, device="cpu")["pred_coords"]


def test_shrunk_runs_from_constant_velocity_to_the_model():
    _, val, *_ = _parts("ts")
    model = _ts_model(val)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    full, half, zero = (_predict(shrunk(model, f), val) for f in (1.0, 0.5, 0.0))
    assert np.array_equal(full, _predict(model, val), equal_nan=True)
    assert np.array_equal(zero, _predict(start_model(model), val), equal_nan=True)  # cv
    assert not np.allclose(half, full, equal_nan=True)
    assert not np.allclose(half, zero, equal_nan=True)
    for k, v in model.state_dict().items():  # the model itself is not touched
        assert torch.equal(v, before[k]), k
    got = shrunk(model, 0.25).v_y
    assert torch.equal(got.weight, model.v_y.weight * 0.25)
    assert torch.equal(got.bias, model.v_y.bias * 0.25)


def test_shrink_applies_to_ts_with_the_velocity_rule_only():
    """The config holds the factors only where they apply (epoch_scores reads nothing else:
    with () it scores the epoch alone, see test_epoch_scores_keep_the_best_factor)."""
    cfg = TrainConfig.recommended("ts", **SMALL)
    assert cfg.shrink == (0.25, 0.5, 0.75)
    assert TrainConfig.recommended("ts", residual="position", **SMALL).shrink == ()
    qtc = TrainConfig.recommended("QTC-4", shrink=(0.5,), **SMALL)
    assert qtc.shrink == ()
    assert TrainConfig.paper("ts").shrink == ()
    for bad in ((0.0,), (1.0,), (0.5, 2.0), (True,), "0.5"):
        with pytest.raises(ValueError, match="shrink"):
            TrainConfig.recommended("ts", shrink=bad, **SMALL)


def _fake_parts(scale_of):
    """validation_parts by the size of the output layer: each of 10 windows scores
    1 + (s - 0.5)^2 - 0.25 for s = ``scale_of(model)`` (1.0 at s = 0, the least at 0.5)."""

    def parts(model, *_):
        s = scale_of(model)
        value = 1.0 + (s - 0.5) ** 2 - 0.25
        return {"ts,1 ade_ego": (np.full(10, value), np.ones(10))}

    return parts


def test_epoch_scores_keep_the_best_factor(monkeypatch):
    _, val, *_ = _parts("ts")
    model = _ts_model(val)
    w = model.v_y.weight.detach().clone()
    scale = float(w.abs().sum())
    monkeypatch.setattr(
        selection,
        "validation_parts",
        _fake_parts(lambda m: float(m.v_y.weight.detach().abs().sum()) / scale),
    )
    progress = Progress(start_parts=parts_to_lists(_fake_parts(lambda m: 0.0)(None)))
    cfg = TrainConfig.recommended("ts", **SMALL)
    scores, value, cand, factor = epoch_scores(model, val, cfg, "cpu", progress)
    assert factor == 0.5 and value == pytest.approx(0.75)
    assert scores == {"ts,1 ade_ego": pytest.approx(0.75)}
    assert torch.equal(cand.v_y.weight, w * 0.5) and torch.equal(model.v_y.weight, w)
    # off: the epoch's own weights, worse than the start (1.0 at s = 1): no candidate
    off = TrainConfig.recommended("ts", shrink=(), **SMALL)
    scores, value, cand, factor = epoch_scores(model, val, off, "cpu", progress)
    assert factor == 1.0 and cand is model and math.isinf(value)


def test_best_pt_holds_the_candidates_weights(tmp_path):
    _, val, *_ = _parts("ts")
    model = _ts_model(val)
    cfg = TrainConfig.recommended("ts", **SMALL)
    opt = torch.optim.Adam(model.parameters())
    progress = Progress()
    progress.shrink = 0.25
    save_epoch(tmp_path, cfg, model, opt, 0, progress, True, best=shrunk(model, 0.25))
    best = load_model(tmp_path / "checkpoints" / "best.pt")
    last = load_model(tmp_path / "checkpoints" / "last.pt")
    assert torch.equal(best.v_y.weight, model.v_y.weight * 0.25)
    assert torch.equal(last.v_y.weight, model.v_y.weight)
    summary = json.loads((tmp_path / "train_metrics.json").read_text())["summary"]
    assert summary["shrink"] == 0.25


def _tagged(monkeypatch):
    """``shrunk`` copies tagged with their factor, and fake validation scores by the tag:
    the untrained model (output layer zero) 1.0, an epoch's own weights 1.0, factor f
    1 + (f - 0.5)^2 - 0.25 (the least at 0.5)."""
    real = selection.shrunk

    def tagged(model, factor):
        out = real(model, factor)
        out._factor = factor
        return out

    def scale(m):
        if not bool(m.v_y.weight.detach().abs().sum() > 0):
            return 0.0  # the untrained start
        return getattr(m, "_factor", 1.0)

    monkeypatch.setattr(selection, "shrunk", tagged)
    monkeypatch.setattr(selection, "validation_parts", _fake_parts(scale))


def test_a_training_keeps_the_winning_factor_in_best_pt(tmp_path, monkeypatch):
    train, val, *_ = _parts("ts")
    _tagged(monkeypatch)
    cfg = TrainConfig.recommended("ts", epochs=1, batch_size=64, **SMALL)
    res = fit(cfg, train, val, tmp_path / "run")
    ck = tmp_path / "run" / "checkpoints"
    summary = json.loads((tmp_path / "run" / "train_metrics.json").read_text())["summary"]
    assert (res.best_epoch, res.kept, res.shrink, summary["shrink"]) == (1, "trained", 0.5, 0.5)
    assert [r["val_shrink"] for r in res.history] == [0.5]
    best, last = load_model(ck / "best.pt"), load_model(ck / "last.pt")
    assert torch.equal(res.model.v_y.weight, best.v_y.weight)
    assert bool(last.v_y.weight.abs().sum() > 0)  # trained: not the zero start
    assert torch.equal(best.v_y.weight, last.v_y.weight * 0.5)  # the epoch's weights, shrunk
    assert torch.equal(best.v_y.bias, last.v_y.bias * 0.5)
    for name, p in last.state_dict().items():  # the rest of the network is the epoch's
        if not name.startswith("v_y."):
            assert torch.equal(best.state_dict()[name], p), name


def test_a_run_resumed_from_before_the_option_writes_its_metrics(tmp_path):
    """A history whose older rows lack a column (``val_shrink``) still writes its CSV."""
    from masi_model.training.checkpoints import write_metrics

    rows = [{"epoch": 1, "val_score": 1.0}, {"epoch": 2, "val_score": 0.9, "val_shrink": 0.5}]
    write_metrics(tmp_path, rows, {"framework": "ts"})
    lines = (tmp_path / "train_metrics.csv").read_text().splitlines()
    assert lines == ["epoch,val_score,val_shrink", "1,1.0,", "2,0.9,0.5"]


def test_a_fine_tuning_has_no_shrunk_candidates(tmp_path):
    """``init``: the prior is the checkpoint, not constant velocity: no factor applies."""
    cfg = TrainConfig.recommended("ts", init=str(tmp_path / "best.pt"), **SMALL)
    assert cfg.shrink == ()
    for other in ({"select": "loss"}, {"residual": "position"}):  # nor where it cannot apply
        assert TrainConfig.recommended("ts", **other, **SMALL).shrink == ()


def test_a_resumed_training_keeps_what_the_uninterrupted_one_keeps(tmp_path):
    """Interrupted mid-epoch with shrunk candidates on, then rerun: the same epochs, scores,
    factors and best.pt as one uninterrupted run."""
    from test_train import Interrupting

    class Cut(Interrupting):
        __getitems__ = None  # item by item, so that the count reaches the limit

    train, val, *_ = _parts("ts")
    cfg = TrainConfig.recommended("ts", epochs=3, batch_size=64, **SMALL)
    full = fit(cfg, train, val, tmp_path / "full")
    with pytest.raises(KeyboardInterrupt):
        fit(cfg, Cut(train, limit=len(train) + 70), val, tmp_path / "cut")
    from masi_model.training.checkpoints import load_checkpoint

    assert load_checkpoint(tmp_path / "cut" / "checkpoints" / "last.pt")["epoch"] == 0
    again = fit(cfg, train, val, tmp_path / "cut")
    keys = ("train_loss", "val_score", "val_shrink", "best")
    assert [[r[k] for k in keys] for r in again.history] == [
        [r[k] for k in keys] for r in full.history
    ]
    assert (again.best_epoch, again.shrink) == (full.best_epoch, full.shrink)
    a = load_model(full.best_checkpoint).state_dict()
    b = load_model(again.best_checkpoint).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
