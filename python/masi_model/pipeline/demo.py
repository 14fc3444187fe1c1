"""The settings of ``masi demo``: the simulated café with small budgets (``--quick``: seconds)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import config as cfgmod
from ..config.tables import deep_update


def demo_config(
    *, quick: bool = False, seed: int | None = None, overrides: str | None = None
) -> cfgmod.RunConfig:
    """The settings of ``masi demo`` (small budgets; ``quick``: seconds), plus TOML overrides.

    ``seed`` (``--seed``) is the training's and the café's seed, over a file's own ``seed`` and
    ``scene.seed`` too (it was half taken: the file's training seed, the flag's café); None:
    the file's, else 0.
    """
    given, seed = seed, 0 if seed is None else seed
    demo: dict[str, Any] = {
        "name": "masi demo: simulated café",
        "seed": seed,
        # A café in use from the start to the end (120 s simulated before the scene, people
        # arriving throughout): a chronological split then tests on the café it trained on,
        # not on a café emptying after the arrivals end.
        "scene": {
            "source": "simulate",
            "duration_s": 180.0,
            "people": 67,
            "warmup_s": 120.0,
            "arrivals_until": 1.0,
            "seed": seed,
        },
        "samples": {
            "radii": [1.2, 3.7],
            "horizons_s": [3.2, 4.8],
            "max_members": 8,
            "stride": 5,
        },
        # masi's recommended training, cut to 2 x 16 batches of 256 per model (12 models),
        # the kept epoch chosen on 500 validation windows.
        "train": {"epochs": 2, "max_batches_per_epoch": 16, "max_val_samples": 500},
        "evaluate": {"batch_size": 128, "max_samples": 2000},
    }
    if quick:
        demo["scene"].update(duration_s=60.0, people=12, warmup_s=0.0, arrivals_until=0.6)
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
    if not overrides:
        return cfgmod.resolve(demo)
    # The user's table on top of the demo's own (not of its resolved defaults), so that a
    # train.preset there fills every train key neither of them sets.
    table = deep_update(demo, cfgmod.read(overrides))
    if given is not None:
        table = deep_update(table, {"seed": given, "scene": {"seed": given}})
    return cfgmod.from_table(table, Path(overrides).parent)
