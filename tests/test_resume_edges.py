"""Resuming from what a user may have done to a run's files: a damaged checkpoint outside a
run's layout (no advice to delete an unrelated folder), a foreign but well-formed last.pt (a
DamagedCheckpoint, not a KeyError), a deleted best.pt (refused, not skipped) and a time
budget already spent (no epoch starts)."""

from __future__ import annotations

import shutil

import pytest
import torch

from masi_model.training import TrainConfig, fit, load_model
from masi_model.training.checkpoints import DamagedCheckpoint
from masi_model.windows.synthetic import SyntheticClusters

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = {"hidden": 16, "embedding_dim": 6, "progress": False, "device": "cpu"}


def _qtc4(n: int = 8, seed: int = 0) -> SyntheticClusters:
    return SyntheticClusters(n, "qtc4", history=3, future=2, n_members=2, seed=seed)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    cfg = TrainConfig(framework="QTC-4", history=3, epochs=1, batch_size=4, **SMALL)
    return fit(cfg, _qtc4(4), None, tmp_path_factory.mktemp("fit")).last_checkpoint


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A finished quick demo run (QTC-4 only): its config and folder, copied by each test."""
    from masi_model import pipeline
    from masi_model.pipeline.demo import demo_config

    out = tmp_path_factory.mktemp("demo") / "run"
    cfg = demo_config(quick=True).updated({"train": {"frameworks": ["QTC-4"]}})
    pipeline.preprocess(cfg, out)
    pipeline.train(cfg, out)
    return cfg, out


def _copy(trained_run, tmp_path):
    cfg, out = trained_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    key = sorted(p.name for p in (run / "train").iterdir())[0]
    return cfg, run, run / "train" / key


def _truncated(checkpoint, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    data = checkpoint.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


# --- 1. advice to delete a folder only for a run's own checkpoint ------------------------


@pytest.mark.parametrize("where", ["junk/ck.pt", "ck.pt", "some/dir/ck.pt"])
def test_a_damaged_checkpoint_outside_a_run_advises_no_deletion(
    tmp_path, monkeypatch, checkpoint, where
):
    monkeypatch.chdir(tmp_path)
    bad = _truncated(checkpoint, tmp_path / where)
    with pytest.raises(DamagedCheckpoint) as info:
        load_model(where)
    text = str(info.value)
    assert where in text and "damaged or not a masi checkpoint" in text
    assert "delete" not in text and "Retrain" not in text
    assert bad.is_file()


def test_a_damaged_checkpoint_of_a_run_names_its_experiment_folder(tmp_path, checkpoint):
    folder = tmp_path / "RUN" / "train" / "qtc4_R1.2_T3.2"
    bad = _truncated(checkpoint, folder / "checkpoints" / "best.pt")
    with pytest.raises(DamagedCheckpoint) as info:
        load_model(bad)
    text = str(info.value)
    assert f"delete {folder} " in text and f"masi train --out {tmp_path / 'RUN'}" in text


def test_a_damaged_init_checkpoint_names_the_setting(tmp_path, checkpoint):
    bad = _truncated(checkpoint, tmp_path / "some" / "dir" / "ck.pt")
    cfg = TrainConfig(framework="QTC-4", history=3, epochs=1, batch_size=4, init=str(bad), **SMALL)
    with pytest.raises(DamagedCheckpoint, match="TrainConfig.init") as info:
        fit(cfg, _qtc4(4), None, tmp_path / "out")
    assert "delete" not in str(info.value)


def test_a_damaged_train_init_names_the_key(tmp_path, trained_run, checkpoint):
    from masi_model import pipeline

    cfg, run, _ = _copy(trained_run, tmp_path)
    bad = _truncated(checkpoint, tmp_path / "some" / "dir" / "ck.pt")
    with pytest.raises(DamagedCheckpoint, match="train.init") as info:
        pipeline.train(cfg.updated({"train": {"init": str(bad)}}), run)
    assert "delete" not in str(info.value)


# --- 2. a foreign but well-formed last.pt -----------------------------------------------


def test_a_best_pt_copied_over_last_pt_is_damaged_not_a_key_error(tmp_path, trained_run):
    from masi_model import pipeline

    cfg, run, folder = _copy(trained_run, tmp_path)
    ck = folder / "checkpoints"
    shutil.copyfile(ck / "best.pt", ck / "last.pt")
    with pytest.raises(DamagedCheckpoint, match="not a resumable last.pt.*optimizer"):
        pipeline.train(cfg, run)


def test_a_last_pt_without_config_is_damaged_not_a_key_error(tmp_path, trained_run):
    from masi_model import pipeline

    cfg, run, folder = _copy(trained_run, tmp_path)
    torch.save({"model": {}, "model_args": {}}, folder / "checkpoints" / "last.pt")
    with pytest.raises(DamagedCheckpoint, match="not a resumable last.pt") as info:
        pipeline.train(cfg, run)
    for key in ("config", "optimizer", "history", "epoch"):
        assert key in str(info.value)


@pytest.mark.parametrize("drop", ["optimizer", "config", "history", "train_time_s"])
def test_fit_refuses_a_last_pt_missing_an_entry(tmp_path, drop):
    cfg = TrainConfig(framework="QTC-4", batch_size=4, epochs=1, **SMALL)
    fit(cfg, _qtc4(), None, tmp_path)
    last = tmp_path / "checkpoints" / "last.pt"
    ck = torch.load(last, weights_only=True)
    del ck[drop]
    torch.save(ck, last)
    with pytest.raises(DamagedCheckpoint, match=f"not a resumable last.pt.*{drop}"):
        fit(TrainConfig(**dict(cfg.to_dict(), epochs=2)), _qtc4(), None, tmp_path)


# --- 3. a deleted best.pt ---------------------------------------------------------------


def test_a_finished_run_without_best_pt_is_refused_not_skipped(tmp_path, trained_run):
    from masi_model import pipeline

    cfg, run, folder = _copy(trained_run, tmp_path)
    (folder / "checkpoints" / "best.pt").unlink()
    with pytest.raises(FileNotFoundError, match="best.pt is missing") as info:
        pipeline.train(cfg, run)
    assert f"delete {folder} " in str(info.value) and f"--out {run}" in str(info.value)
    assert (folder / "checkpoints" / "last.pt").is_file()


def test_fit_refuses_to_resume_without_the_best_pt_it_recorded(tmp_path):
    cfg = TrainConfig(framework="QTC-4", batch_size=4, epochs=1, **SMALL)
    fit(cfg, _qtc4(), None, tmp_path)
    (tmp_path / "checkpoints" / "best.pt").unlink()
    for epochs in (1, 2):  # finished, and resumed for more epochs
        with pytest.raises(FileNotFoundError, match="best.pt is missing"):
            fit(TrainConfig(**dict(cfg.to_dict(), epochs=epochs)), _qtc4(), None, tmp_path)


# --- 4. a time budget already spent -----------------------------------------------------


def test_a_resumed_run_past_its_time_budget_starts_no_epoch(tmp_path):
    cfg = TrainConfig(framework="QTC-4", batch_size=4, epochs=3, **SMALL)
    done = fit(cfg, _qtc4(), None, tmp_path)
    assert len(done.history) == 3 and done.train_time_s > 1e-6
    more = TrainConfig(**dict(cfg.to_dict(), epochs=6, max_time_s=1e-6))
    again = fit(more, _qtc4(), None, tmp_path)
    assert len(again.history) == 3 and again.stop_reason == "time"
    last = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)
    assert last["epoch"] == 2 and len(last["history"]) == 3
