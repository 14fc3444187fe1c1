"""The report's figures: training curves, d_QTC per step, a scene snapshot with its clusters and
QTC_C1 relations, and F^ts against constant velocity on a few test samples."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import masi_fast

from ..config import RunConfig
from ..rundir import RunDir
from .datasets import datasets
from .experiments import Experiment
from .scenes import first_scene


def figures(
    cfg: RunConfig,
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
    if results:  # a run whose evaluation scored nothing still gets its other figures
        made.append(plots.dqtc_per_step(results, fps, folder / "dqtc_per_step.png"))
    made.append(snapshot(cfg, roles, folder / "scene_snapshot.png"))
    ts = [e for e in exps if e.framework == "ts"]
    if ts:
        made.append(track_plot(cfg, run, roles, ts[0], folder / "tracks_ts_vs_cv.png"))
    return made


#: The report's replay: the test split's first minutes (player) and a preview (gif).
REPLAY_S = {"html": 180.0, "gif": 30.0}


def test_replay(
    cfg: RunConfig, run: RunDir, roles: dict[str, list[Any]], exps: list[Experiment]
) -> list[Path]:
    """The replay of the test split's first minutes through the F^ts model at the largest
    radius and constant velocity: ``replay/test_replay.html`` (the first three minutes) and
    ``replay/test_replay.gif`` (the first 30 s); [] when no experiment has a model to replay."""
    from ..replay import replay, write_replay
    from ..stream import Predictor

    scene, start = _test_part(cfg, roles)
    if scene is None or not exps:
        return []
    ts = [e for e in exps if e.framework == "ts"]
    exp = max(ts or exps, key=lambda e: (e.radius, -e.horizon_s))
    models = [
        Predictor.load(
            run.path, framework=exp.framework, radius=exp.radius, horizon_s=exp.horizon_s
        )
    ]
    if exp.framework == "ts":
        models.append(
            Predictor.load(run.path, framework="cv", radius=exp.radius, horizon_s=exp.horizon_s)
        )
    folder = run.path / "replay"
    folder.mkdir(parents=True, exist_ok=True)
    player = replay(
        scene, models, folder / "test_replay.html", start_s=start, duration_s=REPLAY_S["html"]
    )
    preview = write_replay(player, folder / "test_replay.gif", duration_s=REPLAY_S["gif"])
    return [player.path, preview.path]


def _test_part(cfg: RunConfig, roles: dict[str, list[Any]]) -> tuple[Any, float]:
    """The scene holding the test split and where the split starts (seconds from its first
    frame): the last part of a scene split by time (or, split at random, the same span), the
    first scene of a test/ folder."""
    if roles.get("test"):
        return roles["test"][0], 0.0
    scenes = roles.get("all") or []
    if not scenes:
        return None, 0.0
    scene = scenes[0]
    f_train, f_val, _ = cfg.split.fractions
    cut = int(np.floor(round((f_train + f_val) * scene.n_frames, 9)))  # as split_rows cuts
    if cut >= scene.n_frames:
        return None, 0.0
    return scene, float(scene.timestamps[cut] - scene.timestamps[0])


def snapshot(cfg: RunConfig, roles: dict[str, list[Any]], path: Path) -> Path:
    """The busiest step of the first scene: up to four egos, their radius R, and the QTC_C1
    relations to the agents inside it."""
    from .. import plots

    scene = first_scene(roles)
    tracks = scene.tracks
    present = (~np.isnan(tracks[..., 0])).sum(axis=1)
    step = max(int(np.argmax(present)), 1)
    radius = float(cfg.samples.radii[0])
    movers = [
        j
        for j in range(tracks.shape[1])
        if not np.asarray(scene.static)[j] and not np.isnan(tracks[step, j, 0])
    ]
    opts = cfg.samples.qtc_options()  # the run's labels' options, as every other label
    sym = masi_fast.encode_qtc(
        tracks[step - 1 : step + 1],
        "c1",
        definition=opts.definition,
        threshold=opts.threshold,
        angle_threshold=opts.angle_threshold,
    )[1]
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
        ids=scene.ids.tolist(),
        title=f"{scene.name}: step {step}, R = {radius:g} m, QTC_C1",
    )


def track_plot(
    cfg: RunConfig, run: RunDir, roles: dict[str, list[Any]], exp: Experiment, path: Path
) -> Path:
    """True and predicted futures (F^ts, constant velocity) of three test samples."""
    from torch.utils.data import default_collate

    from .. import plots
    from ..evaluation.baselines import ConstantVelocity
    from ..training.loop import load_model

    ds = datasets(cfg, roles, exp)["test"]
    model = load_model(run.best_checkpoint(exp.key))
    # Samples with the most real members are the interesting ones.
    n = min(3, len(ds))
    items = [ds[i] for i in np.linspace(0, len(ds) - 1, num=min(len(ds), 30)).astype(int)]
    items = sorted(items, key=lambda it: -int(it["x_mask"][-1].sum()))[:n]
    batch = default_collate(items)
    from ..model import fast

    # as evaluation predicts (the mask: a fill value is no position; the engine's path)
    pred = fast.forward(model, batch["x"], batch["x_mask"]).numpy().astype(float)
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
