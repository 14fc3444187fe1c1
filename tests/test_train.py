"""Training loop: over-fit, determinism, resume == uninterrupted, early stopping, files."""

from __future__ import annotations

import csv
import json

import pytest
import torch

from masi_model.evaluation import evaluate
from masi_model.training.loop import (
    ResumeMismatch,
    TrainConfig,
    fit,
    load_checkpoint,
    load_model,
)
from masi_model.windows.synthetic import SyntheticClusters

pytestmark = pytest.mark.usefixtures("one_torch_thread")


SMALL = {"hidden": 16, "embedding_dim": 6, "progress": False, "device": "cpu"}


class Interrupting(torch.utils.data.Dataset):
    """Forwards to a dataset and raises after ``limit`` items (a crash mid-epoch)."""

    def __init__(self, base, limit):
        self.base, self.limit, self.calls = base, limit, 0

    def __len__(self):
        return len(self.base)

    def __getitem__(self, i):
        self.calls += 1
        if self.calls > self.limit:
            raise KeyboardInterrupt("simulated interruption")
        return self.base[i]

    def __getattr__(self, name):
        if name in ("base", "limit", "calls"):
            raise AttributeError(name)
        return getattr(self.base, name)


def test_paper_defaults():
    q = TrainConfig.paper("QTC-4")
    assert (q.history, q.batch_size, q.epochs, q.hidden, q.lr) == (10, 10, 120, 256, 1e-3)
    t = TrainConfig.paper("ts")
    assert (t.history, t.batch_size, t.epochs, t.hidden, t.lr) == (5, 5, 80, 256, 1e-3)
    assert TrainConfig.paper("qtc6").framework == "QTC-6"
    assert not q.mask_fake and q.teacher_forcing == 0.0
    assert TrainConfig.paper("ts", epochs=2).epochs == 2
    with pytest.raises(ValueError, match="unknown"):
        TrainConfig.paper("ts", epoch=2)
    assert TrainConfig.from_dict(q.to_dict()) == q


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"framework": "QTC-5"}, "framework"),
        ({"lr": -1.0}, "lr"),
        ({"batch_size": 0}, "batch_size"),
        ({"teacher_forcing": 2.0}, "teacher_forcing"),
        ({"patience": 0}, "patience"),
        ({"history": 1}, "history"),
        ({"max_batches_per_epoch": 0}, "max_batches_per_epoch"),
    ],
)
def test_config_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**kw)


def test_dataset_mismatch(tmp_path):
    ds = SyntheticClusters(4, "ts", history=3, future=2)
    with pytest.raises(ValueError, match="'qtc4' dataset"):
        fit(TrainConfig(framework="QTC-4", **SMALL), ds, None, tmp_path)
    with pytest.raises(ValueError, match="history"):
        fit(TrainConfig(framework="ts", history=5, **SMALL), ds, None, tmp_path)
    other = SyntheticClusters(4, "ts", history=3, future=2, n_members=5)
    with pytest.raises(ValueError, match="val_ds"):
        fit(TrainConfig(framework="ts", **SMALL), ds, other, tmp_path)
    with pytest.raises(ValueError, match="val_ds is 'qtc4'"):
        fit(TrainConfig(framework="ts", **SMALL), ds, SyntheticClusters(4, "qtc4"), tmp_path)


def test_empty_training_set(tmp_path):
    ds = SyntheticClusters(4, "qtc4", history=3, future=2)
    with pytest.raises(ValueError, match="empty"):
        fit(
            TrainConfig(framework="QTC-4", **SMALL), torch.utils.data.Subset(ds, []), None, tmp_path
        )
    with pytest.raises(TypeError, match="TrainConfig"):
        fit({"framework": "QTC-4"}, ds, None, tmp_path)


def test_overfit_drives_d_qtc_to_zero(tmp_path):
    ds = SyntheticClusters(20, "qtc4", history=4, future=4, n_members=3, seed=3)
    # 60 epochs were borderline: torch 2.16 on one thread left one label wrong (d_QTC 0.18);
    # 100 reach 0 on one and two threads and on seeds 3 and 4
    cfg = TrainConfig(
        framework="QTC-4",
        batch_size=10,
        epochs=100,
        lr=1e-2,
        **dict(SMALL, hidden=32, embedding_dim=8),
    )
    res = fit(cfg, ds, None, tmp_path)
    r = evaluate(res.model, ds)[0]
    assert r["framework"] == "QTC-4"
    assert r["d_qtc_mean"] < 0.1, r["d_qtc_mean"]
    assert r["accuracy"] > 0.97
    assert res.history[-1]["train_loss"] < 0.2 * res.history[0]["train_loss"]


def test_overfit_ts_reduces_rmse(tmp_path):
    ds = SyntheticClusters(20, "ts", history=4, future=4, n_members=2, seed=3)
    cfg = TrainConfig(framework="ts", batch_size=10, epochs=25, lr=1e-2, **dict(SMALL, hidden=32))
    res = fit(cfg, ds, ds, tmp_path)
    assert res.history[-1]["val_loss"] < 0.5 * res.history[0]["val_loss"]
    assert res.best_val_loss == min(h["val_loss"] for h in res.history)


@pytest.mark.parametrize("framework", ["QTC-6", "ts"])
def test_resume_equals_uninterrupted(tmp_path, framework):
    key = "qtc6" if framework == "QTC-6" else "ts"
    train = SyntheticClusters(14, key, history=3, future=3, n_members=2, seed=4)
    val = SyntheticClusters(6, key, history=3, future=3, n_members=2, seed=5)
    cfg = TrainConfig(framework=framework, batch_size=4, epochs=4, teacher_forcing=0.5, **SMALL)
    full = fit(cfg, train, val, tmp_path / "full")
    # crash in the middle of epoch 3 (epochs 1-2 checkpointed), then rerun the same command
    broken = Interrupting(train, limit=2 * 14 + 5)
    with pytest.raises(KeyboardInterrupt):
        fit(cfg, broken, val, tmp_path / "cut")
    ck = load_checkpoint(tmp_path / "cut" / "checkpoints" / "last.pt")
    assert ck["epoch"] == 1  # 0-based: two finished epochs
    again = fit(cfg, train, val, tmp_path / "cut")
    assert [h["train_loss"] for h in again.history] == [h["train_loss"] for h in full.history]
    assert [h["val_loss"] for h in again.history] == [h["val_loss"] for h in full.history]
    a = load_checkpoint(full.last_checkpoint)["model"]
    b = load_checkpoint(again.last_checkpoint)["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)
    # a finished run resumed again does nothing more
    done = fit(cfg, train, val, tmp_path / "cut")
    assert len(done.history) == 4


def test_a_crash_between_the_checkpoint_writes_resumes_to_the_same_best(tmp_path, monkeypatch):
    from masi_model.training import checkpoints

    train = SyntheticClusters(14, "ts", history=3, future=3, n_members=2, seed=4)
    val = SyntheticClusters(6, "ts", history=3, future=3, n_members=2, seed=5)
    cfg = TrainConfig(framework="ts", batch_size=4, epochs=4, **SMALL)
    full = fit(cfg, train, val, tmp_path / "full")
    kept = load_checkpoint(tmp_path / "full" / "checkpoints" / "best.pt")["epoch"]
    assert kept >= 0  # a trained epoch (the test needs one that writes best.pt)
    real = checkpoints.save_checkpoint

    def dies_writing_the_kept_best(path, state):
        if path.name == "best.pt" and state.get("epoch") == kept:
            raise KeyboardInterrupt  # the kept epoch's best.pt: last.pt used to be written
        return real(path, state)

    monkeypatch.setattr(checkpoints, "save_checkpoint", dies_writing_the_kept_best)
    with pytest.raises(KeyboardInterrupt):
        fit(cfg, train, val, tmp_path / "cut")
    monkeypatch.setattr(checkpoints, "save_checkpoint", real)
    again = fit(cfg, train, val, tmp_path / "cut")
    assert again.best_epoch == full.best_epoch
    a = load_checkpoint(tmp_path / "full" / "checkpoints" / "best.pt")
    b = load_checkpoint(tmp_path / "cut" / "checkpoints" / "best.pt")
    assert a["epoch"] == b["epoch"]
    for k in a["model"]:
        torch.testing.assert_close(a["model"][k], b["model"][k], rtol=0, atol=0)


def test_deterministic_for_a_seed(tmp_path):
    ds = SyntheticClusters(10, "qtc4", history=3, future=2, n_members=2, seed=1)
    cfg = TrainConfig(framework="QTC-4", batch_size=3, epochs=2, **SMALL)
    a = fit(cfg, ds, ds, tmp_path / "a")
    b = fit(cfg, ds, ds, tmp_path / "b")
    assert [h["train_loss"] for h in a.history] == [h["train_loss"] for h in b.history]
    c = fit(TrainConfig(**dict(cfg.to_dict(), seed=1)), ds, ds, tmp_path / "c")
    assert [h["train_loss"] for h in c.history] != [h["train_loss"] for h in a.history]


def test_resume_refuses_other_config(tmp_path):
    ds = SyntheticClusters(6, "qtc4", history=3, future=2, n_members=2)
    fit(TrainConfig(framework="QTC-4", batch_size=3, epochs=1, **SMALL), ds, None, tmp_path)
    with pytest.raises(ResumeMismatch, match="lr") as err:
        fit(
            TrainConfig(framework="QTC-4", batch_size=3, epochs=1, lr=0.1, **SMALL),
            ds,
            None,
            tmp_path,
        )
    assert isinstance(err.value, ValueError) and err.value.fields == ("lr",)
    assert err.value.path == tmp_path / "checkpoints" / "last.pt"
    other = TrainConfig(framework="QTC-4", batch_size=2, epochs=3, **dict(SMALL, hidden=8))
    with pytest.raises(ResumeMismatch) as err:
        fit(other, ds, None, tmp_path)
    assert err.value.fields == ("batch_size", "hidden")  # epochs may differ: a larger budget
    # ... under the cosine schedule, whose decay spans all the epochs, with a warning
    cosine = dict(framework="QTC-4", batch_size=3, lr_schedule="cosine", **SMALL)
    fit(TrainConfig(epochs=1, **cosine), ds, None, tmp_path / "cosine")
    with pytest.warns(UserWarning, match="not the run an uninterrupted 2-epoch training"):
        fit(TrainConfig(epochs=2, **cosine), ds, None, tmp_path / "cosine")
    # resume=False starts over
    r = fit(
        TrainConfig(framework="QTC-4", batch_size=3, epochs=1, lr=0.1, **SMALL),
        ds,
        None,
        tmp_path,
        resume=False,
    )
    assert len(r.history) == 1


def test_files_and_early_stopping(tmp_path):
    train = SyntheticClusters(12, "qtc4", history=3, future=2, n_members=2, seed=1)
    val = SyntheticClusters(6, "qtc4", history=3, future=2, n_members=2, seed=2)
    # lr so large that validation quickly stops improving
    cfg = TrainConfig(framework="QTC-4", batch_size=4, epochs=30, lr=0.5, patience=2, **SMALL)
    res = fit(cfg, train, val, tmp_path)
    assert res.stopped_early and res.stop_reason == "patience" and len(res.history) < 30
    vals = [h["val_loss"] for h in res.history]
    assert res.best_epoch == vals.index(min(vals)) + 1
    assert all(v >= min(vals) for v in vals[res.best_epoch :])  # patience epochs without gain
    assert len(vals) - res.best_epoch == 2
    conf = json.loads((tmp_path / "config.json").read_text())
    assert conf["train"]["framework"] == "QTC-4" and conf["model"]["n_classes"] == 82
    rows = list(csv.DictReader((tmp_path / "train_metrics.csv").open()))
    assert len(rows) == len(res.history)
    assert float(rows[0]["train_loss"]) == pytest.approx(res.history[0]["train_loss"])
    js = json.loads((tmp_path / "train_metrics.json").read_text())
    assert js["summary"]["best_epoch"] == res.best_epoch and len(js["epochs"]) == len(rows)
    assert not list(tmp_path.rglob("*.tmp"))  # atomic writes leave no temp files
    best = load_model(res.best_checkpoint)
    x = torch.stack([val[i]["x"] for i in range(3)])
    torch.testing.assert_close(best(x), res.model.eval()(x))
    ck = load_checkpoint(res.best_checkpoint)
    assert ck["epoch"] + 1 == res.best_epoch


def test_budget_and_mask_fake(tmp_path):
    ds = SyntheticClusters(40, "ts", history=3, future=2, n_members=3, seed=1)
    cfg = TrainConfig(
        framework="ts", batch_size=4, epochs=2, max_batches_per_epoch=3, mask_fake=True, **SMALL
    )
    res = fit(cfg, ds, None, tmp_path)
    assert [h["batches"] for h in res.history] == [3, 3]
    assert [h["samples"] for h in res.history] == [12, 12]
    # masking changes the loss (fake members are in the data)
    res2 = fit(TrainConfig(**dict(cfg.to_dict(), mask_fake=False)), ds, None, tmp_path / "b")
    assert res2.history[0]["train_loss"] != res.history[0]["train_loss"]


def test_num_threads_is_restored(tmp_path):
    ds = SyntheticClusters(4, "qtc4", history=3, future=2, n_members=2)
    torch.set_num_threads(1)
    fit(
        TrainConfig(framework="QTC-4", batch_size=2, epochs=1, num_threads=2, **SMALL),
        ds,
        None,
        tmp_path,
    )
    assert torch.get_num_threads() == 1
    with pytest.raises(ValueError, match="num_threads"):
        TrainConfig(num_threads=0)


def test_time_budget_stops_and_resume_continues(tmp_path):
    ds = SyntheticClusters(12, "qtc4", history=3, future=2, n_members=2)
    cfg = TrainConfig(framework="QTC-4", batch_size=2, epochs=3, max_time_s=1e-6, **SMALL)
    res = fit(cfg, ds, None, tmp_path)
    assert res.stop_reason == "time" and len(res.history) == 1
    assert res.history[0]["batches"] == 1  # checked after every batch
    again = fit(cfg, ds, None, tmp_path)  # the same budget: spent, nothing more is done
    assert len(again.history) == 1
    more = fit(TrainConfig(**dict(cfg.to_dict(), max_time_s=None)), ds, None, tmp_path)
    assert more.stop_reason is None and len(more.history) == 3


def test_the_time_budget_counts_validation_and_starts_no_epoch_past_it(tmp_path, monkeypatch):
    """One process checked max_time_s only after a training batch: an epoch whose validation
    ran past the budget was followed by another (a batch, a validation, a checkpoint)."""
    import time

    from masi_model.training import loop

    real = loop.validation_loss

    def slow(*args, **kwargs):
        time.sleep(0.6)
        return real(*args, **kwargs)

    monkeypatch.setattr(loop, "validation_loss", slow)
    ds = SyntheticClusters(16, "ts", history=3, future=2)
    cfg = TrainConfig(framework="ts", **{**SMALL, "epochs": 5, "select": "loss"}, max_time_s=0.3)
    result = fit(cfg, ds, SyntheticClusters(8, "ts", history=3, future=2, seed=1), tmp_path)
    assert len(result.history) == 1 and result.stop_reason == "time"


def test_resuming_with_another_horizon_or_cluster_size_is_refused(tmp_path):
    """T_f and n* come from the dataset, not TrainConfig: a run trained at T_f = 2 resumed on
    T_f = 5 windows silently (no weight depends on T_f); another n* failed in load_state_dict."""
    from masi_model.training import ResumeMismatch

    cfg = TrainConfig(framework="qtc4", **{**SMALL, "epochs": 1})
    fit(cfg, SyntheticClusters(8, "qtc4", history=3, future=2, n_members=2), None, tmp_path)
    more = TrainConfig(framework="qtc4", **{**SMALL, "epochs": 2})
    for other, field in (({"future": 5}, "model.future"), ({"n_members": 3}, "model.n_series")):
        ds = SyntheticClusters(8, "qtc4", history=3, **{"future": 2, "n_members": 2, **other})
        with pytest.raises(ResumeMismatch, match=field):
            fit(more, ds, None, tmp_path)


@pytest.mark.parametrize(
    "bad, told",
    [
        ({"min_delta": -10.0}, "min_delta must be a finite number >= 0"),  # kept worse epochs
        ({"min_delta": float("nan")}, "min_delta must be a finite number >= 0"),  # kept none
        ({"min_delta": "0.1"}, "min_delta must be a finite number >= 0"),  # failed at epoch 1
        ({"teacher_forcing": "0.5"}, r"teacher_forcing must be in \[0, 1\]"),
        ({"seed": 2**62}, r"seed must be an integer < 2\*\*32"),  # overflowed at epoch 1
        ({"weight_decay": float("inf")}, "weight_decay must be a number >= 0"),
    ],
)
def test_train_settings_refuse_what_would_fail_or_mislead_later(bad, told):
    with pytest.raises(ValueError, match=told):
        TrainConfig(framework="ts", **SMALL, **bad)
