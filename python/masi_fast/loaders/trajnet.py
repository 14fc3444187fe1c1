"""TrajNet++ ``.ndjson`` files: scene and track records."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

from ..arguments import is_finite_number
from ..scene import Scene
from .records import PathLike, assemble, check_fps, id_str, read_text


def load_trajnet(
    path: PathLike, *, fps: float | None = None, frame_step: int | None = None
) -> Scene:
    """A TrajNet++ ``.ndjson`` file: ``{"scene": {...}}`` and ``{"track": {"f","p","x","y"}}``.

    All tracks of the file form one Scene (columns = pedestrian ids ``p`` in natural id order,
    rows = the frame grid). ``fps`` defaults to the scenes' ``fps`` field (they must agree), or
    2.5 when absent. ``frame_step``: the frame-number increment of one step (default: the gcd
    of the frame differences, which reads a file whose frames all lie further apart than one
    step, e.g. 0 and 20 of a 10-frame step, as a faster clock: give it then; TrajNet++'s
    ETH/UCY files step by 10). The scene records are kept in ``meta["trajnet_scenes"]`` (id,
    p, s, e).
    Lines of another record type are counted in ``meta["skipped_records"]`` with a warning.
    """
    p = Path(path)
    text = read_text(p)
    records: dict[str, list] = {"frames": [], "ids": [], "xy": [], "lines": []}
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
        except RecursionError:
            raise ValueError(f"{p}:{ln}: malformed JSON: nested too deeply") from None
        if not isinstance(rec, dict):
            raise ValueError(f"{p}:{ln}: expected a JSON object, got {type(rec).__name__}")
        if "track" in rec:
            _track(f"{p}:{ln}", rec["track"], ln, records)
        elif "scene" in rec:
            scenes.append(_scene(f"{p}:{ln}", rec["scene"], scene_fps))
        else:
            skipped += 1
    if len(scene_fps) > 1:
        raise ValueError(f"{p}: scenes disagree on fps: {sorted(scene_fps)}")
    if fps is not None:
        rate = check_fps(fps)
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
    return assemble(
        **records, source=str(p), fps=rate, frame_step=frame_step, name=p.stem, meta=meta
    )


def _track(where: str, tr: Any, ln: int, records: dict[str, list]) -> None:
    """Append one track record (frame, pedestrian, x, y) to ``records``."""
    if not isinstance(tr, dict):
        raise ValueError(f"{where}: 'track' must be an object")
    for f in ("f", "p", "x", "y"):
        if f not in tr:
            raise ValueError(f"{where}: track lacks the field {f!r}")
    fr = tr["f"]
    if not isinstance(fr, (int, float)) or not is_finite_number(fr) or not float(fr).is_integer():
        raise ValueError(f"{where}: track field 'f' must be a whole frame number")
    vals = []
    for f in ("x", "y"):
        v = tr[f]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{where}: track field {f!r} must be a number, got {v!r}")
        if isinstance(v, int) and not is_finite_number(v):
            raise ValueError(f"{where}: track field {f!r} is too large for a number (metres)")
        vals.append(float(v))
    pid = tr["p"]
    if isinstance(pid, bool) or not isinstance(pid, (int, float, str)):
        # null was the agent "None", one with a "None" string id; a list or object is no id
        raise ValueError(f"{where}: track field 'p' must be a number or a string, got {pid!r}")
    if isinstance(pid, float) and not math.isfinite(pid):
        raise ValueError(f"{where}: track field 'p' must be finite, got {pid!r}")
    records["frames"].append(int(fr))
    records["ids"].append(id_str(pid))
    records["xy"].append((vals[0], vals[1]))
    records["lines"].append(ln)


def _scene(where: str, sc: Any, scene_fps: set[float]) -> dict[str, Any]:
    """The (id, p, s, e) of a scene record; its fps, when given, is added to ``scene_fps``."""
    if not isinstance(sc, dict):
        raise ValueError(f"{where}: 'scene' must be an object")
    missing = [f for f in ("id", "p", "s", "e") if f not in sc]
    if missing:
        raise ValueError(f"{where}: scene lacks the fields {missing}")
    if "fps" in sc:
        scene_fps.add(check_fps(sc["fps"], f"{where}: scene field 'fps'"))
    return {k: sc[k] for k in ("id", "p", "s", "e")}
