"""ETH / UCY: ``frame id x y`` text files, folders of them and leave-one-out split folders."""

from __future__ import annotations

import io
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..scene import Scene
from .records import PathLike, assemble, check_fps, id_str, read_text


def _fast_ethucy(path: Path, text: str, fps: float, frame_step: int | None) -> Scene | None:
    """Vectorised parse of a well-formed file; None (use the checked line-by-line parse, which
    names the bad line) whenever anything is unusual."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            arr = np.loadtxt(io.StringIO(text), ndmin=2, comments="#", dtype=np.float64)
    except (ValueError, UserWarning):
        return None
    if arr.shape[0] == 0 or arr.shape[1] != 4 or not np.isfinite(arr).all():
        return None
    if not ((arr[:, 0] == np.round(arr[:, 0])).all() and (arr[:, 1] == np.round(arr[:, 1])).all()):
        return None
    if np.abs(arr[:, :2]).max() > 2**52:
        return None
    try:
        return assemble(
            frames=arr[:, 0].astype(np.int64),
            ids=[str(v) for v in arr[:, 1].astype(np.int64).tolist()],
            xy=arr[:, 2:],
            lines=np.arange(1, arr.shape[0] + 1),
            source=str(path),
            fps=fps,
            frame_step=frame_step,
            name=path.stem,
        )
    except ValueError:  # e.g. a duplicate: re-parse line by line for the exact line numbers
        return None


def _load_ethucy_file(path: Path, fps: float, frame_step: int | None) -> Scene:
    text = read_text(path)
    fast = _fast_ethucy(path, text, fps, frame_step)
    if fast is not None:
        return fast
    frames: list[int] = []
    ids: list[str] = []
    xy: list[tuple[float, float]] = []
    lines: list[int] = []
    for ln, line in enumerate(text.splitlines(), start=1):
        parts = line.split("#", 1)[0].split()  # a comment, whole line or trailing, as loadtxt
        if not parts:
            continue
        if len(parts) != 4:
            raise ValueError(
                f"{path}:{ln}: expected 4 fields 'frame id x y', got {len(parts)}: {line!r}"
            )
        try:
            fr = float(parts[0])
        except ValueError:
            raise ValueError(f"{path}:{ln}: field 'frame' is not a number: {parts[0]!r}") from None
        if not (math.isfinite(fr) and fr.is_integer()):
            raise ValueError(f"{path}:{ln}: field 'frame' must be a whole number, got {parts[0]!r}")
        vals = []
        for nm, s in (("x", parts[2]), ("y", parts[3])):
            try:
                vals.append(float(s))
            except ValueError:
                raise ValueError(f"{path}:{ln}: field {nm!r} is not a number: {s!r}") from None
        frames.append(int(fr))
        ids.append(id_str(parts[1]))
        xy.append((vals[0], vals[1]))
        lines.append(ln)
    return assemble(
        frames=frames,
        ids=ids,
        xy=xy,
        lines=lines,
        source=str(path),
        fps=fps,
        frame_step=frame_step,
        name=path.stem,
    )


def load_ethucy(
    path: PathLike, *, fps: float = 2.5, frame_step: int | None = 10
) -> Scene | dict[str, Any]:
    """ETH/UCY tracks (``frame id x y`` per line, whitespace-separated, world metres).

    Args:
        path: a sequence file -> one Scene; a folder of ``.txt`` files -> ``{stem: Scene}``
            (sorted); a leave-one-out split folder holding ``train/``, ``val/``, ``test/`` ->
            ``{"train": {stem: Scene}, "val": {...}, "test": {...}}`` (the parts present).
            Columns are in natural id order ("2" before "10").
        fps: frames per second of the annotation (2.5 for ETH/UCY).
        frame_step: frame-number increment between annotated frames (10 for ETH/UCY; None
            infers it as the gcd of the frame differences). Frames off the grid raise.

    The scene has one row per grid frame from the first to the last annotated frame (frames
    with nobody are all-NaN rows); ``timestamps = frame / (frame_step * fps)``. Ids are the
    file's pedestrian ids as str ("1.0" -> "1").
    """
    p = Path(path)
    rate = check_fps(fps)
    if p.is_file():
        return _load_ethucy_file(p, rate, frame_step)
    if not p.is_dir():
        raise ValueError(f"{p}: no such ETH/UCY file or folder")
    parts = [d for d in ("train", "val", "test") if (p / d).is_dir()]
    if parts:
        return {d: load_ethucy(p / d, fps=rate, frame_step=frame_step) for d in parts}
    files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix == ".txt")
    if not files:
        raise ValueError(f"{p}: folder holds no .txt sequence files nor train/val/test folders")
    return {f.stem: _load_ethucy_file(f, rate, frame_step) for f in files}
