"""Plain CSV files with a header naming ``frame,agent_id,x,y`` (and optionally ``kind``)."""

from __future__ import annotations

import csv
import math
import re
import warnings
from pathlib import Path
from typing import Any

from ..scene import KINDS, Scene
from .records import PathLike, assemble, check_fps, read_text

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def load_csv(
    path: PathLike,
    *,
    fps: float | None = None,
    frame_step: int | None = None,
    units: str = "m",
) -> Scene:
    """A CSV with a header naming ``frame,agent_id,x,y`` (any order) and optionally ``kind``.

    Args:
        path: the file. Lines starting with ``#`` are comments; a comment ``# fps = 2.5``
            gives the frame rate.
        fps: frames per second (overrides the ``# fps`` comment; they must agree if both are
            given). Without either, 15 fps is assumed and a warning says so.
        frame_step: frame-number increment between rows of the scene (default: the gcd of
            the frame differences).
        units: unit of x and y, "m", "cm" or "mm"; tracks are converted to metres.

    ``kind`` (when present) is per agent: "person", "robot" or "object" (an object must then
    be present, unmoving, at every frame). Unknown columns are ignored and named in a warning.
    ``agent_id`` is text, as written less surrounding spaces: "1" and "1.0" are two agents
    (ETH/UCY's and TrajNet's ids are numbers and read as numbers: there they are one).
    """
    p = Path(path)
    if units not in _UNITS:
        raise ValueError(f"units must be one of {sorted(_UNITS)}, got {units!r}")
    body, file_fps = _body(p, read_text(p))
    header, records, kinds = _records(p, body, _UNITS[units])
    unknown = [h for h in header if h not in (*_REQUIRED, "kind")]
    if fps is not None:
        rate = check_fps(fps)
        if file_fps is not None and abs(file_fps - rate) > 1e-9:
            raise ValueError(f"{p}: fps={rate} given but the file says '# fps = {file_fps}'")
    elif file_fps is not None:
        rate = file_fps
    else:
        rate = 15.0
        warnings.warn(
            f"{p}: no fps given (argument or '# fps = ...' comment); assuming 15 fps", stacklevel=2
        )
    meta: dict[str, Any] = {"units": units}
    if unknown:
        meta["ignored_columns"] = unknown
        warnings.warn(f"{p}: ignored unknown columns {unknown}", stacklevel=2)
    return assemble(
        **records,
        source=str(p),
        fps=rate,
        frame_step=frame_step,
        kinds=kinds,
        name=p.stem,
        meta=meta,
    )


_REQUIRED = ("frame", "agent_id", "x", "y")


def _body(p: Path, text: str) -> tuple[list[tuple[int, str]], float | None]:
    """The (line number, line) of the header and rows, and the ``# fps`` comment's rate."""
    body: list[tuple[int, str]] = []
    file_fps: float | None = None
    for ln, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s.startswith("#"):
            c = s.lstrip("#").strip()
            # "# fps = 2.5", "# fps: 2.5", "# fps 2.5"; other comments ("# fps of ...") are text
            m = re.fullmatch(r"(?i)fps\s*[=:]?\s*(\S*)", c)
            if m and (not m.group(1) or re.fullmatch(r"[-+.\deE]+|nan|inf", m.group(1))):
                got = _comment_fps(m.group(1), f"{p}:{ln}: '# fps' comment")
                if file_fps is not None and got != file_fps:
                    raise ValueError(
                        f"{p}:{ln}: a second '# fps' comment, {got:g}, after {file_fps:g}"
                    )
                file_fps = got
            continue
        if s:
            body.append((ln, line))
    if not body:
        raise ValueError(f"{p}: empty CSV (a header 'frame,agent_id,x,y' is required)")
    return body, file_fps


def _one_line(p: Path, body: list[tuple[int, str]], reader: Any, i: int) -> int:
    """The file line of record ``i`` (0: the header), which the reader has just read: refused
    where a quoted field ran on over further lines (the csv module joins them into one
    record; the loader's records are one per line)."""
    if reader.line_num != i + 1:
        end = body[reader.line_num - 1][0]
        raise ValueError(
            f"{p}:{body[i][0]}: a quoted field runs on to line {end}: one record per line "
            "(close the quote on its own line)"
        )
    return body[i][0]


def _records(
    p: Path, body: list[tuple[int, str]], scale: float
) -> tuple[list[str], dict[str, list], dict[str, str]]:
    """The header, the records (frames, ids, xy in metres, lines) and the kind of each agent."""
    reader = csv.reader([line for _, line in body])
    header = [h.strip() for h in next(reader)]
    _one_line(p, body, reader, 0)
    missing = [h for h in _REQUIRED if h not in header]
    if missing:
        raise ValueError(
            f"{p}:{body[0][0]}: header lacks the columns {missing} (got {header}); "
            "required: frame,agent_id,x,y (optional: kind)"
        )
    if len(set(header)) != len(header):
        raise ValueError(f"{p}:{body[0][0]}: duplicate column names in header {header}")
    col = {h: i for i, h in enumerate(header)}
    records: dict[str, list] = {"frames": [], "ids": [], "xy": [], "lines": []}
    kinds: dict[str, str] = {}
    for i, row in enumerate(reader, start=1):
        ln = _one_line(p, body, reader, i)
        if len(row) != len(header):
            raise ValueError(f"{p}:{ln}: expected {len(header)} fields, got {len(row)}")
        try:
            fr = float(row[col["frame"]])
        except ValueError:
            raise ValueError(
                f"{p}:{ln}: field 'frame' is not a number: {row[col['frame']]!r}"
            ) from None
        if not (math.isfinite(fr) and fr.is_integer()):
            raise ValueError(f"{p}:{ln}: field 'frame' must be a whole number, got {fr!r}")
        vals = []
        for nm in ("x", "y"):
            try:
                vals.append(float(row[col[nm]]) * scale)
            except ValueError:
                raise ValueError(
                    f"{p}:{ln}: field {nm!r} is not a number: {row[col[nm]]!r}"
                ) from None
        aid = row[col["agent_id"]].strip()
        if not aid:
            raise ValueError(f"{p}:{ln}: field 'agent_id' is empty")
        if "kind" in col:
            _kind(p, ln, aid, row[col["kind"]].strip(), kinds)
        records["frames"].append(int(fr))
        records["ids"].append(aid)
        records["xy"].append((vals[0], vals[1]))
        records["lines"].append(ln)
    return header, records, kinds


def _kind(p: Path, ln: int, aid: str, k: str, kinds: dict[str, str]) -> None:
    if k not in KINDS:
        raise ValueError(f"{p}:{ln}: field 'kind' must be one of {KINDS}, got {k!r}")
    if kinds.setdefault(aid, k) != k:
        raise ValueError(f"{p}:{ln}: agent {aid!r} has kind {k!r} here but {kinds[aid]!r} before")


def _comment_fps(text: str, where: str) -> float:
    """The rate a '# fps' comment gives: its number read from the text, then checked."""
    try:
        value = float(text or "nan")
    except ValueError:
        raise ValueError(f"{where} must be a number (frames per second), got {text!r}") from None
    return check_fps(value, where)
