"""Loaders: JRDB, ETH/UCY, TrajNet++ ndjson and plain CSV files to :class:`~masi_fast.Scene`.

Every loader returns tracks in one fixed world frame (metres) and checks its input: a bad value
raises ValueError naming the file, the line or frame and the field. What a loader deliberately
leaves out (e.g. labels of frames without odometry) is counted in ``scene.meta`` under
``skipped_*`` keys and reported with a warning; nothing is dropped unannounced.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .scene import KINDS, Scene
from .transform import to_local, to_world, yaw_from_quaternion

PathLike = str | os.PathLike[str]


def _id_str(value: Any) -> str:
    """A dataset id as str: integral floats ("1.0", 1.0) become "1"; others are kept as text."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() else repr(value)
    text = str(value).strip()
    try:
        f = float(text)
    except ValueError:
        return text
    if math.isfinite(f) and f.is_integer() and text.lstrip("+-").replace(".", "", 1).isdigit():
        return str(int(f))
    return text


def _natural_key(text: str) -> tuple:
    """Sort key that orders "pedestrian:9" before "pedestrian:10" and "2" before "10"."""
    parts = re.split(r"(\d+)", text)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts if p)


def _sorted_columns(first_seen: Iterable[str]) -> dict[str, int]:
    """Column index of each id: ids in natural order (numeric parts compared as numbers)."""
    return {k: j for j, k in enumerate(sorted(first_seen, key=_natural_key))}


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


def _assemble(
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
    order = _sorted_columns(dict.fromkeys(ids))
    cols = np.fromiter((order[i] for i in ids), dtype=np.int64, count=len(ids))
    t = int(rows.max()) + 1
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
    objects: dict[str, tuple[float, float]] = {}
    for j in np.flatnonzero(kind_arr == "object"):
        col_xy = tracks[:, j]
        if np.isnan(col_xy).any() or not (col_xy == col_xy[0]).all():
            raise ValueError(
                f"{source}: object {str(id_arr[j])!r} must be present at every frame at one "
                "position"
            )
        objects[str(id_arr[j])] = (float(col_xy[0, 0]), float(col_xy[0, 1]))
    return Scene(
        tracks=tracks,
        ids=id_arr,
        kinds=kind_arr,
        fps=frame_rate,
        timestamps=timestamps,
        name=name,
        source=source,
        objects=objects,
        meta=m,
    )


def _check_fps(fps: Any, name: str = "fps") -> float:
    try:
        v = float(fps)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number (frames per second), got {fps!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0 (frames per second), got {fps!r}")
    return v


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"{path}: cannot read: {err}") from None
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not UTF-8 text: {err}") from None


# --- ETH / UCY -------------------------------------------------------------------------------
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
        return _assemble(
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
    text = _read_text(path)
    fast = _fast_ethucy(path, text, fps, frame_step)
    if fast is not None:
        return fast
    frames: list[int] = []
    ids: list[str] = []
    xy: list[tuple[float, float]] = []
    lines: list[int] = []
    for ln, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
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
        ids.append(_id_str(parts[1]))
        xy.append((vals[0], vals[1]))
        lines.append(ln)
    return _assemble(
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
    rate = _check_fps(fps)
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


# --- TrajNet++ -------------------------------------------------------------------------------
def load_trajnet(path: PathLike, *, fps: float | None = None) -> Scene:
    """A TrajNet++ ``.ndjson`` file: ``{"scene": {...}}`` and ``{"track": {"f","p","x","y"}}``.

    All tracks of the file form one Scene (columns = pedestrian ids ``p`` in first-seen order,
    rows = the frame grid). ``fps`` defaults to the scenes' ``fps`` field (they must agree), or
    2.5 when absent. The scene records are kept in ``meta["trajnet_scenes"]`` (id, p, s, e).
    Lines of another record type are counted in ``meta["skipped_records"]`` with a warning.
    """
    p = Path(path)
    text = _read_text(p)
    frames: list[int] = []
    ids: list[str] = []
    xy: list[tuple[float, float]] = []
    lines: list[int] = []
    scenes: list[dict[str, Any]] = []
    scene_fps: set[float] = set()
    skipped = 0
    for ln, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as err:
            raise ValueError(f"{p}:{ln}: malformed JSON: {err.msg}") from None
        if not isinstance(rec, dict):
            raise ValueError(f"{p}:{ln}: expected a JSON object, got {type(rec).__name__}")
        if "track" in rec:
            tr = rec["track"]
            if not isinstance(tr, dict):
                raise ValueError(f"{p}:{ln}: 'track' must be an object")
            for f in ("f", "p", "x", "y"):
                if f not in tr:
                    raise ValueError(f"{p}:{ln}: track lacks the field {f!r}")
            fr = tr["f"]
            if (
                isinstance(fr, bool)
                or not isinstance(fr, (int, float))
                or not float(fr).is_integer()
            ):
                raise ValueError(f"{p}:{ln}: track field 'f' must be a whole frame number")
            vals = []
            for f in ("x", "y"):
                v = tr[f]
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f"{p}:{ln}: track field {f!r} must be a number, got {v!r}")
                vals.append(float(v))
            frames.append(int(fr))
            ids.append(_id_str(tr["p"]))
            xy.append((vals[0], vals[1]))
            lines.append(ln)
        elif "scene" in rec:
            sc = rec["scene"]
            if not isinstance(sc, dict):
                raise ValueError(f"{p}:{ln}: 'scene' must be an object")
            missing = [f for f in ("id", "p", "s", "e") if f not in sc]
            if missing:
                raise ValueError(f"{p}:{ln}: scene lacks the fields {missing}")
            scenes.append({k: sc[k] for k in ("id", "p", "s", "e")})
            if "fps" in sc:
                scene_fps.add(_check_fps(sc["fps"], f"{p}:{ln}: scene field 'fps'"))
        else:
            skipped += 1
    if len(scene_fps) > 1:
        raise ValueError(f"{p}: scenes disagree on fps: {sorted(scene_fps)}")
    if fps is not None:
        rate = _check_fps(fps)
        if scene_fps and abs(rate - next(iter(scene_fps))) > 1e-9:
            raise ValueError(
                f"{p}: fps={rate} given but the file's scenes say fps={next(iter(scene_fps))}"
            )
    else:
        rate = next(iter(scene_fps)) if scene_fps else 2.5
    meta: dict[str, Any] = {"trajnet_scenes": scenes}
    if skipped:
        meta["skipped_records"] = skipped
        warnings.warn(
            f"{p}: skipped {skipped} lines that are neither 'scene' nor 'track' records",
            stacklevel=2,
        )
    return _assemble(
        frames=frames,
        ids=ids,
        xy=xy,
        lines=lines,
        source=str(p),
        fps=rate,
        frame_step=None,
        name=p.stem,
        meta=meta,
    )


# --- CSV ---------------------------------------------------------------------------------------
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
    """
    p = Path(path)
    if units not in _UNITS:
        raise ValueError(f"units must be one of {sorted(_UNITS)}, got {units!r}")
    text = _read_text(p)
    body: list[tuple[int, str]] = []
    file_fps: float | None = None
    for ln, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s.startswith("#"):
            c = s.lstrip("#").strip()
            if c.lower().startswith("fps"):
                val = c[3:].strip().lstrip("=:").strip()
                file_fps = _check_fps(val if val else "nan", f"{p}:{ln}: '# fps' comment")
            continue
        if s:
            body.append((ln, line))
    if not body:
        raise ValueError(f"{p}: empty CSV (a header 'frame,agent_id,x,y' is required)")
    reader = csv.reader([line for _, line in body])
    header = [h.strip() for h in next(reader)]
    required = ("frame", "agent_id", "x", "y")
    missing = [h for h in required if h not in header]
    if missing:
        raise ValueError(
            f"{p}:{body[0][0]}: header lacks the columns {missing} (got {header}); "
            "required: frame,agent_id,x,y (optional: kind)"
        )
    if len(set(header)) != len(header):
        raise ValueError(f"{p}:{body[0][0]}: duplicate column names in header {header}")
    unknown = [h for h in header if h not in (*required, "kind")]
    col = {h: i for i, h in enumerate(header)}
    frames: list[int] = []
    ids: list[str] = []
    xy: list[tuple[float, float]] = []
    lines: list[int] = []
    kinds: dict[str, str] = {}
    for (ln, _), row in zip(body[1:], reader, strict=True):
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
                vals.append(float(row[col[nm]]) * _UNITS[units])
            except ValueError:
                raise ValueError(
                    f"{p}:{ln}: field {nm!r} is not a number: {row[col[nm]]!r}"
                ) from None
        aid = row[col["agent_id"]].strip()
        if not aid:
            raise ValueError(f"{p}:{ln}: field 'agent_id' is empty")
        if "kind" in col:
            k = row[col["kind"]].strip()
            if k not in KINDS:
                raise ValueError(f"{p}:{ln}: field 'kind' must be one of {KINDS}, got {k!r}")
            if kinds.setdefault(aid, k) != k:
                raise ValueError(
                    f"{p}:{ln}: agent {aid!r} has kind {k!r} here but {kinds[aid]!r} before"
                )
        frames.append(int(fr))
        ids.append(aid)
        xy.append((vals[0], vals[1]))
        lines.append(ln)
    if fps is not None:
        rate = _check_fps(fps)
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
    return _assemble(
        frames=frames,
        ids=ids,
        xy=xy,
        lines=lines,
        source=str(p),
        fps=rate,
        frame_step=frame_step,
        kinds=kinds,
        name=p.stem,
        meta=meta,
    )


# --- JRDB ---------------------------------------------------------------------------------------
def _load_json(path: Path, what: str) -> Any:
    if not path.is_file():
        raise ValueError(f"{path}: {what} file not found")
    try:
        with path.open("rb") as fh:
            return json.load(fh)
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: malformed JSON ({what}): {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot read {what}: {err}") from None


def _frame_number(name: Any, source: Path) -> int:
    stem = str(name).split(".", 1)[0]
    if not stem.isdigit():
        raise ValueError(f"{source}: frame key {name!r} is not of the form '000123.pcd'")
    return int(stem)


def _number(obj: Mapping[str, Any], field: str, where: str) -> float:
    if field not in obj:
        raise ValueError(f"{where}: missing field {field!r}")
    v = obj[field]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{where}: field {field!r} must be a finite number, got {v!r}")
    return float(v)


def _odometry_poses(data: Any, source: Path) -> dict[int, tuple[float, float, float]]:
    if not isinstance(data, dict) or not isinstance(data.get("odometry"), dict):
        raise ValueError(f"{source}: expected {{'odometry': {{'000000.pcd': pose, ...}}}}")
    keys, xyz, quat = [], [], []
    for name, pose in data["odometry"].items():
        where = f"{source}: frame {name!r}"
        if (
            not isinstance(pose, dict)
            or not isinstance(pose.get("position"), dict)
            or not (isinstance(pose.get("orientation"), dict))
        ):
            raise ValueError(f"{where}: pose needs 'position' and 'orientation' objects")
        pos, ori = pose["position"], pose["orientation"]
        keys.append(_frame_number(name, source))
        xyz.append((_number(pos, "x", where + " position"), _number(pos, "y", where + " position")))
        q = [_number(ori, f, where + " orientation") for f in ("x", "y", "z", "w")]
        norm = math.sqrt(sum(v * v for v in q))
        if norm < 1e-9:
            raise ValueError(f"{where}: orientation quaternion has zero norm")
        quat.append([v / norm for v in q])
    yaw = yaw_from_quaternion(np.array(quat, dtype=np.float64).reshape(-1, 4))
    return {k: (x, y, float(a)) for k, (x, y), a in zip(keys, xyz, np.atleast_1d(yaw), strict=True)}


def _timestamps(path: Path, frames: np.ndarray, fps: float) -> tuple[np.ndarray, bool]:
    if not path.is_file():
        return frames / fps, False
    data = _load_json(path, "timestamps")
    if not isinstance(data, dict) or not isinstance(data.get("data"), list):
        raise ValueError(f"{path}: expected {{'data': [{{'pointclouds': [...]}}, ...]}}")
    entries = data["data"]
    out = np.empty(frames.size)
    for i, f in enumerate(frames.tolist()):
        if f >= len(entries):
            raise ValueError(f"{path}: no timestamp for frame {f} (the file has {len(entries)})")
        e = entries[f]
        clouds = e.get("pointclouds") if isinstance(e, dict) else None
        if not clouds or not isinstance(clouds[0], dict):
            raise ValueError(f"{path}: frame {f}: missing 'pointclouds' entry")
        out[i] = _number(clouds[0], "timestamp", f"{path}: frame {f} pointclouds[0]")
    back = np.flatnonzero(np.diff(out) <= 0)
    if back.size:
        i = int(back[0])
        raise ValueError(
            f"{path}: timestamps must increase: frame {frames[i + 1]} ({out[i + 1]!r} s) does not "
            f"follow frame {frames[i]} ({out[i]!r} s)"
        )
    return out, True


def load_jrdb(
    root: PathLike,
    sequence: str,
    *,
    odometry: PathLike | Mapping[str, Any] | None = None,
    max_distance: float | None = None,
    categories: Iterable[str] = ("pedestrian",),
    include_robot: bool = False,
    anchor: str | None = None,
    fps: float = 15.0,
) -> Scene:
    """A JRDB sequence in the odometry (world) frame.

    Reads ``<root>/labels/labels_3d/<sequence>.json`` (3-D boxes in the robot frame),
    the robot's odometry (``<root>/odometry/<sequence>.json`` when ``odometry`` is None, else
    that path or the already-parsed ``{"odometry": {...}}`` mapping) and, when present,
    ``<root>/timestamps/<sequence>/frames_pc.json`` (otherwise ``frame / fps``).
    World position of a box = R(yaw) (cx, cy) + (x, y) of the robot's pose at that frame.

    Args:
        max_distance: keep only boxes with ``attributes.distance`` (metres from the robot;
            ``hypot(cx, cy)`` if the attribute is absent) at most this.
        categories: label categories kept (``label_id`` is ``"<category>:<n>"``).
        include_robot: add the robot itself as a column with id "robot", kind "robot".
        anchor: None / "odometry" keeps the odometry frame; "first" re-anchors the world at the
            robot's first pose (robot starts at the origin facing +x).
        fps: nominal frame rate (JRDB's lidar: 15 Hz).

    Rows are every frame from the first to the last labelled one. Labels of frames without an
    odometry entry cannot be placed in the world: they are skipped (counted in
    ``meta["skipped_frames_without_odometry"]`` / ``meta["skipped_boxes_without_odometry"]``,
    with a warning) and such rows are NaN. Boxes of other categories and those beyond
    ``max_distance`` are counted in ``meta`` too. Ids are the full ``label_id`` strings,
    columns in natural id order ("pedestrian:9" before "pedestrian:10").
    """
    root_p = Path(root)
    rate = _check_fps(fps)
    if anchor not in (None, "odometry", "first"):
        raise ValueError(f"anchor must be None, 'odometry' or 'first', got {anchor!r}")
    if max_distance is not None:
        max_d = float(max_distance)
        if not (math.isfinite(max_d) and max_d > 0):
            raise ValueError(
                f"max_distance must be a finite number > 0 (metres), got {max_distance!r}"
            )
    cats = {categories} if isinstance(categories, str) else set(categories)
    labels_path = root_p / "labels" / "labels_3d" / f"{sequence}.json"
    labels = _load_json(labels_path, "labels")
    if not isinstance(labels, dict) or not isinstance(labels.get("labels"), dict):
        raise ValueError(f"{labels_path}: expected {{'labels': {{'000000.pcd': [box, ...]}}}}")
    if isinstance(odometry, Mapping):
        odo_src = Path("<odometry mapping>")
        odo_data: Any = odometry
    else:
        odo_src = (
            Path(odometry) if odometry is not None else root_p / "odometry" / f"{sequence}.json"
        )
        odo_data = _load_json(odo_src, "odometry")
    poses = _odometry_poses(odo_data, odo_src)

    frame_boxes = sorted(
        ((_frame_number(k, labels_path), k, v) for k, v in labels["labels"].items()),
        key=lambda r: r[0],
    )
    if not frame_boxes:
        raise ValueError(f"{labels_path}: no labelled frames")
    f_first, f_last = frame_boxes[0][0], frame_boxes[-1][0]
    frames = np.arange(f_first, f_last + 1)
    t = frames.size
    order: dict[str, int] = {}
    rows: list[int] = []
    cols: list[int] = []
    local: list[tuple[float, float]] = []
    seen_in_frame: set[str] = set()
    no_odo_frames = no_odo_boxes = other_cat = too_far = 0
    for f, key, boxes in frame_boxes:
        where = f"{labels_path}: frame {key!r}"
        if not isinstance(boxes, list):
            raise ValueError(f"{where}: expected a list of boxes")
        if f not in poses:
            if boxes:
                no_odo_frames += 1
                no_odo_boxes += len(boxes)
            continue
        seen_in_frame.clear()
        for b, box in enumerate(boxes):
            bw = f"{where} box #{b}"
            if not isinstance(box, dict):
                raise ValueError(f"{bw}: expected an object")
            lid = box.get("label_id")
            if not isinstance(lid, str) or not lid:
                raise ValueError(f"{bw}: missing or non-string field 'label_id'")
            if lid.split(":", 1)[0] not in cats:
                other_cat += 1
                continue
            geom = box.get("box")
            if not isinstance(geom, dict):
                raise ValueError(f"{bw} ({lid}): missing field 'box'")
            cx, cy = (
                _number(geom, "cx", f"{bw} ({lid}) box"),
                _number(geom, "cy", f"{bw} ({lid}) box"),
            )
            if max_distance is not None:
                attrs = box.get("attributes")
                if isinstance(attrs, dict) and "distance" in attrs:
                    dist = _number(attrs, "distance", f"{bw} ({lid}) attributes")
                else:
                    dist = math.hypot(cx, cy)
                if dist > max_d:
                    too_far += 1
                    continue
            if lid in seen_in_frame:
                raise ValueError(f"{bw}: label_id {lid!r} appears twice in this frame")
            seen_in_frame.add(lid)
            if lid not in order:
                order[lid] = len(order)
            rows.append(f - f_first)
            cols.append(order[lid])
            local.append((cx, cy))
    n = len(order)
    final = _sorted_columns(order)
    remap = np.array([final[k] for k in order], dtype=np.int64)
    order = final
    pose_arr = np.full((t, 3), np.nan)
    for i, f in enumerate(frames.tolist()):
        if f in poses:
            pose_arr[i] = poses[f]
    pts = np.full((t, n, 2), np.nan)
    if rows:
        pts[np.array(rows), remap[np.array(cols)]] = np.array(local)
    world = to_world(pts, pose_arr)
    ids = list(order)
    kinds = ["person"] * n
    if include_robot:
        robot = pose_arr[:, None, :2].copy()
        if "robot" in order:
            raise ValueError(f"{labels_path}: a label is called 'robot', clashing with the robot")
        world = np.concatenate([world, robot], axis=1)
        ids.append("robot")
        kinds.append("robot")
    if anchor == "first":
        valid = np.flatnonzero(~np.isnan(pose_arr[:, 0]))
        if valid.size == 0:
            raise ValueError(f"{odo_src}: no odometry for any labelled frame; cannot anchor")
        world = to_local(world, np.repeat(pose_arr[valid[0]][None], t, axis=0))
    timestamps, have_ts = _timestamps(
        root_p / "timestamps" / sequence / "frames_pc.json", frames, rate
    )
    meta: dict[str, Any] = {
        "first_frame": int(f_first),
        "anchor": anchor or "odometry",
        "skipped_frames_without_odometry": no_odo_frames,
        "skipped_boxes_without_odometry": no_odo_boxes,
        "filtered_other_categories": other_cat,
        "filtered_max_distance": too_far,
        "timestamps_from_file": have_ts,
    }
    if no_odo_frames:
        warnings.warn(
            f"{labels_path}: skipped {no_odo_boxes} boxes in {no_odo_frames} frames that have no "
            f"odometry entry in {odo_src} (those rows are NaN)",
            stacklevel=2,
        )
    return Scene(
        tracks=world,
        ids=np.array(ids, dtype=str),
        kinds=np.array(kinds, dtype=str),
        fps=rate,
        timestamps=timestamps,
        name=sequence,
        source=str(root_p),
        meta=meta,
    )
