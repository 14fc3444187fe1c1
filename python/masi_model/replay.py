"""Scene replays: a recorded scene fed frame by frame to the online predictors, drawn over time.

Every picture shows the agents and key objects, short trails, the radial cluster (radius R) of
one ego, its members numbered with their true and predicted QTC_C1 relation a little ahead
(``lookahead_s``, coloured by their conceptual distance: green equal, orange close, red far),
the predicted paths of F^ts and constant velocity beside the true future path, and the
predictor's summary. The predictions are those of :class:`masi_model.stream.Predictor`, so
the replay shows what a robot running the model would have seen.

Formats, chosen by the output's suffix: ``.gif`` (matplotlib + Pillow, always there), ``.mp4``
(matplotlib's ffmpeg writer: needs ``ffmpeg`` on the PATH) and ``.html`` (a self-contained
player, one file with the data and a canvas drawing of each frame, a time slider and play
button; no server, no download).
"""

from __future__ import annotations

import html
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch

import masi_fast

from .files import atomic_write, write_text
from .frameworks import RESULT_VARIANT
from .stream import Predictor

FORMATS = (".gif", ".mp4", ".html")
#: Resolution of the gif / mp4 pictures (dots per inch; they are 11 inches wide).
DPI = 90
#: Pictures per second of scene time when ``every`` is not given.
PICTURES_PER_S = 5.0
#: How far back the trails reach (seconds).
TRAIL_S = 2.0
_SIGN = {-1: "-", 0: "0", 1: "+"}
# Relations (links and member numbers) by d_QTC between the predicted and the true state.
_COLORS = {"good": "#1a9850", "close": "#e08214", "far": "#c51b7d", "none": "#9e9e9e"}
_PATHS = {  # name: (colour, matplotlib style, dash pattern for the html player)
    "truth": ("#333333", "--", [6, 4]),
    "ts": ("#0b3d91", "-", []),
    "cv": ("#7b4fc9", ":", [2, 3]),
}
_PERSON, _ROBOT, _OBJECT, _EGO = "#1f77b4", "#d62728", "#8c564b", "#ff7f0e"


@dataclass
class Link:
    """One member of the ego's cluster in one picture."""

    index: int
    member: str
    xy: tuple[float, float]
    predicted: str  # QTC_C1 state, e.g. "-+0-"; "out" for the impossible state (beyond R)
    true: str
    distance: int | None  # d_QTC between them; None when the truth is not known
    color: str


@dataclass
class Picture:
    """What one frame of the replay shows (the data every renderer draws)."""

    frame: int
    time: float
    ids: list[str]
    kinds: list[str]
    xy: np.ndarray  # (N, 2) present agents and objects
    ego: str | None
    ego_xy: tuple[float, float] | None
    links: list[Link] = field(default_factory=list)
    paths: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (slots, T, 2)
    events: list[dict[str, Any]] = field(default_factory=list)  # the predictor's approaches


@dataclass
class Replay:
    """The result of :func:`replay`: the pictures, the file they were written to, and what
    each one drew (``drawn``: counts of agents, links and paths taken from the drawing)."""

    path: Path
    ego: str
    pictures: list[Picture]
    view: tuple[float, float, float, float]
    radius: float
    variant: str
    near_m: float
    scene: Any
    title: str
    caption: str
    fps: float
    every: int
    drawn: list[dict[str, int]] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return len(self.pictures)


def replay(
    scene: Any,
    predictors: Predictor | list[Predictor],
    out: str | os.PathLike,
    *,
    ego: str | None = None,
    start_s: float = 0.0,
    duration_s: float = 60.0,
    every: int | None = None,
    lookahead_s: float = 1.0,
    progress: bool = True,
) -> Replay:
    """Replay ``scene`` through ``predictors`` and write the animation ``out``.

    Args:
        scene: a :class:`masi_fast.Scene` (resampled to the predictors' frame rate first when
            it has another).
        predictors: one or more :class:`Predictor` (the first gives the QTC relations; e.g. the
            F^ts model and constant velocity). For the replay they follow the ego only and
            resample with the scene's own rule (no gap of the scene is bridged), so that they
            predict what the offline pipeline computes for the same windows; they are reset
            before and after it.
        out: ``.gif``, ``.mp4`` (needs ffmpeg) or ``.html``.
        ego: the id to follow; default: the robot if the scene has one, else the moving agent
            most often walking (> 0.3 m/s) with another moving agent within R.
        start_s, duration_s: the span replayed (seconds from the scene's first frame); the
            frames before it feed the predictors' history.
        every: draw every ``every``-th frame (default: about 5 pictures a second).
        lookahead_s: the relations shown are those this far ahead (at least one step).
        progress: a tqdm progress bar.
    """
    path, _ = _output(out)
    preds = [predictors] if isinstance(predictors, Predictor) else list(predictors)
    if not preds or not all(isinstance(p, Predictor) for p in preds):
        raise TypeError("predictors must be one Predictor or a list of them")
    if every is None:
        every = max(1, int(round(preds[0].fps / PICTURES_PER_S)))
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    for name, v in (("start_s", start_s), ("duration_s", duration_s), ("lookahead_s", lookahead_s)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number of seconds >= 0, got {v!r}")
    fps = preds[0].fps
    if any(abs(p.fps - fps) > 1e-9 for p in preds):
        raise ValueError("the predictors of one replay must share a frame rate")
    if abs(float(scene.fps) - fps) > 1e-9:
        scene = scene.resample(fps)
    rel = scene.timestamps - scene.timestamps[0]
    shown = np.flatnonzero((rel >= start_s - 1e-9) & (rel < start_s + duration_s - 1e-9))
    if not len(shown):
        raise ValueError(
            f"the scene ({scene.duration_s:.1f} s) has no frame in {start_s:g} .. "
            f"{start_s + duration_s:g} s"
        )
    radius = preds[0].radius
    ego = _choose_ego(scene, shown, radius) if ego is None else str(ego)
    if ego not in set(scene.ids.tolist()):
        raise ValueError(f"ego {ego!r} is not an id of the scene {scene.name!r}")
    warm = max(0, int(shown[0]) - preds[0].history - 1)
    lookahead = max(1, min(int(round(lookahead_s * fps)), preds[0].future))
    name = _relation_result(preds[0])
    variant = RESULT_VARIANT[name]
    saved = [(p.egos, p.tracks.max_gap_s) for p in preds]
    threads = torch.get_num_threads()
    try:
        # One ego at a time: a batch of one, where more threads only wait for each other.
        torch.set_num_threads(1)
        for p in preds:
            p.reset()
            p.egos = {ego}
            p.tracks.max_gap_s = 1.5 / fps  # the scene's own rule: no gap is bridged
        pictures = _pictures(scene, preds, ego, warm, shown, every, lookahead, name, progress)
    finally:
        torch.set_num_threads(threads)
        for p, (egos, gap) in zip(preds, saved):
            p.reset()
            p.egos, p.tracks.max_gap_s = egos, gap
    names = " + ".join(p.name for p in preds)
    title = f"{scene.name or 'scene'}: ego {ego}; {names}"
    caption = (
        f"R = {radius:g} m; relations: QTC_{variant.upper()} of (ego, member) "
        f"{lookahead / fps:.1f} s ahead, predicted ({name}) | true"
    )
    result = Replay(
        path,
        ego,
        pictures,
        _view(scene, shown),
        radius,
        variant,
        preds[0].near_m,
        scene,
        title,
        caption,
        fps,
        every,
    )
    return write_replay(result, path, progress=progress)


def write_replay(
    result: Replay,
    out: str | os.PathLike,
    *,
    duration_s: float | None = None,
    progress: bool = True,
) -> Replay:
    """Write the pictures of a :func:`replay` to another file (``.gif``, ``.mp4``, ``.html``),
    all of them or those of its first ``duration_s`` seconds; the written :class:`Replay`."""
    path, suffix = _output(out)
    pictures = result.pictures
    if duration_s is not None and pictures:
        pictures = [p for p in pictures if p.time - pictures[0].time < duration_s - 1e-9]
    part = replace(result, path=path, pictures=pictures, drawn=[])
    if suffix == ".html":
        _write_html(part)
    else:
        _write_movie(part, suffix, progress)
    return part


def _output(out: str | os.PathLike) -> tuple[Path, str]:
    """The output path and its format, refused before any work when it cannot be written."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"the replay's output must end in {', '.join(FORMATS)}; got {path.name}")
    if suffix == ".mp4":
        _require_ffmpeg()
    return path, suffix


def _require_ffmpeg() -> None:
    if shutil.which("ffmpeg") is None:
        raise FileNotFoundError(
            "writing .mp4 needs ffmpeg on the PATH, and it was not found: install ffmpeg "
            "(e.g. apt install ffmpeg), or write a .gif or .html replay"
        )


def _choose_ego(scene: Any, shown: np.ndarray, radius: float) -> str:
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


def _relation_result(p: Predictor) -> str:
    """The result whose QTC states a replay shows: C1 where the predictor has it."""
    return {
        "ts": "ts,1",
        "cv": "cv,1",
        "persist": "persist,1",
        "QTC-4": "QTC-4",
        "QTC-6": "QTC-6",
    }[p.framework]


def _pictures(
    scene: Any,
    preds: list[Predictor],
    ego: str,
    warm: int,
    shown: np.ndarray,
    every: int,
    lookahead: int,
    name: str,
    progress: bool,
) -> list[Picture]:
    from .stream import replay_frames

    drawn = set(shown[::every].tolist())
    col = {i: j for j, i in enumerate(scene.ids.tolist())}
    ego_col = col[ego]
    main = preds[0]
    variant = RESULT_VARIANT[name]
    frames = replay_frames(scene, start=warm, stop=int(shown[-1]) + 1)
    bar = _bar(int(shown[-1]) + 1 - warm, progress, "predict")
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
        true = _true_states(
            scene, f, ego_col, [col[m] for m in members], lookahead, main.radius, variant
        )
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
                    _COLORS[grade],
                )
            )
        slots = [ego_col] + [col[m] for m in members]
        stop = min(scene.n_frames, f + 1 + main.future)
        pic.paths["truth"] = np.transpose(scene.tracks[f + 1 : stop, slots], (1, 0, 2))
        for p, o in zip(preds, outs):
            if o.coords is None or ego not in o.egos.tolist():
                continue
            k = o.egos.tolist().index(ego)
            real = np.concatenate([[True], o.members[k] != ""])
            pic.paths["ts" if p.framework == "ts" else "cv"] = np.transpose(
                o.coords[k][:, real], (1, 0, 2)
            )
    bar.close()
    return pictures


def _true_states(
    scene: Any, f: int, ego: int, members: list[int], k: int, radius: float, variant: str
) -> np.ndarray | None:
    """The true QTC state of (ego, member) for the motion f+k-1 -> f+k (the rule of the
    offline labels, in the same frame: relative to the ego at f), or None past the scene's
    end."""
    if f + k >= scene.n_frames or not members:
        return None
    window = scene.tracks[f + k - 1 : f + k + 1, [ego, *members]] - scene.tracks[f, ego]
    return masi_fast.qtc_from_coords(window[None], variant, radius)[0, 0]


def _bar(total: int, progress: bool, what: str) -> Any:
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


def _view(scene: Any, shown: np.ndarray) -> tuple[float, float, float, float]:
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


def _outside(xy: np.ndarray, view: tuple[float, ...]) -> int:
    x0, x1, y0, y1 = view
    return int(((xy[:, 0] < x0) | (xy[:, 0] > x1) | (xy[:, 1] < y0) | (xy[:, 1] > y1)).sum())


def _panel(pic: Picture, ego_name: str, near_m: float) -> str:
    if pic.ego is None:
        return f"{ego_name} is not in a full window\n(no prediction at this frame)"
    lines = [f"cluster of {pic.ego}: {len(pic.links)} members", " #  member         pred | true"]
    for ln in pic.links:
        d = "" if ln.distance is None else f"  d {ln.distance}"
        lines.append(f"{ln.index:2d}  {ln.member[:14]:<14} {ln.predicted:>4} | {ln.true:<4}{d}")
    if pic.events:
        lines += ["", "predicted approaches:"]
        for ev in pic.events[:6]:
            when = (
                f"< {near_m:g} m in {ev['eta_s']:.1f} s"
                if ev["eta_s"] is not None
                else f"for {ev['for_s']:.1f} s"
            )
            lines.append(f" {ev['agent'][:12]} -> {ev['target'][:12]}: {when}")
        if len(pic.events) > 6:
            lines.append(f" ... and {len(pic.events) - 6} more")
    return "\n".join(lines)


# --- gif / mp4 -------------------------------------------------------------------------------
def _write_movie(result: Replay, suffix: str, progress: bool) -> None:
    from .plots import _plt

    plt = _plt()
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    scene, title, caption, fps, every = (
        result.scene,
        result.title,
        result.caption,
        result.fps,
        result.every,
    )
    x0, x1, y0, y1 = result.view
    # The map keeps its aspect; the figure is as tall as the map needs (within limits).
    width, map_w = 11.0, 6.4
    map_h = min(7.0, max(3.6, map_w * (y1 - y0) / max(x1 - x0, 1e-9)))
    fig_h = map_h + 1.1
    fig = plt.figure(figsize=(width, fig_h), dpi=DPI)
    ax = fig.add_axes((0.055, 0.65 / fig_h, map_w / width, map_h / fig_h))
    side = fig.add_axes((0.66, 0.02, 0.335, 1 - 0.5 / fig_h))
    side.axis("off")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)", fontsize=8, labelpad=1)
    ax.set_ylabel("y (m)", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.93", lw=0.6)
    fig.text(0.06, 1 - 0.3 / fig_h, title, fontsize=10, weight="bold")
    fig.text(0.06, 0.12 / fig_h, caption, fontsize=7.5, color="0.3")
    kinds = np.asarray(scene.kinds)
    objs = np.flatnonzero(kinds == "object")
    if len(objs):
        oxy = scene.tracks[0, objs]
        ax.scatter(oxy[:, 0], oxy[:, 1], marker="^", s=46, c=_OBJECT, zorder=3)
        for j, (ox, oy) in zip(objs, oxy):
            ax.annotate(
                str(scene.ids[j]),
                (ox, oy),
                xytext=(4, -9),
                textcoords="offset points",
                fontsize=6.5,
                color=_OBJECT,
            )
    trails = LineCollection([], colors="0.78", linewidths=0.9, zorder=1)
    ax.add_collection(trails)
    paths = {}
    for name, (color, style, _) in _PATHS.items():
        paths[name] = LineCollection([], colors=color, linestyles=style, linewidths=1.4, zorder=4)
        ax.add_collection(paths[name])
    links = LineCollection([], linewidths=2.0, alpha=0.8, zorder=2)
    ax.add_collection(links)
    people = ax.scatter([], [], s=22, c=_PERSON, zorder=5)
    robots = ax.scatter([], [], marker="s", s=40, c=_ROBOT, zorder=5)
    ego_dot = ax.scatter([], [], s=70, c=_EGO, edgecolors="k", linewidths=0.8, zorder=6)
    circle = plt.Circle(
        (0, 0), result.radius, fill=False, ls="--", lw=1.2, color=_EGO, visible=False
    )
    ax.add_patch(circle)
    numbers = [
        ax.text(
            0,
            0,
            "",
            fontsize=8,
            weight="bold",
            ha="left",
            va="bottom",
            zorder=7,
            visible=False,
            bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 0.5},
        )
        for _ in range(max([len(p.links) for p in result.pictures] + [1]))
    ]
    clock = ax.text(
        0.01,
        0.99,
        "",
        transform=ax.transAxes,
        va="top",
        fontsize=8,
        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
    )
    panel = side.text(0.0, 1.0, "", va="top", ha="left", family="monospace", fontsize=7.5)
    handles = [
        Line2D([], [], marker="o", ls="", color=_PERSON, label="person"),
        Line2D([], [], marker="s", ls="", color=_ROBOT, label="robot"),
        Line2D([], [], marker="^", ls="", color=_OBJECT, label="key object"),
        Line2D([], [], marker="o", ls="", color=_EGO, mec="k", label="ego, radius R"),
        *[
            Line2D(
                [],
                [],
                color=c,
                ls=s,
                label={"truth": "true future", "ts": "F^ts path", "cv": "const. velocity"}[n],
            )
            for n, (c, s, _) in _PATHS.items()
        ],
        *[
            Line2D([], [], color=_COLORS[k], lw=2.5, label=t)
            for k, t in (
                ("good", "relation: predicted = true"),
                ("close", "relation: d_QTC <= 2"),
                ("far", "relation: d_QTC > 2"),
            )
        ],
    ]
    side.legend(handles=handles, fontsize=7, loc="lower left", ncol=2, frameon=False)
    trail_steps = max(1, int(round(TRAIL_S * fps)))

    def draw(i: int) -> dict[str, int]:
        pic = result.pictures[i]
        kinds_now = np.asarray(pic.kinds)
        movers = kinds_now != "object"
        robot = kinds_now == "robot"
        people.set_offsets(pic.xy[movers & ~robot].reshape(-1, 2))
        robots.set_offsets(pic.xy[robot].reshape(-1, 2))
        lo = max(0, pic.frame - trail_steps)
        segs = []
        for j in np.flatnonzero(kinds != "object"):
            tr = scene.tracks[lo : pic.frame + 1, j]
            tr = tr[~np.isnan(tr[:, 0])]
            if len(tr) > 1:
                segs.append(tr)
        trails.set_segments(segs)
        if pic.ego is not None:
            ego_dot.set_offsets([pic.ego_xy])
            circle.center = pic.ego_xy
            circle.set_visible(True)
        else:
            ego_dot.set_offsets(np.zeros((0, 2)))
            circle.set_visible(False)
        seen = [ln for ln in pic.links if np.isfinite(ln.xy).all()]  # members here now
        links.set_segments([[pic.ego_xy, ln.xy] for ln in seen])
        links.set_colors([ln.color for ln in seen])
        for k, txt in enumerate(numbers):
            if k < len(seen):
                txt.set_position(seen[k].xy)
                txt.set_text(str(seen[k].index))
                txt.set_color(seen[k].color)
                txt.set_visible(True)
            else:
                txt.set_visible(False)
        shown_paths = 0
        for name, coll in paths.items():
            arr = pic.paths.get(name)
            segs = []
            if arr is not None and pic.ego_xy is not None:
                for j, slot in enumerate(arr):
                    start = pic.ego_xy if j == 0 else pic.links[j - 1].xy
                    pts = np.vstack([start, slot])
                    pts = pts[~np.isnan(pts[:, 0])]
                    if len(pts) > 1:
                        segs.append(pts)
            coll.set_segments(segs)
            shown_paths += len(segs)
        out = _outside(pic.xy, result.view)
        note = f"; {out} outside the view" if out else ""
        clock.set_text(f"t = {pic.time:5.1f} s   {int(movers.sum())} agents{note}")
        panel.set_text(_panel(pic, result.ego, result.near_m))
        return {
            "agents": len(people.get_offsets()) + len(robots.get_offsets()) + len(objs),
            "links": len(seen),
            "paths": shown_paths,
        }

    n = len(result.pictures)
    bar = _bar(n, progress, "draw")
    delay_ms = int(round(1000 * every / fps))
    try:
        if suffix == ".gif":
            result.drawn = []
            frames = _gif_frames(fig, draw, n, result.drawn, bar)
            first = next(frames)

            def write(fh: Any) -> None:
                first.save(
                    fh,
                    format="GIF",
                    save_all=True,
                    append_images=frames,
                    duration=delay_ms,
                    loop=0,
                    optimize=False,
                )

            atomic_write(result.path, write, binary=True)
        else:
            from matplotlib.animation import FFMpegWriter

            writer = FFMpegWriter(fps=fps / every)
            fd, tmp = tempfile.mkstemp(
                prefix=f".{result.path.name}.", suffix=".mp4", dir=result.path.parent or "."
            )
            os.close(fd)
            try:
                with writer.saving(fig, tmp, dpi=DPI):
                    for i in range(n):
                        result.drawn.append(draw(i))
                        writer.grab_frame()
                        bar.update(1)
                os.replace(tmp, result.path)
            finally:
                Path(tmp).unlink(missing_ok=True)
    finally:
        bar.close()
        plt.close(fig)


def _gif_frames(fig: Any, draw: Any, n: int, drawn: list, bar: Any) -> Any:
    """The pictures as palette images (one palette, taken from the first, for all)."""
    from PIL import Image

    palette = None
    for i in range(n):
        drawn.append(draw(i))
        fig.canvas.draw()
        rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
        if palette is None:
            palette = rgb.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        bar.update(1)
        yield rgb.quantize(palette=palette, dither=Image.Dither.NONE)


# --- html ------------------------------------------------------------------------------------
def _write_html(result: Replay) -> None:
    scene, title, caption, fps, every = (
        result.scene,
        result.title,
        result.caption,
        result.fps,
        result.every,
    )
    kinds = np.asarray(scene.kinds)
    objs = np.flatnonzero(kinds == "object")

    def r(a: Any) -> Any:
        arr = np.round(np.asarray(a, dtype=float), 2)
        return np.where(np.isnan(arr), None, arr).tolist()

    frames = []
    for pic in result.pictures:
        movers = [k != "object" for k in pic.kinds]
        frames.append(
            {
                "t": round(pic.time, 2),
                "f": pic.frame,
                "agents": [
                    [i, k[0], *r(xy)]
                    for i, k, xy, m in zip(pic.ids, pic.kinds, pic.xy, movers)
                    if m
                ],
                "ego": None if pic.ego is None else r(pic.ego_xy),
                "links": [
                    [*r(ln.xy), ln.color, ln.index] for ln in pic.links if np.isfinite(ln.xy).all()
                ],
                "paths": {name: [r(p) for p in arr] for name, arr in pic.paths.items()},
                "panel": _panel(pic, result.ego, result.near_m),
            }
        )
        result.drawn.append(
            {
                "agents": len(frames[-1]["agents"]) + len(objs),
                "links": len(frames[-1]["links"]),
                "paths": sum(len(v) for v in pic.paths.values()),
            }
        )
    data = {
        "title": title,
        "caption": caption,
        "view": result.view,
        "radius": result.radius,
        "delay": int(round(1000 * every / fps)),
        "trail": max(1, int(round(TRAIL_S * fps))),
        "objects": [[str(scene.ids[j]), *r(scene.tracks[0, j])] for j in objs],
        "styles": {n: [c, d] for n, (c, _, d) in _PATHS.items()},
        "colors": _COLORS,
        "kinds": {"person": _PERSON, "robot": _ROBOT, "object": _OBJECT, "ego": _EGO},
        "frames": frames,
    }
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = resources.files("masi_model").joinpath("data/replay_player.html").read_text("utf-8")
    write_text(
        result.path, page.replace("__TITLE__", html.escape(title)).replace("__DATA__", payload)
    )


__all__ = ["FORMATS", "Link", "Picture", "Replay", "replay", "write_replay"]
