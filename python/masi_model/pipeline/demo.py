"""The settings of ``masi demo``: the simulated café with small budgets (``--quick``: seconds)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from .. import config as cfgmod


def demo_config(*, quick: bool = False, seed: int = 0, overrides: str | None = None) -> dict:
    """The settings of ``masi demo`` (small budgets; ``quick``: seconds), plus TOML overrides."""
    demo: dict[str, Any] = {
        "name": "masi demo: simulated café",
        "seed": seed,
        "scene": {"source": "simulate", "duration_s": 180.0, "people": 40, "seed": seed},
        "samples": {
            "radii": [1.2, 3.7],
            "horizons_s": [3.2, 4.8],
            "max_members": 8,
            "stride": 5,
        },
        "train": {
            "epochs": 3,
            "batch_size": 64,
            "hidden": 64,
            "embedding_dim": 16,
            "max_batches_per_epoch": 40,
            "max_val_samples": 1000,
        },
        "evaluate": {"batch_size": 128, "max_samples": 2000},
    }
    if quick:
        demo["scene"].update(duration_s=60.0, people=12)
        demo["samples"].update(radii=[1.2, 3.7], horizons_s=[3.2], max_members=4, stride=10)
        demo["train"].update(
            epochs=1,
            batch_size=16,
            hidden=16,
            embedding_dim=8,
            max_batches_per_epoch=3,
            max_val_samples=64,
        )
        demo["evaluate"].update(batch_size=64, max_samples=128)
    cfg = cfgmod.resolve(demo)
    if overrides:
        user = cfgmod.read(overrides)
        cfg = cfgmod.resolve(_deep_update(cfg, user))
        cfgmod.with_absolute_paths(cfg, Path(overrides).parent)
    return cfg


def _deep_update(base: dict, update: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and out[key]:
            out[key] = _deep_update(out[key], value)
        else:
            out[key] = value
    return out
