"""The radial-cluster samples of the run's scenes for one experiment's window and radius."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

import masi_fast

from ..config import RunConfig
from .scenes import first_scene


def history_steps(cfg: RunConfig, framework: str) -> int:
    """T_h of a framework (``samples.history_ts`` for F^ts, ``history_qtc`` for the others)."""
    s = cfg.samples
    return int(s.history_ts if framework == "ts" else s.history_qtc)


def steps(seconds: float, fps: float) -> int:
    """A duration as a whole number of steps (at least 1), halves rounded up (Python's
    round() takes halves to even: 1.0 s at 2.5 fps would be 2 steps but 1.4 s 4)."""
    return max(1, math.floor(seconds * fps + 0.5))


def run_fps(roles: dict[str, list[Any]]) -> float:
    """The frame rate of the run: the first scene's (every scene must share it)."""
    return float(first_scene(roles).fps)


def build(
    cfg: RunConfig, scene: Any, radius: float, history: int, future: int, n_members: int | None
) -> Any:
    """The samples of one scene, or None (with a warning) when it is shorter than a window."""
    if scene.tracks.shape[0] < history + future:
        warnings.warn(
            f"scene {scene.name!r} ({scene.tracks.shape[0]} steps) is shorter than a window of "
            f"{history + future} steps: skipped",
            stacklevel=2,
        )
        return None
    return masi_fast.build_samples(
        scene.tracks,
        radius,
        history,
        future,
        stride=int(cfg.samples.stride),
        max_members=n_members,
        membership=cfg.samples.membership,
        static=np.asarray(scene.static, dtype=bool),
    )


def n_members(
    cfg: RunConfig, roles: dict[str, list[Any]], radius: float, history: int, future: int
) -> int:
    """n*: ``samples.max_members``, or (0) the largest cluster of the training data: the
    ``train`` scenes, or a scene split in time up to its training cut (the whole scene for a
    random split). Never a validation, test or shift scene: n* is the network's input width
    and weighs μ(d_QTC) through the fake series, so the test data must not set it."""
    fixed = int(cfg.samples.max_members)
    if fixed > 0:
        return fixed
    scenes = list(roles.get("train", []))
    for sc in roles.get("all", []):
        if cfg.split.how == "chronological":
            # split_rows' cut: a training window lies before floor(f_train T)
            sc = sc.slice(stop_frame=math.floor(round(cfg.split.fractions[0] * sc.n_frames, 9)))
        scenes.append(sc)
    largest = 1
    for sc in scenes:
        found = build(cfg, sc, radius, history, future, None)
        if found is not None:
            largest = max(largest, found.n_members)
    return largest
