"""Checks of one tracker frame's fields: each raises TypeError / ValueError naming the field."""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

import masi_fast

#: Kinds of agents a frame may name.
KINDS = masi_fast.scene.KINDS
#: Bounds of a frame's numbers: timestamps in seconds (epoch seconds are ~1.7e9; a clock in
#: nanoseconds is refused, not misread) and world positions in metres.
MAX_ABS_TIME = 1e10
MAX_ABS_COORD = 1e6
#: Agents one frame may hold: a crowd far beyond what one robot's tracker sees, and still
#: within a frame budget of seconds, not minutes (10,000 agents took 14.6 s a frame).
MAX_AGENTS = 1000
#: C0 and C1 control characters and DEL, which ids must not hold (they garble logs).
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def check_timestamp(value: Any) -> float:
    """A frame's time: a finite real number of seconds."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise TypeError(f"timestamp must be a number of seconds, got {type(value).__name__}")
    try:
        t = float(value)
    except OverflowError:
        t = math.inf
    if not math.isfinite(t) or abs(t) > MAX_ABS_TIME:
        raise ValueError(
            f"timestamp must be finite seconds within ±{MAX_ABS_TIME:g}, got {value!r} (a "
            "clock in milli-, micro- or nanoseconds: divide it to seconds)"
        )
    return t


def check_ids(values: Any) -> list[str]:
    """A frame's ids as str: str or int ids, non-empty, unique within the frame."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise TypeError("ids must be a sequence of str or int ids (one per agent)")
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (str, numbers.Integral)):
            raise TypeError(f"ids must be str or int, got {v!r} ({type(v).__name__})")
        text = str(v)
        if not text:
            raise ValueError("ids must not be empty strings")
        if _CONTROL.search(text):  # one scan (a per-character loop cost 0.1 ms a 60-id frame)
            raise ValueError(f"ids must not hold control characters, got {text!r}")
        out.append(text)
        if len(out) > MAX_AGENTS:
            raise ValueError(f"a frame may hold at most {MAX_AGENTS} agents")
    if len(set(out)) != len(out):
        seen: set[str] = set()
        dup = next(i for i in out if i in seen or seen.add(i))  # type: ignore[func-returns-value]
        raise ValueError(f"ids must be unique within a frame, {dup!r} appears twice")
    return out


def check_positions(values: Any, count: int) -> np.ndarray:
    """A frame's positions: (count, 2) finite reals, as float64."""
    try:
        arr = np.asarray(values)
    except ValueError:  # ragged rows: numpy's "inhomogeneous shape" names no argument
        raise ValueError(
            f"positions must have shape (N, 2) = ({count}, 2), one (x, y) per id; got rows of "
            "different lengths"
        ) from None
    if count == 0 and arr.size == 0:  # an empty frame: [] or (0, 2)
        return np.zeros((0, 2))
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"positions must be real numbers of shape (N, 2), got dtype {arr.dtype}")
    if arr.shape != (count, 2):
        raise ValueError(
            f"positions must have shape (N, 2) = ({count}, 2), one (x, y) per id, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError("positions must be finite (leave an agent out of the frame when unseen)")
    if (np.abs(arr) > MAX_ABS_COORD).any():
        raise ValueError(
            f"positions must be metres within ±{MAX_ABS_COORD:g} of the world origin, got "
            f"{float(np.abs(arr).max()):g}"
        )
    return arr.astype(np.float64)


def check_kinds(values: Any, count: int, names: Sequence[str] = (), objects: Any = ()) -> list[str]:
    """A frame's kinds: one of KINDS per id (one for all, or "person" when None); a mover
    (not "object") among ``names`` must not bear a name of ``objects``, the key objects that
    join every frame under their names."""
    if values is None:
        values = ["person"] * count
    elif isinstance(values, str):
        values = [values] * count
    elif not isinstance(values, Iterable):
        raise TypeError(
            f"kinds must be a kind, a list of kinds or None, got {type(values).__name__}"
        )
    out = [str(k) for k in values]
    if len(out) != count:
        raise ValueError(f"kinds must have one entry per id ({count}), got {len(out)}")
    bad = [k for k in out if k not in KINDS]
    if bad:
        raise ValueError(f"kinds must be one of {KINDS}, got {bad[0]!r}")
    for n, k in zip(names, out):
        if k != "object" and n in objects:
            raise ValueError(
                f"id {n!r} is the name of a key object: a tracked {k} needs another id (this "
                "frame was ignored)"
            )
    return out


def check_pose(value: Any) -> np.ndarray | None:
    """The robot's finite (x, y, yaw) in the world as float64 (x, y within
    ``MAX_ABS_COORD``), or None."""
    if value is None:
        return None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged, e.g. [1, 2, [3]]
        arr = np.zeros(0)
    if (
        arr.dtype.kind not in "fiu"
        or arr.shape != (3,)
        or not np.isfinite(arr).all()
        or np.abs(arr[:2]).max() > MAX_ABS_COORD
    ):
        raise ValueError(
            f"pose must be the robot's finite (x, y, yaw) in the world, |x|, |y| <= "
            f"{MAX_ABS_COORD:g} m, got {value!r}"
        )
    return arr.astype(np.float64)


__all__ = [
    "KINDS",
    "MAX_ABS_COORD",
    "MAX_ABS_TIME",
    "MAX_AGENTS",
    "check_ids",
    "check_kinds",
    "check_pose",
    "check_positions",
    "check_timestamp",
]
