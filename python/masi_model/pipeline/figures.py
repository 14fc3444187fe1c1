"""The report's figures: training curves, d_QTC per step, a scene snapshot with its clusters and
QTC_C1 relations, and F^ts against constant velocity on a few test samples."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import masi_fast

from .datasets import datasets
from .experiments import Experiment
from .rundir import RunDir
from .scenes import first_scene


def figures(
    cfg: dict,
    run: RunDir,
    roles: dict[str, list[Any]],
    exps: list[Experiment],
    results: list[dict],
    fps: float,
) -> list[Path]:
    """Write every figure under ``plots/``; the paths written."""
    from .. import plots

    folder = run.plots_dir
    made: list[Path] = []
    histories = {}
    for exp in exps:
        summary = run.train_summary(exp.key)
        if summary is not None and summary.get("epochs"):
            histories[exp.key] = summary["epochs"]
    if histories:
        made.append(plots.training_curves(histories, folder / "training_curves.png"))
    made.append(plots.dqtc_per_step(results, fps, folder / "dqtc_per_step.png"))
    made.append(snapshot(cfg, roles, folder / "scene_snapshot.png"))
    ts = [e for e in exps if e.framework == "ts"]
    if ts:
        made.append(track_plot(cfg, run, roles, ts[0], folder / "tracks_ts_vs_cv.png"))
    return made


def snapshot(cfg: dict, roles: dict[str, list[Any]], path: Path) -> Path:
    """The busiest step of the first scene: up to four egos, their radius R, and the QTC_C1
    relations to the agents inside it."""
    from .. import plots

    scene = first_scene(roles)
    tracks = scene.tracks
    present = (~np.isnan(tracks[..., 0])).sum(axis=1)
    step = max(int(np.argmax(present)), 1)
    radius = float(cfg["samples"]["radii"][0])
    movers = [
        j
        for j in range(tracks.shape[1])
        if not np.asarray(scene.static)[j] and not np.isnan(tracks[step, j, 0])
    ]
    sym = masi_fast.encode_qtc(tracks[step - 1 : step + 1], "c1")[1]
    labels: dict[tuple[int, int], np.ndarray] = {}
    egos = []
    for ego in movers:
        d = np.linalg.norm(tracks[step] - tracks[step, ego], axis=1)
        near = [j for j in np.flatnonzero(d <= radius) if j != ego]
        if near:
            egos.append(ego)
            for j in near:
                labels[(ego, int(j))] = sym[ego, j]
        if len(egos) >= 4:
            break
    return plots.scene_snapshot(
        tracks,
        scene.kinds,
        step,
        radius,
        egos,
        labels,
        path,
        objects=dict(scene.objects),
        title=f"{scene.name}: step {step}, R = {radius:g} m, QTC_C1",
    )


def track_plot(
    cfg: dict, run: RunDir, roles: dict[str, list[Any]], exp: Experiment, path: Path
) -> Path:
    """True and predicted futures (F^ts, constant velocity) of three test samples."""
    import torch
    from torch.utils.data import default_collate

    from .. import plots
    from ..baselines import ConstantVelocity
    from ..train import load_model

    ds = datasets(cfg, roles, exp)["test"]
    model = load_model(run.best_checkpoint(exp.key))
    # Samples with the most real members are the interesting ones.
    n = min(3, len(ds))
    items = [ds[i] for i in np.linspace(0, len(ds) - 1, num=min(len(ds), 30)).astype(int)]
    items = sorted(items, key=lambda it: -int(it["x_mask"][-1].sum()))[:n]
    batch = default_collate(items)
    with torch.no_grad():
        pred = model(batch["x"]).numpy().astype(float)
    cv = ConstantVelocity().predict_coords(batch["x"], batch["x_mask"], int(ds.future))
    fake = ~batch["x_mask"].numpy().any(axis=1)  # (B, S)
    pred[np.broadcast_to(fake[:, None, :], pred.shape[:-1])] = np.nan
    return plots.predicted_tracks(
        _nan_masked(batch["x"], batch["x_mask"]),
        _nan_masked(batch["y"], batch["y_mask"]),
        {"ts": pred, "cv": cv},
        path,
        title=f"R = {exp.radius:g} m, T_f = {exp.horizon_s:g} s",
    )


def _nan_masked(values: Any, mask: Any) -> np.ndarray:
    arr = np.asarray(values, dtype=float).copy()
    arr[~np.asarray(mask, dtype=bool)] = np.nan
    return arr
