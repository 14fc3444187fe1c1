"""DDP: 2 gloo CPU processes follow the same losses as 1 process with the same global batch."""

from __future__ import annotations

import json
import os
import socket

import numpy as np
import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

import masi_fast
from masi_model.training import TrainConfig, fit, load_checkpoint
from masi_model.windows.dataset import ClusterDataset
from masi_model.windows.synthetic import SyntheticClusters

CFG = {
    "framework": "QTC-4",
    "batch_size": 4,  # global: 2 per process with 2 processes
    "epochs": 2,
    "hidden": 16,
    "embedding_dim": 6,
    "progress": False,
    "device": "cpu",
}


def _data():
    """Training samples of a random scene (fed as whole batches), synthetic validation
    samples (collated item by item): both loader paths run under DDP."""
    rng = np.random.default_rng(1)
    tracks = np.cumsum(rng.normal(0, 0.3, (40, 5, 2)), axis=0)
    samples = masi_fast.build_samples(tracks, 2.0, 3, 3, max_members=2)
    train = ClusterDataset(tracks, samples, "qtc4", rows=np.arange(12))
    kw = {"history": 3, "future": 3, "n_members": 2}
    return train, SyntheticClusters(5, "qtc4", seed=2, **kw)


def _worker(rank: int, world: int, port: int, out_dir: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    train, val = _data()
    if rank == 0:  # a caller that set up the process group itself
        dist.init_process_group("gloo", rank=rank, world_size=world)
        try:
            res = fit(TrainConfig(**CFG), train, val, out_dir)
        finally:
            dist.destroy_process_group()
    else:  # the torchrun way: only environment variables; fit joins (and leaves) the group
        os.environ.update(RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
        res = fit(TrainConfig(**CFG), train, val, out_dir)
        assert not dist.is_initialized()
    with open(os.path.join(out_dir, f"rank{rank}.json"), "w") as fh:
        json.dump(res.history, fh)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not dist.is_available(), reason="torch.distributed not available")
def test_two_gloo_processes_match_one(tmp_path):
    torch.set_num_threads(1)
    try:
        train, val = _data()
        one = fit(TrainConfig(**CFG), train, val, tmp_path / "one")
    finally:
        torch.set_num_threads(max(os.cpu_count() or 1, 1))
    out = tmp_path / "two"
    out.mkdir()
    mp.spawn(_worker, args=(2, _free_port(), str(out)), nprocs=2, join=True)
    for rank in (0, 1):
        hist = json.loads((out / f"rank{rank}.json").read_text())
        assert [h["samples"] for h in hist] == [12, 12]  # both ranks report global numbers
        for a, b in zip(hist, one.history, strict=True):
            assert a["train_loss"] == pytest.approx(b["train_loss"], rel=1e-5)
            assert a["val_loss"] == pytest.approx(b["val_loss"], rel=1e-5)
    a = load_checkpoint(one.last_checkpoint)["model"]
    b = load_checkpoint(out / "checkpoints" / "last.pt")["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-4, atol=1e-5)
    # rank 0 wrote the run files
    assert (out / "config.json").is_file() and (out / "train_metrics.csv").is_file()
    assert json.loads((out / "config.json").read_text())["world_size"] == 2
