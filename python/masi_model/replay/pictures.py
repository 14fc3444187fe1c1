"""A scene through the online predictors, frame by frame: the pictures of a replay (who is
where, the ego's cluster, true and predicted relations, predicted paths) and the area drawn."""

from __future__ import annotations

from typing import Any

import numpy as np

import masi_fast

from ..frameworks import RESULT_VARIANT
from ..stream import Predictor
from .records import Link, Picture, Span
from .style import COLORS

_SIGN = {-1: "-", 0: "0", 1: "+"}


def choose_ego(scene: Any, shown: np.ndarray, radius: float) -> str:
    """The robot, or the moving agent with the most frames in which it walks (> 0.3 m/s)
    with another moving agent within R: the interesting clusters."""
    kinds = np.asarray(scene.kinds)
    robots = np.flatnonzero(kinds == "robot")
    if len(robots):
        return str(scene.ids[robots[0]])
    movers = np.flatnonzero(kinds != "object")
    if not len(movers):
        raise ValueError(f"scene {scene.name!r} has no moving agent to follow")
    tracks = scene.tracks[shown][:, movers]
    diff = tracks[:, :, None] - tracks[:, None]  # (T, M, M, 2)
    with np.errstate(invalid="ignore"):
        near = np.sqrt((diff**2).sum(-1)) <= radius
        speed = np.zeros(tracks.shape[:2])
        speed[1:] = np.sqrt((np.diff(tracks, axis=0) ** 2).sum(-1)) * float(scene.fps)
    near[:, np.arange(len(movers)), np.arange(len(movers))] = False
    walking = np.nan_to_num(speed) > 0.3
    busy = (near.any(axis=2) & walking).sum(axis=0) * 10_000
    busy += (~np.isnan(tracks[..., 0])).sum(axis=0)
    return str(scene.ids[movers[int(np.argmax(busy))]])


def _state(index: int, variant: str) -> str:
    if index == masi_fast.impossible_index(variant):
        return "out"
    return "".join(_SIGN[int(q)] for q in masi_fast.qtc_symbols(np.array([index]), variant)[0])


def relation_result(p: Predictor) -> str:
    """The result whose QTC states a replay shows: C1 where the predictor has it."""
    return {
        "ts": "ts,1",
        "cv": "cv,1",
        "persist": "persist,1",
        "QTC-4": "QTC-4",
        "QTC-6": "QTC-6",
    }[p.framework]


def predict_pictures(scene: Any, preds: list[Predictor], span: Span) -> list[Picture]:
    """The pictures of ``span``: the scene fed frame by frame to ``preds`` (the first gives
    the relations shown)."""
    from ..stream import replay_frames

    ego, warm, shown, lookahead, name = span.ego, span.warm, span.shown, span.lookahead, span.name
    every, progress = span.every, span.progress

    drawn = set(shown[::every].tolist())
    col = {i: j for j, i in enumerate(scene.ids.tolist())}
    ego_col = col[ego]
    main = preds[0]
    variant = RESULT_VARIANT[name]
    frames = replay_frames(scene, start=warm, stop=int(shown[-1]) + 1)
    bar = progress_bar(int(shown[-1]) + 1 - warm, progress, "predict")
    pictures = []
    for f, (t, ids, xy, kinds) in enumerate(frames, start=warm):
        for p in preds:
            p.observe(t, ids, xy, kinds=kinds)
        bar.update(1)
        if f not in drawn:
            continue
        outs = [p.predict() for p in preds]
        pic = Picture(f, float(t - scene.timestamps[0]), ids, kinds, xy.copy(), None, None)
        pictures.append(pic)
        first = outs[0]
        if ego not in first.egos.tolist():
            continue
        e = first.egos.tolist().index(ego)
        pic.ego, pic.ego_xy = ego, tuple(map(float, scene.tracks[f, ego_col]))
        members = [m for m in first.members[e].tolist() if m]
        pic.events = list(first.events)
        label = first.labels[name]
        true = _true_states(scene, f, ego_col, [col[m] for m in members], lookahead, main, variant)
        for j, m in enumerate(members):
            pred = int(label[e, lookahead - 1, j])
            truth = None if true is None else int(true[j])
            d = None
            if truth is not None:
                d = int(
                    masi_fast.conceptual_distance(np.array([truth]), np.array([pred]), variant)[0]
                )
            grade = "none" if d is None else "good" if d == 0 else "close" if d <= 2 else "far"
            pic.links.append(
                Link(
                    j + 1,
                    m,
                    tuple(map(float, scene.tracks[f, col[m]])),
                    _state(pred, variant),
                    "?" if truth is None else _state(truth, variant),
                    d,
                    COLORS[grade],
                )
            )
        # every path starts at its series' position now: a predictor's members (its own
        # T_h) may differ from the first predictor's, whose links are drawn
        slots = [ego_col] + [col[m] for m in members]
        stop = min(scene.n_frames, f + 1 + main.future)
        pic.paths["truth"] = np.transpose(scene.tracks[f:stop, slots], (1, 0, 2))
        for p, o in zip(preds, outs):
            if o.coords is None or ego not in o.egos.tolist():
                continue
            k = o.egos.tolist().index(ego)
            real = np.concatenate([[True], o.members[k] != ""])
            now = scene.tracks[f, [ego_col] + [col[m] for m in o.members[k].tolist() if m]]
            future = np.transpose(o.coords[k][:, real], (1, 0, 2))
            pic.paths["ts" if p.framework == "ts" else "cv"] = np.concatenate(
                [now[:, None], future], axis=1
            )
    bar.close()
    return pictures


def _true_states(
    scene: Any, f: int, ego: int, members: list[int], k: int, pred: Predictor, variant: str
) -> np.ndarray | None:
    """The true QTC state of (ego, member) for the motion f+k-1 -> f+k (the rule of the
    offline labels, with the predictor's radius and QTC options, in the same frame: relative
    to the ego at f), or None past the scene's end or where the ego is not tracked then
    (offline such a window is no sample: an ego is present over its whole window)."""
    if f + k >= scene.n_frames or not members:
        return None
    if np.isnan(scene.tracks[f + k - 1 : f + k + 1, ego]).any():
        return None
    window = scene.tracks[f + k - 1 : f + k + 1, [ego, *members]] - scene.tracks[f, ego]
    options = pred.qtc_options.as_kwargs()
    return masi_fast.qtc_from_coords(window[None], variant, pred.radius, **options)[0, 0]


def progress_bar(total: int, progress: bool, what: str) -> Any:
    if progress:
        try:
            from tqdm.auto import tqdm

            return tqdm(total=total, desc=f"replay: {what}", unit="frame", leave=False)
        except ImportError:  # pragma: no cover - tqdm comes with the model extra
            pass

    class _NoBar:
        def update(self, n: int) -> None:
            pass

        def close(self) -> None:
            pass

    return _NoBar()


def scene_view(scene: Any, shown: np.ndarray) -> tuple[float, float, float, float]:
    """The area drawn: every key object, and the moving agents' positions over the replay
    clipped to their 1st..99th percentile (a stray track does not shrink the room), 1 m more
    on every side."""
    movers = np.asarray(scene.kinds) != "object"
    pts = scene.tracks[shown][:, movers].reshape(-1, 2)
    pts = pts[~np.isnan(pts[:, 0])]
    objs = scene.tracks[0, ~movers] if (~movers).any() else np.zeros((0, 2))
    if len(pts) >= 20:
        lo, hi = np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)
    elif len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo = hi = np.zeros(2)
    if len(objs):
        lo, hi = np.minimum(lo, objs.min(axis=0)), np.maximum(hi, objs.max(axis=0))
    return (float(lo[0] - 1), float(hi[0] + 1), float(lo[1] - 1), float(hi[1] + 1))


__all__ = [
    "choose_ego",
    "predict_pictures",
    "progress_bar",
    "relation_result",
    "scene_view",
]
