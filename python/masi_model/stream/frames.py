"""Frames from outside: a recorded scene as a tracker would give it, and the JSON lines of
``masi stream`` (one frame in, one line of predictions out)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .predictor import Predictor


def replay_frames(scene: Any, *, start: int = 0, stop: int | None = None) -> Iterable[tuple]:
    """The frames of a recorded scene as a tracker would give them: (timestamp, ids,
    positions, kinds) of the agents present, key objects included."""
    tracks, ids, kinds = scene.tracks, np.asarray(scene.ids), np.asarray(scene.kinds)
    for f in range(start, scene.n_frames if stop is None else stop):
        here = ~np.isnan(tracks[f, :, 0])
        yield float(scene.timestamps[f]), ids[here].tolist(), tracks[f, here], kinds[here].tolist()


def frame_from_json(line: str) -> dict[str, Any]:
    """One frame of ``masi stream``'s input, ``{"t": .., "agents": [{"id", "x", "y"[, "kind"]}],
    "pose"?: [x, y, yaw]}``, as keyword arguments of :meth:`Predictor.update`."""
    try:
        data = json.loads(line.rstrip("\r\n"))  # a column of the line, not of the next
    except json.JSONDecodeError as exc:
        raise ValueError(f"not a JSON object: {exc.msg} at column {exc.colno}") from None
    except RecursionError:
        raise ValueError("not a frame: JSON nested too deeply") from None
    if not isinstance(data, dict) or "t" not in data or "agents" not in data:
        raise ValueError('a frame is {"t": seconds, "agents": [{"id": .., "x": .., "y": ..}]}')
    agents = data["agents"]
    if not isinstance(agents, list) or not all(isinstance(a, dict) for a in agents):
        raise ValueError('"agents" must be a list of {"id": .., "x": .., "y": ..} objects')
    missing = [k for a in agents for k in ("id", "x", "y") if k not in a]
    if missing:
        raise ValueError(f'every agent needs "id", "x" and "y"; one lacks {missing[0]!r}')
    for a in agents:
        for k in ("x", "y"):
            if isinstance(a[k], bool) or not isinstance(a[k], (int, float)):
                raise TypeError(f'agent {a["id"]!r}: "{k}" must be a number, got {a[k]!r}')
    return {
        "timestamp": data["t"],
        "ids": [a["id"] for a in agents],
        "positions": [[a["x"], a["y"]] for a in agents] if agents else np.zeros((0, 2)),
        "kinds": [a.get("kind", "person") for a in agents],
        "pose": data.get("pose"),
    }


def stream_lines(
    predictor: Predictor, lines: Iterable[str], out: Any, *, strict: bool = False
) -> int:
    """Drive ``predictor`` with JSON lines (:func:`frame_from_json`), writing one JSON line per
    frame to ``out`` (flushed: a pipe sees every frame at once); the number of frames predicted.

    Every input line gets exactly one output line. A line that cannot be used -- a blank
    line, bad JSON, a refused frame, or any failure while predicting or writing it -- gets
    ``{"t", "line", "error"}``; a blank line, bad JSON or a refused frame change nothing (the
    predictor is as it was), a failure after the frame was taken in keeps the frame in the
    history (the next frame predicts with it); with ``strict`` it raises ValueError naming
    its line instead.
    """
    done = 0
    for number, line in enumerate(lines, 1):
        try:
            if not line.strip():
                raise ValueError("empty line: no frame (one JSON frame a line)")
            result = predictor.update(**frame_from_json(line))
            text = json.dumps(result.record(), allow_nan=False)
        except Exception as exc:  # noqa: BLE001 - one bad line must never end the stream
            why = str(exc) if isinstance(exc, (ValueError, TypeError)) else _named(exc)
            if strict:
                raise ValueError(f"stdin line {number}: {why}") from None
            text = json.dumps({"t": _t_of(line), "line": number, "error": why})
        else:
            done += 1
        out.write(text + "\n")
        out.flush()
    return done


def _named(exc: BaseException) -> str:
    """An unexpected failure's text, with its type (a masi bug: worth reporting)."""
    return f"{type(exc).__name__}: {exc}"


def _t_of(line: str) -> Any:
    """The "t" of a line, when it has a readable one (for its error record)."""
    try:
        t = json.loads(line).get("t")
    except (ValueError, AttributeError, RecursionError):
        return None
    return t if isinstance(t, (int, float)) and math.isfinite(t) else None


__all__ = ["frame_from_json", "replay_frames", "stream_lines"]
