"""The model's data: the train/val/test (and shift) datasets of one experiment, in one place.

Every scene's samples become ``ClusterDataset`` parts: a scene of role "all" is split by
``split.how`` (by time or at random), the folder roles and the domain-shift scene are used
whole. Parts of several scenes are joined in a :class:`masi_model.data.ClusterConcat`, which
fetches a batch with one kernel call per scene.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..frameworks import get_framework
from . import samples as smp
from .experiments import Experiment, plan

# What training and evaluation read off a dataset; copied onto Subset wrappers.
DS_ATTRS = ("n_members", "history", "future", "framework", "n_series", "n_classes", "radius")
PARTS = ("train", "val", "test", "shift")


def datasets(cfg: dict, roles: dict[str, list[Any]], exp: Experiment) -> dict[str, Any]:
    """Train/val/test (and shift) datasets of one experiment."""
    from .. import require_torch

    require_torch()
    exp = plan(cfg, roles, exp)
    parts = _parts(cfg, roles, exp)
    out = {name: _joined(dss) for name, dss in parts.items() if dss}
    for name in ("train", "test"):
        if name not in out:
            raise ValueError(_no_samples(cfg, roles, exp, name))
    return out


def cluster_dataset(cfg: dict, kind: str, tracks: Any, samples: Any, rows: Any = None) -> Any:
    """The ``ClusterDataset`` of a run's settings: every dataset the pipeline makes, and the
    online predictor's batch of a frame (:mod:`masi_model.stream`), comes from here, so that a
    model sees its inputs built by one rule."""
    from ..data import ClusterDataset

    return ClusterDataset(tracks, samples, kind, rows=rows)


def _parts(cfg: dict, roles: dict[str, list[Any]], exp: Experiment) -> dict[str, list[Any]]:
    from ..data import split_rows

    fps = smp.run_fps(roles)
    kind = get_framework(exp.framework).key
    parts: dict[str, list[Any]] = {name: [] for name in PARTS}
    for role, scenes in roles.items():
        for sc in scenes:
            if abs(float(sc.fps) - fps) > 1e-9:
                raise ValueError(
                    f"scene {sc.name!r} runs at {sc.fps} fps, the first at {fps}: set scene.fps "
                    "to resample them to one rate"
                )
            found = smp.build(cfg, sc, exp.radius, exp.history, exp.future, exp.n_members)
            if found is None or len(found) == 0:
                continue
            if role != "all":
                parts[role].append(cluster_dataset(cfg, kind, sc.tracks, found))
                continue
            rows = split_rows(
                found,
                cfg["split"]["how"],
                tuple(cfg["split"]["fractions"]),
                seed=int(cfg["seed"]),
                n_steps=sc.tracks.shape[0],
            )
            for name, r in zip(("train", "val", "test"), rows):
                if len(r):
                    parts[name].append(cluster_dataset(cfg, kind, sc.tracks, found, rows=r))
    return parts


def _joined(dss: list[Any]) -> Any:
    from ..data import ClusterConcat

    return dss[0] if len(dss) == 1 else ClusterConcat(dss)


def _no_samples(cfg: dict, roles: dict[str, list[Any]], exp: Experiment, name: str) -> str:
    """Why an experiment has no ``name`` samples, and what to change."""
    history, future = exp.history, exp.future
    longest = max(sc.tracks.shape[0] for scenes in roles.values() for sc in scenes)
    window = (
        f"T_h = {history} + T_f = {future} steps at {smp.run_fps(roles):g} fps, "
        f"R = {exp.radius:g} m"
    )
    if longest < history + future:
        todo = (
            f"every scene is shorter than a window ({longest} < {history + future} steps): "
            "lower samples.horizons_s or samples.history_qtc/history_ts, or use a longer "
            "scene"
        )
    elif cfg["split"]["how"] == "folders":
        todo = f"the {name}/ scenes give no window: check the scenes in scene.path/{name}/"
    else:
        todo = (
            f"the {name} part of split.fractions = {cfg['split']['fractions']} holds no "
            "whole window: raise its fraction, use a longer scene, or lower "
            "samples.horizons_s / samples.stride"
        )
    return f"experiment {exp.key}: no {name} samples ({window}): {todo}"


def limit(ds: Any, max_samples: int, seed: int) -> Any:
    """A fixed random subset of ``max_samples`` items (all of them when 0 or fewer).

    A ``Subset`` that keeps the batched access: ``sub[list]`` and ``__getitems__`` forward the
    whole list to the dataset (one kernel call per scene).
    """
    if max_samples <= 0 or len(ds) <= max_samples:
        return ds
    from torch.utils.data import Subset

    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(ds), size=max_samples, replace=False))
    sub = Subset(ds, idx.tolist())
    for attr in DS_ATTRS:
        if hasattr(ds, attr):
            setattr(sub, attr, getattr(ds, attr))
    return sub
