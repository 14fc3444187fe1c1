"""Real data: a short F^ts training on ETH/UCY (zara01) against the constant-velocity baseline.

Uses ``masi_model.windows.dataset.ClusterDataset``, cross-checked against a minimal dataset
with the same item contract built independently of the Rust kernels it calls: the scene read
with ``np.loadtxt``, the samples, windows and QTC labels from the pure-Python references
(``masi_fast.reference.cluster``: ``build_samples``, ``coord_windows``, ``qtc_from_coords``);
on the zara01 excerpt in ``tests/data`` always, on the whole validation part when
``../shared/data`` is there. The training (full data only)
checks that the network learns (validation RMSE falls, below that of the untrained network)
and that both are scored on the same samples; whether F^ts beats constant velocity is printed
(run with ``-s``) and reported in the README, not asserted.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

import masi_fast
from masi_fast.reference import cluster as ref
from masi_model.evaluation import evaluate
from masi_model.evaluation.baselines import ConstantVelocity
from masi_model.training import TrainConfig, build_model, fit
from masi_model.training.losses import loss_terms

pytestmark = pytest.mark.usefixtures("one_torch_thread")


HISTORY, FUTURE, RADIUS = 5, 8, 3.7  # 2 s in, 3.2 s out at 2.5 fps


def load_txt(path: Path) -> np.ndarray:
    """ETH/UCY ``frame id x y`` -> tracks (T, N, 2), NaN where absent."""
    raw = np.loadtxt(path)
    frames = np.unique(raw[:, 0])
    step = np.diff(frames).min() if len(frames) > 1 else 1.0
    t = np.rint((raw[:, 0] - frames[0]) / step).astype(int)
    ids, col = np.unique(raw[:, 1], return_inverse=True)
    tracks = np.full((t.max() + 1, len(ids), 2), np.nan)
    tracks[t, col] = raw[:, 2:4]
    return tracks


class WindowDataset(torch.utils.data.Dataset):
    """The ``ts`` item contract of ``ClusterDataset``, precomputed (small scenes only) with the
    pure-Python references: no Rust kernel is called."""

    framework = "ts"
    history, future, radius, n_classes = HISTORY, FUTURE, RADIUS, None

    def __init__(self, tracks: np.ndarray, max_members: int) -> None:
        s = ref.build_samples(tracks, RADIUS, HISTORY, FUTURE, max_members=max_members)
        w = ref.coord_windows(tracks, s)  # (S, T_h + T_f, 1 + n*, 2)
        self.n_members = w.shape[2] - 1
        self.n_series = w.shape[2]
        mask = ~np.isnan(w[..., 0])
        self.w, self.mask = np.where(mask[..., None], w, 0.0).astype(np.float32), mask
        true = w[:, HISTORY - 1 :]
        self.y1 = ref.qtc_from_coords(true, "c1", RADIUS).astype(np.int64)
        self.y2 = ref.qtc_from_coords(true, "c2", RADIUS).astype(np.int64)

    def __len__(self) -> int:
        return len(self.w)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        w, m, th = torch.from_numpy(self.w[i]), torch.from_numpy(self.mask[i]), HISTORY
        return {
            "x": w[:th],
            "x_mask": m[:th],
            "y": w[th:],
            "y_mask": m[th:],
            "anchor": w[th - 1],
            "anchor_mask": m[th - 1],
            "y_qtc1": torch.from_numpy(self.y1[i]),
            "y_qtc2": torch.from_numpy(self.y2[i]),
        }


def _dataset(path: Path, n_star: int):
    from masi_model.windows.dataset import ClusterDataset

    tracks = masi_fast.load_ethucy(path).tracks
    samples = masi_fast.build_samples(tracks, RADIUS, HISTORY, FUTURE, max_members=n_star)
    return ClusterDataset(tracks, samples, "ts")


def _datasets(root: Path, n_star: int = 4):
    return (
        _dataset(root / "ethucy" / "all_train_parts" / "crowds_zara01_train.txt", n_star),
        _dataset(root / "ethucy" / "all_val_parts" / "crowds_zara01_val.txt", n_star),
    )


def test_independent_windows_match_cluster_dataset(excerpts):
    """The test's own window dataset gives the items of the real ClusterDataset (zara01, the
    excerpt shipped in tests/data)."""
    _check_windows(excerpts / "ethucy" / "crowds_zara01_excerpt.txt")


def test_independent_windows_match_cluster_dataset_full(shared_data):
    """The same on the whole validation part of zara01."""
    _check_windows(shared_data / "ethucy" / "all_val_parts" / "crowds_zara01_val.txt")


def _check_windows(path: Path) -> None:
    ours, real = WindowDataset(load_txt(path), 4), _dataset(path, 4)
    assert len(ours) == len(real) > 100
    for i in sorted({*range(0, len(ours), 97), len(ours) - 1}):
        a, b = ours[i], real[i]
        assert set(a) == set(b)
        for k in a:
            torch.testing.assert_close(a[k], b[k], msg=k)


def run_comparison(root: Path, out: Path, **overrides) -> dict[str, dict]:
    """Train F^ts briefly on zara01 train, score it and CV on zara01 val."""
    train, val = _datasets(root)
    kw = {"hidden": 64, "epochs": 3, "batch_size": 32, "lr": 3e-3, "progress": False}
    kw.update(overrides)
    cfg = TrainConfig.paper("ts", **kw)
    res = fit(cfg, train, val, out)
    scores = {r["framework"]: r for r in evaluate(res.model, val, batch_size=256)}
    scores.update({r["framework"]: r for r in evaluate(ConstantVelocity(), val, batch_size=256)})
    scores["_history"] = res.history
    scores["_untrained_val_loss"] = _val_loss(build_model(cfg, train), val, cfg)
    return scores


def _val_loss(model: torch.nn.Module, val, cfg: TrainConfig) -> float:
    """Validation RMSE of ``model``, computed as fit's validation pass does."""
    total, count = 0.0, 0.0
    with torch.no_grad():
        for batch in torch.utils.data.DataLoader(val, batch_size=256):
            s, c = loss_terms(model.eval(), batch, cfg.spec)
            total, count = total + float(s), count + float(c)
    return math.sqrt(total / count)


def test_short_ts_training_on_zara01_vs_constant_velocity(shared_data, tmp_path):
    torch.manual_seed(0)
    s = run_comparison(shared_data, tmp_path, epochs=2, max_batches_per_epoch=30)
    hist, untrained = s.pop("_history"), s.pop("_untrained_val_loss")
    # It learns: the validation RMSE falls below that of the same network untrained.
    assert hist[-1]["val_loss"] < hist[0]["val_loss"] < untrained, (hist, untrained)
    assert hist[-1]["val_loss"] < 0.9 * untrained
    for name in ("ts,1", "ts,2", "cv,1", "cv,2"):
        assert math.isfinite(s[name]["d_qtc_mean"]), name
        assert s[name]["samples"] == s["cv,1"]["samples"] > 100
    print(
        "\nzara01 val: "
        + ", ".join(
            f"{k} d_QTC {v['d_qtc_mean']:.3f} (masked {v['d_qtc_masked_mean']:.3f}) "
            f"ADE ego {v['ade_ego']:.3f} m"
            for k, v in sorted(s.items())
        )
    )
