"""Damaged checkpoints and an edited run config: errors that name the file, say it is damaged or
not a masi checkpoint and how to retrain, never suggest unsafe loading; a config.toml whose
network size disagrees with the trained model is refused."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("torch")

from masi_model.training import TrainConfig, fit, load_model  # noqa: E402
from masi_model.training.checkpoints import DamagedCheckpoint  # noqa: E402
from masi_model.windows.synthetic import SyntheticClusters  # noqa: E402


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    ds = SyntheticClusters(4, "qtc4", history=3, future=2, n_members=2)
    cfg = TrainConfig.recommended("QTC-4", history=3, epochs=1, batch_size=4, progress=False)
    return fit(cfg, ds, None, tmp_path_factory.mktemp("run")).last_checkpoint


@pytest.mark.parametrize("damage", ["truncated", "empty", "random", "not a dict"])
def test_a_damaged_checkpoint_names_its_file_and_the_way_out(tmp_path, checkpoint, damage):
    import torch

    data = checkpoint.read_bytes()
    bad = tmp_path / "exp" / "checkpoints" / "best.pt"
    bad.parent.mkdir(parents=True)
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        bad.write_bytes(b"")
    elif damage == "random":
        bad.write_bytes(os.urandom(4096))
    else:
        torch.save({"weights": [1, 2, 3]}, bad)
    with pytest.raises(DamagedCheckpoint) as info:
        load_model(bad)
    text = str(info.value)
    assert str(bad) in text and "damaged or not a masi checkpoint" in text
    assert "masi train" in text and "weights_only" not in text
    assert isinstance(info.value, ValueError)


def test_an_edited_hidden_size_is_refused(tmp_path):
    from masi_model import pipeline
    from masi_model.config import ConfigError
    from masi_model.pipeline.demo import demo_config
    from masi_model.rundir import RunDir

    out = tmp_path / "run"
    cfg = demo_config(quick=True).updated({"train": {"frameworks": ["QTC-4"]}})
    pipeline.preprocess(cfg, out)
    pipeline.train(cfg, out)
    run = RunDir(out)
    key = next(p.name for p in (out / "train").iterdir())
    assert run.load_model(cfg, key).hidden == cfg.train.hidden
    edited = cfg.updated({"train": {"hidden": cfg.train.hidden * 2}})
    with pytest.raises(ConfigError, match="train.hidden = 32, but .*best.pt was trained with"):
        run.load_model(edited, key)
