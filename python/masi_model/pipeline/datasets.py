"""The model's data: the train/val/test (and shift) datasets of one experiment, in one place.

Every scene's samples become ``ClusterDataset`` parts: a scene of role "all" is split by
``split.how`` (by time or at random), the folder roles and the domain-shift scene are used
whole. Parts of several scenes are joined in a
:class:`masi_model.windows.dataset.ClusterConcat`, which fetches a batch with one kernel call
per scene.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from ..config import RunConfig
from ..frameworks import get_framework
from ..windows.build import cluster_dataset
from . import samples as smp
from .experiments import Experiment, plan

PARTS = ("train", "val", "test", "shift")


def datasets(cfg: RunConfig, roles: dict[str, list[Any]], exp: Experiment) -> dict[str, Any]:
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


def _parts(cfg: RunConfig, roles: dict[str, list[Any]], exp: Experiment) -> dict[str, list[Any]]:
    from ..windows.dataset import split_rows

    fps = smp.run_fps(roles)
    kind = get_framework(exp.framework).key
    options = cfg.samples.qtc_options()
    # QTC batches carry the constant-velocity states when the models read them
    prior = kind != "ts" and bool(cfg.train.velocity_skip)
    make = partial(cluster_dataset, kind, options=options, velocity_prior=prior)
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
                parts[role].append(make(sc.tracks, found))
                continue
            rows = split_rows(
                found,
                cfg.split.how,
                tuple(cfg.split.fractions),
                seed=int(cfg.seed),
                n_steps=sc.tracks.shape[0],
            )
            for name, r in zip(("train", "val", "test"), rows):
                if len(r):
                    parts[name].append(make(sc.tracks, found, rows=r))
    return parts


def _joined(dss: list[Any]) -> Any:
    from ..windows.dataset import ClusterConcat

    return dss[0] if len(dss) == 1 else ClusterConcat(dss)


def _no_samples(cfg: RunConfig, roles: dict[str, list[Any]], exp: Experiment, name: str) -> str:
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
    elif cfg.split.how == "folders":
        todo = f"the {name}/ scenes give no window: check the scenes in scene.path/{name}/"
    else:
        todo = (
            f"the {name} part of split.fractions = {list(cfg.split.fractions)} holds no "
            "whole window: raise its fraction, use a longer scene, or lower "
            "samples.horizons_s / samples.stride"
        )
    return f"experiment {exp.key}: no {name} samples ({window}): {todo}"
