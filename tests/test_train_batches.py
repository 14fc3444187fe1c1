"""The training loop feeds ClusterDataset / ClusterConcat batches whole (``ds[list]``), and that
gives the very run the item-by-item collate gives: same batches, same losses, same weights."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import masi_fast
from masi_model.training import TrainConfig, fit, load_checkpoint
from masi_model.windows.dataset import ClusterConcat, ClusterDataset, split_rows

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = {"hidden": 16, "embedding_dim": 6, "progress": False, "device": "cpu"}


class ItemByItem(torch.utils.data.Dataset):
    """The same items without ``get_batch``: the loop collates them one by one."""

    def __init__(self, base):
        self.base = base

    def __len__(self):
        return len(self.base)

    def __getitem__(self, i):
        return self.base[i]

    def __getattr__(self, name):
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)


class Counting(ClusterConcat):
    """Counts its batches; raises after ``limit`` of them (a crash mid-epoch)."""

    def __init__(self, parts, limit=None):
        super().__init__(parts)
        self.limit, self.batches, self.sizes, self.split = limit, 0, [], 0

    def __getitems__(self, idxs):
        self.split += 1  # the per-item collate path, which the loop should not take
        return super().__getitems__(idxs)

    def get_batch(self, idxs):
        self.batches += 1
        self.sizes.append(len(idxs))
        if self.limit is not None and self.batches > self.limit:
            raise KeyboardInterrupt("simulated interruption")
        return super().get_batch(idxs)


def _parts(excerpts, framework):
    """Train / val parts of the ETH and zara01 excerpts (T_h = 4, T_f = 3, n* = 2)."""
    train, val = [], []
    for name in ("biwi_eth_excerpt", "crowds_zara01_excerpt"):
        sc = masi_fast.load_ethucy(excerpts / "ethucy" / f"{name}.txt")
        s = masi_fast.build_samples(sc.tracks, 1.2, 4, 3, max_members=2)
        rows = split_rows(s, "chronological", (0.8, 0.2, 0.0), n_steps=sc.tracks.shape[0])
        # A few hundred samples keep the test quick; every part still spans a scene.
        train.append(ClusterDataset(sc.tracks, s, framework, rows=rows[0][::3]))
        val.append(ClusterDataset(sc.tracks, s, framework, rows=rows[1]))
    return train, val


def _same_runs(a, b):
    for key in ("train_loss", "val_loss", "samples", "batches"):
        assert [h[key] for h in a.history] == [h[key] for h in b.history], key
    wa = load_checkpoint(a.last_checkpoint)["model"]
    wb = load_checkpoint(b.last_checkpoint)["model"]
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=0, atol=0)


@pytest.mark.parametrize("framework", ["QTC-6", "ts"])
def test_whole_batches_equal_item_by_item(tmp_path, excerpts, framework):
    key = "qtc6" if framework == "QTC-6" else "ts"
    train_parts, val_parts = _parts(excerpts, key)
    train, val = Counting(train_parts), Counting(val_parts)
    assert len(train) > 100 and len(val) > 30
    cfg = TrainConfig(
        framework=framework,
        batch_size=32,
        eval_batch_size=25,
        epochs=2,
        teacher_forcing=0.5,
        mask_fake=True,
        **SMALL,
    )
    fast = fit(cfg, train, val, tmp_path / "fast")
    # One get_batch per batch (not per item), the last one short; validation alike.
    n_batches = -(-len(train) // 32)
    assert train.batches == 2 * n_batches and set(train.sizes) == {32, len(train) % 32 or 32}
    assert val.batches == 2 * -(-len(val) // 25)
    assert train.split == val.split == 0
    slow = fit(
        cfg,
        ItemByItem(ClusterConcat(train_parts)),
        ItemByItem(ClusterConcat(val_parts)),
        tmp_path / "slow",
    )
    _same_runs(fast, slow)
    # A Subset (as pipeline.limit makes) is fed whole batches too.
    sub = torch.utils.data.Subset(Counting(train_parts), np.arange(0, len(train), 2).tolist())
    fit(cfg, sub, None, tmp_path / "sub")
    assert sub.dataset.batches == 2 * -(-len(sub) // 32)


def test_resume_with_whole_batches_equals_uninterrupted(tmp_path, excerpts):
    train_parts, val_parts = _parts(excerpts, "ts")
    cfg = TrainConfig(framework="ts", batch_size=64, epochs=3, teacher_forcing=0.5, **SMALL)
    full = fit(cfg, ClusterConcat(train_parts), ClusterConcat(val_parts), tmp_path / "full")
    per_epoch = full.history[0]["batches"]
    broken = Counting(train_parts, limit=per_epoch + 2)  # crash in epoch 2
    with pytest.raises(KeyboardInterrupt):
        fit(cfg, broken, ClusterConcat(val_parts), tmp_path / "cut")
    assert load_checkpoint(tmp_path / "cut" / "checkpoints" / "last.pt")["epoch"] == 0
    again = fit(cfg, ClusterConcat(train_parts), ClusterConcat(val_parts), tmp_path / "cut")
    _same_runs(full, again)


def test_loader_workers_give_the_same_run(tmp_path, excerpts):
    # Workers must not be forked from a process that ran the Rust kernels (they would hang).
    train_parts, _ = _parts(excerpts, "qtc4")
    cfg = TrainConfig(framework="QTC-4", batch_size=64, epochs=2, **SMALL)
    one = fit(cfg, ClusterConcat(train_parts), None, tmp_path / "one")
    workers = TrainConfig(**dict(cfg.to_dict(), num_workers=1))
    two = fit(workers, ClusterConcat(train_parts), None, tmp_path / "two")
    _same_runs(one, two)
