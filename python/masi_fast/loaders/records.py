"""What every text loader shares: records (frame, id, x, y) -> a Scene on the full frame grid,
with columns in natural id order, and the checks of frame rates and files."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..arguments import positive
from ..scene import MAX_GRID_FRAMES, Scene

PathLike = str | os.PathLike[str]


#: A decimal float as text (no "nan", "inf", hex or underscores).
_FLOAT_TEXT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def id_str(value: Any) -> str:
    """A dataset id as str: integral floats ("1.0", 1.0) become "1"; others are kept as text."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() else repr(value)
    text = str(value).strip()
    # integer text read as an integer, not through a float (whose 53 bits merged distinct
    # ids beyond 2**53); "12.0" and "12." are 12 as before
    whole = re.fullmatch(r"([+-]?\d+)(?:\.0*)?", text)
    if whole:
        return str(int(whole.group(1)))
    # other number text that is a whole number a float holds exactly ("1e0", "1.5e1"): that
    # number, as numpy's parse of a whole file reads it (so one odd line elsewhere, which
    # sends the file through the line-by-line parse, no longer splits "1e0" from "1")
    if _FLOAT_TEXT.fullmatch(text):
        number = float(text)
        if number.is_integer() and abs(number) < 2**53:
            return str(int(number))
    return text


def natural_key(text: str) -> tuple:
    """Sort key that orders "pedestrian:9" before "pedestrian:10" and "2" before "10"."""
    parts = re.split(r"(\d+)", text)
    # isdecimal, as \d: "²" is a digit to isdigit, but not a number int() reads
    return tuple((0, int(p), "") if p.isdecimal() else (1, 0, p) for p in parts if p)


def sorted_columns(first_seen: Iterable[str]) -> dict[str, int]:
    """Column index of each id: ids in natural order (numeric parts compared as numbers)."""
    return {k: j for j, k in enumerate(sorted(first_seen, key=natural_key))}


def _frame_step(frames: np.ndarray, given: int | None, source: str, lines: np.ndarray) -> int:
    uniq = np.unique(frames)
    if given is not None:
        if isinstance(given, bool) or not isinstance(given, (int, np.integer)) or given <= 0:
            raise ValueError(f"frame_step must be a positive int, got {given!r}")
        off = (frames - uniq[0]) % given != 0
        if off.any():
            i = int(np.argmax(off))
            raise ValueError(
                f"{source}:{lines[i]}: frame {frames[i]} is not on the grid of frame_step {given} "
                f"starting at frame {uniq[0]}"
            )
        return int(given)
    if uniq.size < 2:
        return 1
    return int(np.gcd.reduce(np.diff(uniq)))


# Frame numbers beyond this are refused: differences of frames then always fit in int64.
_MAX_FRAME = 2**53


def grid_frames(first: int, last: int, source: Any) -> np.ndarray:
    """Every frame number from ``first`` to ``last`` (:func:`check_grid`'s bound)."""
    check_grid(last - first + 1, first, last, source)
    return np.arange(first, last + 1)


def check_grid(steps: int, first: int, last: int, source: Any) -> None:
    """Refuse a frame grid of more than :data:`MAX_GRID_FRAMES` steps, naming the frames."""
    if steps > MAX_GRID_FRAMES:
        raise ValueError(
            f"{source}: frames {first} to {last} make a grid of {steps:,} steps, more than "
            f"{MAX_GRID_FRAMES:,} (a wrong frame number?)"
        )


def assemble(
    *,
    frames: Sequence[int] | np.ndarray,
    ids: list[str],
    xy: Sequence[tuple[float, float]] | np.ndarray,
    lines: Sequence[int] | np.ndarray,
    source: str,
    fps: float,
    frame_step: int | None,
    kinds: Mapping[str, str] | None = None,
    name: str = "",
    meta: dict[str, Any] | None = None,
    what: str = "line",
) -> Scene:
    """Records (frame, id, x, y) -> Scene on the full frame grid; columns in natural id order.

    ``frames``, ``xy`` and ``lines`` are lists of the parsed records (or arrays)."""
    if len(frames) == 0:
        raise ValueError(f"{source}: no track records found (empty file?)")
    lines = np.asarray(lines, dtype=np.int64)
    values = frames.tolist() if isinstance(frames, np.ndarray) else list(frames)
    out_of_range = [i for i, f in enumerate(values) if abs(f) > _MAX_FRAME]
    if out_of_range:
        i = out_of_range[0]
        raise ValueError(
            f"{source}:{lines[i]}: field 'frame' is {frames[i]}, outside +-2**53 (a frame number)"
        )
    frames = np.asarray(frames, dtype=np.int64)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    bad = ~np.isfinite(xy)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(
            f"{source}:{lines[r]}: field {'xy'[c]!r} is {float(xy[r, c])}; coordinates "
            "must be finite numbers (metres)"
        )
    step = _frame_step(frames, frame_step, source, lines)
    f0 = int(frames.min())
    rows = (frames - f0) // step
    order = sorted_columns(dict.fromkeys(ids))
    cols = np.fromiter((order[i] for i in ids), dtype=np.int64, count=len(ids))
    t = int(rows.max()) + 1
    check_grid(t, f0, int(frames.max()), source)
    n = len(order)
    key = rows * n + cols
    uniq, first_idx, counts = np.unique(key, return_index=True, return_counts=True)
    if (counts > 1).any():
        k = uniq[np.argmax(counts > 1)]
        where = np.flatnonzero(key == k)
        raise ValueError(
            f"{source}: agent id {ids[where[0]]!r} appears twice in frame {frames[where[0]]} "
            f"({what}s {lines[where[0]]} and {lines[where[1]]}); one position per agent per frame"
        )
    tracks = np.full((t, n, 2), np.nan)
    tracks[rows, cols] = xy
    frame_rate = float(fps)
    grid = f0 + step * np.arange(t)
    timestamps = grid / (step * frame_rate)
    id_arr = np.array(list(order), dtype=str)
    kind_arr = (
        np.array([(kinds or {}).get(i, "person") for i in order], dtype=str)
        if n
        else np.array([], dtype=str)
    )
    m = dict(meta or {})
    m.update({"first_frame": f0, "frame_step": step})
    return Scene(
        tracks=tracks,
        ids=id_arr,
        kinds=kind_arr,
        fps=frame_rate,
        timestamps=timestamps,
        name=name,
        source=source,
        objects=_objects(source, tracks, id_arr, kind_arr),
        meta=m,
    )


def _objects(
    source: str, tracks: np.ndarray, ids: np.ndarray, kinds: np.ndarray
) -> dict[str, tuple[float, float]]:
    """The position of every column of kind "object" (present, unmoving, at every frame)."""
    objects: dict[str, tuple[float, float]] = {}
    for j in np.flatnonzero(kinds == "object"):
        col_xy = tracks[:, j]
        if np.isnan(col_xy).any() or not (col_xy == col_xy[0]).all():
            raise ValueError(
                f"{source}: object {str(ids[j])!r} must be present at every frame at one position"
            )
        objects[str(ids[j])] = (float(col_xy[0, 0]), float(col_xy[0, 1]))
    return objects


def check_fps(fps: Any, name: str = "fps") -> float:
    """A frame rate: a finite number > 0."""
    return positive(fps, name, "frames per second")


def read_text(path: Path) -> str:
    """The UTF-8 text of a file; ValueError naming the file when it cannot be read."""
    try:
        return path.read_text(encoding="utf-8-sig")  # a BOM (Excel, Notepad) is not data
    except OSError as err:
        raise ValueError(f"{path}: cannot read: {err}") from None
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not UTF-8 text: {err}") from None
