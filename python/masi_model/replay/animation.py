"""The entry points: :func:`replay` (a scene through the predictors, then a file) and
:func:`write_replay` (the pictures of a replay to another file)."""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..frameworks import RESULT_VARIANT
from ..stream import Predictor
from .movie import write_movie
from .pictures import choose_ego, predict_pictures, relation_result, scene_view
from .player import write_html
from .records import Picture, Replay, Span

FORMATS = (".gif", ".mp4", ".html")
#: Pictures per second of scene time when ``every`` is not given.
PICTURES_PER_S = 5.0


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
    if scene.n_frames == 0:
        raise ValueError(f"the scene {scene.name!r} is empty (no frames): nothing to replay")
    preds, every = _checked(predictors, every, start_s, duration_s, lookahead_s)
    fps = preds[0].fps
    if abs(float(scene.fps) - fps) > 1e-9:
        scene = scene.resample(fps)
    shown = _shown(scene, start_s, duration_s)
    radius = preds[0].radius
    ego = choose_ego(scene, shown, radius) if ego is None else str(ego)
    if ego not in set(scene.ids.tolist()):
        raise ValueError(f"ego {ego!r} is not an id of the scene {scene.name!r}")
    warm = max(0, int(shown[0]) - preds[0].history - 1)
    lookahead = max(1, min(int(round(lookahead_s * fps)), preds[0].future))
    name = relation_result(preds[0])
    variant = RESULT_VARIANT[name]
    span = Span(ego, warm, shown, every, lookahead, name, progress)
    pictures = _follow(scene, preds, span)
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
        scene_view(scene, shown),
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


def _checked(
    predictors: Predictor | list[Predictor],
    every: int | None,
    start_s: float,
    duration_s: float,
    lookahead_s: float,
) -> tuple[list[Predictor], int]:
    """The predictors as a list and ``every`` (its default when None), after checking them
    and the spans (the errors of :func:`replay`)."""
    preds = [predictors] if isinstance(predictors, Predictor) else list(predictors)
    if not preds or not all(isinstance(p, Predictor) for p in preds):
        raise TypeError("predictors must be one Predictor or a list of them")
    if every is None:
        every = max(1, int(round(preds[0].fps / PICTURES_PER_S)))
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    for name, v in (("start_s", start_s), ("duration_s", duration_s), ("lookahead_s", lookahead_s)):
        _seconds(name, v)
    fps = preds[0].fps
    if any(abs(p.fps - fps) > 1e-9 for p in preds):
        raise ValueError("the predictors of one replay must share a frame rate")
    return preds, every


def _seconds(name: str, v: Any, *, positive: bool = False) -> None:
    """ValueError unless ``v`` is a finite number of seconds >= 0 (``positive``: > 0)."""
    least = "> 0" if positive else ">= 0"
    number = isinstance(v, (int, float)) and math.isfinite(v)
    if not number or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} must be a finite number of seconds {least}, got {v!r}")


def _shown(scene: Any, start_s: float, duration_s: float) -> np.ndarray:
    """The frames of the span replayed (seconds from the scene's first frame)."""
    rel = scene.timestamps - scene.timestamps[0]
    shown = np.flatnonzero((rel >= start_s - 1e-9) & (rel < start_s + duration_s - 1e-9))
    if not len(shown):
        raise ValueError(
            f"the scene ({scene.duration_s:.1f} s) has no frame in {start_s:g} .. "
            f"{start_s + duration_s:g} s"
        )
    return shown


def _follow(scene: Any, preds: list[Predictor], span: Span) -> list[Picture]:
    """The pictures, with the predictors following the span's ego alone under the scene's own
    resampling rule; their settings and the torch threads are restored afterwards."""
    fps = preds[0].fps
    saved = [(p.egos, p.max_gap_s, p.objects) for p in preds]
    threads = torch.get_num_threads()
    try:
        # One ego at a time: a batch of one, where more threads only wait for each other.
        torch.set_num_threads(1)
        for p in preds:
            p.reset()
            p.egos = {span.ego}
            p.max_gap_s = 1.5 / fps  # the scene's own rule: no gap is bridged
            p.objects = {}  # the scene's own key objects come with its frames (not the run's)
        return predict_pictures(scene, preds, span)
    finally:
        torch.set_num_threads(threads)
        for p, (egos, gap, objects) in zip(preds, saved):
            p.reset()
            p.egos, p.max_gap_s, p.objects = egos, gap, objects


def write_replay(
    result: Replay,
    out: str | os.PathLike,
    *,
    duration_s: float | None = None,
    progress: bool = True,
) -> Replay:
    """Write the pictures of a :func:`replay` to another file (``.gif``, ``.mp4``, ``.html``),
    all of them or those of its first ``duration_s`` seconds; the written :class:`Replay`.

    ``duration_s`` must be a finite number of seconds > 0 (0 would leave no picture: a
    ValueError, as for a replay without pictures); one shorter than the time between two
    pictures keeps the first picture alone.
    """
    if duration_s is not None:
        _seconds("duration_s", duration_s, positive=True)
    path, suffix = _output(out)
    pictures = result.pictures
    if duration_s is not None and pictures:  # the first picture always: it is at 0 s
        t0 = pictures[0].time
        pictures = pictures[:1] + [p for p in pictures[1:] if p.time - t0 < duration_s - 1e-9]
    if not pictures:  # a gif of none was a StopIteration, an html a player of 0 frames
        raise ValueError(f"the replay {result.path} has no pictures to write")
    part = replace(result, path=path, pictures=pictures, drawn=[])
    if suffix == ".html":
        write_html(part)
    else:
        write_movie(part, suffix, progress)
    return part


def _output(out: str | os.PathLike) -> tuple[Path, str]:
    """The output path and its format, refused before any work when it cannot be written."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"the replay's output must end in {', '.join(FORMATS)}; got {path.name}")
    if path.is_dir():
        raise IsADirectoryError(f"the replay's output {path} is a directory: give a file name")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"the replay's output folder {path.parent} does not exist")
    if suffix == ".mp4":
        _require_ffmpeg()
    return path, suffix


def _require_ffmpeg() -> None:
    if shutil.which("ffmpeg") is None:
        raise FileNotFoundError(
            "writing .mp4 needs ffmpeg on the PATH, and it was not found: install ffmpeg "
            "(e.g. apt install ffmpeg), or write a .gif or .html replay"
        )


def cv_beside(model: Any) -> Any:
    """Constant velocity with ``model``'s window, key objects and egos: the replay partner of
    a checkpoint, which has no 'cv' of its own (reloading it as one was refused, or was the
    network again)."""
    from ..stream import Predictor

    return Predictor.constant_velocity(
        fps=model.fps,
        radius=model.radius,
        history=model.history,
        horizon_s=model.future / model.fps,
        n_members=model.n_members,
        objects=model.objects,
        egos=model.egos,
    )


__all__ = ["FORMATS", "PICTURES_PER_S", "cv_beside", "replay", "write_replay"]
