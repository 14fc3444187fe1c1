"""A small synthetic cluster dataset with exactly the item layout of ``masi_model.windows.dataset``.

Useful for tests, benchmarks and first looks without any scene: each sample is an ego and n*
members walking with smoothly turning constant speed inside a radius, some members fake
(absent throughout) and some leaving the cluster. Items follow the ``ClusterDataset`` contract:

- ``framework="qtc4"`` / ``"qtc6"``: ``x`` int64 (T_h, n*), ``y`` int64 (T_f, n*) dictionary
  indices (C1 / C2) of the pairs (ego, member); the label of step t describes t-1 -> t.
- ``framework="ts"``: ``x`` float32 (T_h, 1+n*, 2) relative to the ego's last observed
  position (NaN -> ``fill``), ``x_mask``, ``y`` (T_f, 1+n*, 2), ``y_mask``, ``anchor``
  (1+n*, 2), ``anchor_mask``, ``y_qtc1`` / ``y_qtc2`` int64 (T_f, n*).
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from ..evaluation.labels import qtc_from_coords
from ..frameworks import BY_KEY


class SyntheticClusters(Dataset):
    """Seeded synthetic radial clusters (see the module docstring for the item layout).

    Args:
        n_samples: number of samples.
        framework: "qtc4", "qtc6" or "ts".
        history, future: T_h and T_f in steps.
        n_members: n* (each sample has 1..n* real members, the rest fake).
        radius: cluster radius R (m) of the labels.
        fill: value of missing coordinates in ``x``/``y`` (ts).
        seed: the generator's seed (same seed = same windows for every framework).
        step_m: typical displacement per step (m).
        turn_std: std of the constant turn rate per step (rad); 0 = straight lines.
    """

    def __init__(
        self,
        n_samples: int,
        framework: str,
        *,
        history: int = 5,
        future: int = 6,
        n_members: int = 3,
        radius: float = 3.0,
        fill: float = 0.0,
        seed: int = 0,
        step_m: float = 0.15,
        turn_std: float = 0.08,
    ) -> None:
        if framework not in BY_KEY:
            raise ValueError(f"framework must be one of 'qtc4', 'qtc6', 'ts'; got {framework!r}")
        if n_samples < 1 or history < 1 or future < 1 or n_members < 1:
            raise ValueError("n_samples, history, future and n_members must be >= 1")
        self.framework, self.history, self.future = framework, history, future
        self.n_members, self.radius, self.fill = n_members, float(radius), float(fill)
        self.n_series = n_members if framework != "ts" else 1 + n_members
        self.n_classes = BY_KEY[framework].n_classes
        rng = np.random.default_rng(seed)
        steps = history + future + 1  # one step before the window: history labels are defined
        s = 1 + n_members
        heading = rng.uniform(-np.pi, np.pi, (n_samples, s))
        speed = step_m * rng.uniform(0.2, 1.5, (n_samples, s))
        turn = rng.normal(0.0, turn_std, (n_samples, s))
        start = np.zeros((n_samples, s, 2))
        start[:, 1:] = rng.uniform(-0.7, 0.7, (n_samples, n_members, 2)) * radius
        ang = heading[:, None, :] + turn[:, None, :] * np.arange(steps)[None, :, None]
        vel = speed[:, None, :, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        coords = start[:, None] + np.cumsum(vel, axis=1) - vel[:, :1]
        real = rng.integers(1, n_members + 1, n_samples)  # real members per sample
        fake = np.arange(n_members)[None, :] >= real[:, None]
        coords[:, :, 1:][np.broadcast_to(fake[:, None, :], coords[:, :, 1:, 0].shape)] = np.nan
        coords -= coords[:, history : history + 1, :1]  # ego's last history step = origin
        self.window = coords  # (S, 1 + T_h + T_f, 1 + n*, 2), float64, NaN where absent

    def __len__(self) -> int:
        return self.window.shape[0]

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        w = self.window[i]
        th = self.history
        variant = BY_KEY[self.framework].variant
        if variant is not None:
            lab = qtc_from_coords(w[None], variant, self.radius)[0].astype(np.int64)
            return {"x": torch.from_numpy(lab[:th].copy()), "y": torch.from_numpy(lab[th:].copy())}
        c = w[1:]
        mask = ~np.isnan(c[..., 0])
        filled = np.where(mask[..., None], c, self.fill).astype(np.float32)
        true_win = c[th - 1 :][None]
        return {
            "x": torch.from_numpy(filled[:th].copy()),
            "x_mask": torch.from_numpy(mask[:th].copy()),
            "y": torch.from_numpy(filled[th:].copy()),
            "y_mask": torch.from_numpy(mask[th:].copy()),
            "anchor": torch.from_numpy(filled[th - 1].copy()),
            "anchor_mask": torch.from_numpy(mask[th - 1].copy()),
            "y_qtc1": torch.from_numpy(
                qtc_from_coords(true_win, "c1", self.radius)[0].astype(np.int64)
            ),
            "y_qtc2": torch.from_numpy(
                qtc_from_coords(true_win, "c2", self.radius)[0].astype(np.int64)
            ),
        }


__all__ = ["SyntheticClusters"]
