"""What a trained run directory tells an online predictor: its experiments and key objects."""

from __future__ import annotations

import math
import warnings
from typing import Any

import masi_fast
from masi_fast.arguments import positive

from ..frameworks import get_framework


def find_experiment(
    run: Any,
    framework: str | None = None,
    radius: float | None = None,
    horizon_s: float | None = None,
    *,
    key: str | None = None,
) -> tuple[dict, dict, dict]:
    """The experiment record of a run that matches (its first; F^ts first when no framework
    is asked for), the preprocess record and the run's config."""
    record = run.preprocess_record()
    cfg = run.saved_config()
    exps = list(record["experiments"])
    if key is not None:
        found = [e for e in exps if e["experiment"] == key]
    else:
        want = None if framework in (None, "cv", "persist") else get_framework(framework).name
        found = [
            e
            for e in exps
            if (want is None or e["framework"] == want)
            and (radius is None or abs(e["radius_m"] - float(radius)) < 1e-9)
            and (horizon_s is None or abs(e["horizon_s"] - float(horizon_s)) < 1e-9)
        ]
        if framework is None or framework in ("cv", "persist"):
            found.sort(key=lambda e: e["framework"] != "ts")  # stable: F^ts first
    if not found:
        have = ", ".join(e["experiment"] for e in exps)
        raise ValueError(
            f"{run.path} has no experiment for framework={framework!r}, radius={radius!r}, "
            f"horizon_s={horizon_s!r}; it has: {have}"
        )
    return found[0], record, cfg


def run_objects(run: Any) -> dict[str, tuple[float, float]]:
    """The key objects of a run's first saved scene."""
    for path in run.scene_files():  # preprocess's own (a user's file there is not one)
        return dict(masi_fast.Scene.load(path).objects)
    return {}


def checkpoint_in_run(
    path: Any, framework: str | None, radius: float | None = None, horizon_s: float | None = None
) -> tuple[Any, dict, dict, Any] | None:
    """(run directory, experiment, record, config) of a checkpoint file inside a run
    directory (``<run>/train/<experiment>/checkpoints/<file>``), None elsewhere; ValueError
    when ``framework``, ``radius`` or ``horizon_s`` is given and is not the checkpoint's."""
    from ..rundir import RunDir

    run_dir = path.parents[3] if len(path.parents) > 3 else None
    if run_dir is None or not (run_dir / "preprocess.json").is_file():
        return None
    run = RunDir(run_dir)
    exp, record, cfg = find_experiment(run, key=path.parents[1].name)
    check_asked(
        path, (exp["framework"], exp["radius_m"], exp["horizon_s"]), framework, radius, horizon_s
    )
    return run, exp, record, cfg


def check_asked(path: Any, own: tuple, framework: Any, radius: Any, horizon_s: Any) -> None:
    """ValueError when a framework, radius or horizon asked for is not a checkpoint's ``own``
    (framework, R, T_f): one checkpoint is one experiment (they were silently ignored)."""
    if framework not in (None, own[0]):
        raise ValueError(f"{path} is a {own[0]} model, not {framework!r}")
    for name, want, have in (("radius", radius, own[1]), ("horizon_s", horizon_s, own[2])):
        if want is not None and not math.isclose(float(want), float(have), rel_tol=1e-6):
            raise ValueError(f"{path} is the model of {name} = {float(have):g}, not {want:g}")


def run_fps(fps: float | None, record: dict, where: Any) -> float:
    """The frame rate of a run's experiment ``record``, or ``fps`` when one is asked for:
    warned about when it differs (the models predict in the run's steps, which another rate
    re-times: T_f steps at 15 fps are not the run's 4.8 s at 2.5 fps)."""
    own = float(record["fps"])
    if fps is None:
        return own
    fps = positive(fps, "fps", "frames per second")  # checked before it is warned about
    if not math.isclose(float(fps), own, rel_tol=1e-9):
        warnings.warn(
            f"fps = {fps:g}: {where} was trained at {own:g} fps, so its models' steps are "
            f"1/{own:g} s; at {fps:g} fps every prediction is re-timed. To feed a tracker's "
            "frames, leave fps unset: the stream resamples them to the run's rate",
            stacklevel=4,
        )
    return float(fps)


__all__ = ["check_asked", "checkpoint_in_run", "find_experiment", "run_fps", "run_objects"]
