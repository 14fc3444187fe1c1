"""Step 1, preprocess: load or simulate the scenes, save them, plan every experiment and count
its samples (preprocess.json)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ..config import RunConfig
from ..rundir import RunDir, config_hash, experiments_hash, scenes_hash
from . import samples as smp
from .datasets import datasets
from .experiments import plan_all
from .scenes import scene_roles


def preprocess(cfg: RunConfig, out: Path) -> dict:
    """Load or simulate the scenes, save them, count samples per experiment.

    Skipped when the run directory was already preprocessed with the same config.
    """
    run = RunDir(out)
    done = run.preprocess_record()
    if done is not None and done.get("config_hash") == config_hash(cfg.to_dict()):
        print(f"  preprocess: up to date ({run.preprocess_file})")
        return done
    if run.path.exists() and not run.path.is_dir():
        from ..config import ConfigError

        raise ConfigError(f"the run directory {run.path} is a file: give a folder (new or a run's)")
    run.check_no_other_trainings(cfg)  # before any work
    t0 = time.perf_counter()
    roles = scene_roles(cfg)
    plans = plan_all(cfg, roles)
    counts = [dict(exp.record(), samples=_count(cfg, roles, exp)) for exp in plans]
    for exp, c in zip(plans, counts):
        if c["samples"] == 0:
            datasets(cfg, roles, exp)  # raises the message that says what to change
    # only now, every check passed: a refused config leaves a finished run as it was
    run.save_config(cfg)
    run.save_scenes(roles)
    summary = {
        "scenes": {r: [_scene_summary(s) for s in v] for r, v in roles.items()},
        "fps": smp.run_fps(roles),
        "experiments": counts,
        "seconds": time.perf_counter() - t0,
        "config_hash": config_hash(cfg.to_dict()),
        "scenes_hash": scenes_hash(cfg),
        "experiments_hash": experiments_hash(cfg),
    }
    run.write_preprocess_record(summary)
    for c in counts:
        print(
            f"  {c['experiment']:>18}: {c['samples']:7d} samples (T_h {c['history']}, "
            f"T_f {c['future']}, n* {c['n_members']})"
        )
    return summary


def _count(cfg: RunConfig, roles: dict[str, list[Any]], exp: Any) -> int:
    total = 0
    for scenes in roles.values():
        for sc in scenes:
            found = smp.build(cfg, sc, exp.radius, exp.history, exp.future, exp.n_members)
            total += 0 if found is None else len(found)
    return total


def _scene_summary(scene: Any) -> dict:
    return {
        "name": scene.name,
        "frames": int(scene.tracks.shape[0]),
        "agents": int(scene.tracks.shape[1]),
        "fps": float(scene.fps),
        "objects": int(np.sum(np.asarray(scene.static, dtype=bool))),
    }
