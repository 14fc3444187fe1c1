"""The scene: tracks of people, robots and static key objects in one fixed world frame.

A :class:`Scene` is plain numpy data: ``tracks`` (T, N, 2) float64 metres with NaN where an agent
is absent, one ``ids``/``kinds`` entry per column, per-frame ``timestamps`` (seconds) and the
nominal ``fps``. Static key objects (the café's order point, checkout, ...) are columns of kind
``"object"`` present at every frame and never moving; ``objects`` maps their names (also their
ids) to their positions.

Scenes are saved as ``.npz`` (numpy's zip of arrays, no pickles): lossless for every field.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .arguments import positive
from .atomic import atomic_write
from .scene_file import scene_fields

KINDS = ("person", "robot", "object")
_FORMAT = "masi.scene/1"


#: A time within this fraction of a step of a grid time ``t0 + k / fps`` is at it: clock
#: rounding (epoch seconds put (t - t0) * fps a millionth of a step off, and a frame time
#: f / 15 and the grid time k / 2.5 of the same instant can differ in their last bit).
GRID_TOL = 1e-4
#: Steps a scene's time grid may have (12.9 days at 15 Hz): a resampled one, and a loaded
#: one (the loaders' grid runs from the first frame to the last, so one wrong frame number
#: in a tiny file would ask for gigabytes).
MAX_GRID_FRAMES = 2**24


def last_step(t0: float, t: float, fps: float) -> int:
    """The last step k >= 0 of the grid ``t0 + k / fps`` at or before ``t`` (within
    ``GRID_TOL`` of a step; grid times computed as :meth:`Scene.resample` and the stream's
    history compute them)."""
    tol = GRID_TOL / fps
    k = max(0, int(math.floor((t - t0) * fps)))
    # the floor may land a rounding step short; a few steps at most (where t is so far from
    # t0 that a step no longer changes t0 + k / fps, a while loop never ended)
    for _ in range(4):
        if t0 + (k + 1) / fps > t + tol:
            break
        k += 1
    return k


def _str_array(values: Any, name: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional (one entry per column), got {arr.shape}")
    if arr.dtype.kind == "U":
        return arr
    if arr.size == 0:
        return np.array([], dtype=str)
    if arr.dtype.kind == "f":
        raise TypeError(f"{name} must hold str or int ids, got float dtype {arr.dtype}")
    try:  # bytes (e.g. from an HDF5 or npz file) are text: b"a" is "a", not "b'a'"
        return np.array(
            [v.decode() if isinstance(v, bytes) else str(v) for v in arr.tolist()], dtype=str
        )
    except UnicodeDecodeError as e:
        raise ValueError(f"{name} must hold str, int or UTF-8 bytes ids ({e})") from None


def _objects_dict(objects: Any) -> dict[str, tuple[float, float]]:
    if objects is None:
        return {}
    if not isinstance(objects, Mapping):
        raise TypeError(f"objects must be a mapping name -> (x, y), got {type(objects).__name__}")
    out: dict[str, tuple[float, float]] = {}
    for name, pos in objects.items():
        if not isinstance(name, str) or not name:
            raise TypeError(f"objects: names must be non-empty str, got {name!r}")
        xy = np.asarray(pos, dtype=np.float64)
        if xy.shape != (2,) or not np.isfinite(xy).all():
            raise ValueError(f"objects[{name!r}] must be a finite (x, y) pair, got {pos!r}")
        out[name] = (float(xy[0]), float(xy[1]))
    return out


@dataclass(eq=False)
class Scene:
    """Tracks in a fixed world frame, with ids, kinds, timing and static key objects.

    Attributes:
        tracks: (T, N, 2) float64 world positions in metres, NaN where absent.
        ids: (N,) str, the dataset's own id of each column (object columns: the object's name).
        kinds: (N,) str, each "person", "robot" or "object".
        fps: nominal frame rate (frames per second, > 0).
        timestamps: (T,) float64 seconds, strictly increasing; default ``arange(T) / fps``.
        name: short name of the scene (e.g. the sequence).
        source: where it came from (a path or "simulate_cafe(...)").
        objects: name -> (x, y) of the static key objects; each is also a column of kind
            "object" whose position is the same at every frame.
        meta: JSON-serialisable extras (e.g. what a loader skipped, and why).
    """

    tracks: np.ndarray
    ids: np.ndarray
    kinds: np.ndarray
    fps: float
    timestamps: np.ndarray | None = None
    name: str = ""
    source: str = ""
    objects: dict[str, tuple[float, float]] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        tracks = np.asarray(self.tracks)
        if tracks.dtype.kind not in "fiu":
            raise TypeError(f"tracks must be a real float array (T, N, 2), got {tracks.dtype}")
        if tracks.ndim != 3 or tracks.shape[2] != 2:
            raise ValueError(f"tracks must have shape (T, N, 2), got {tracks.shape}")
        tracks = np.array(tracks, dtype=np.float64)  # own copy: inputs are never shared
        if np.isinf(tracks).any():
            raise ValueError("tracks must hold finite coordinates or NaN (absent), found inf")
        half = np.isnan(tracks).any(axis=2) & ~np.isnan(tracks).all(axis=2)
        if half.any():
            f, c = np.argwhere(half)[0]
            raise ValueError(
                f"tracks[{f}, {c}] has one NaN coordinate: a point is absent (both NaN) or not"
            )
        t, n, _ = tracks.shape
        ids = _str_array(self.ids, "ids")
        kinds = _str_array(self.kinds, "kinds")
        if ids.shape != (n,) or kinds.shape != (n,):
            raise ValueError(
                f"ids and kinds must have one entry per column (N = {n}), "
                f"got {ids.shape} and {kinds.shape}"
            )
        if len(set(ids.tolist())) != n:
            seen: set[str] = set()
            dup = next(i for i in ids.tolist() if i in seen or seen.add(i))  # type: ignore[func-returns-value]
            raise ValueError(f"ids must be unique, {dup!r} appears more than once")
        bad = ~np.isin(kinds, KINDS)
        if bad.any():
            raise ValueError(f"kinds must be one of {KINDS}, got {kinds[bad][0]!r}")
        fps = positive(self.fps, "fps")
        if self.timestamps is None:
            ts = np.arange(t, dtype=np.float64) / fps
        else:
            ts = np.array(self.timestamps, dtype=np.float64)
            if ts.shape != (t,):
                raise ValueError(f"timestamps must have shape (T,) = ({t},), got {ts.shape}")
            if not np.isfinite(ts).all():
                raise ValueError("timestamps must be finite seconds")
            if t > 1 and not (np.diff(ts) > 0).all():
                i = int(np.argmax(np.diff(ts) <= 0))
                raise ValueError(
                    f"timestamps must be strictly increasing: frame {i + 1} ({ts[i + 1]!r} s) "
                    f"does not follow frame {i} ({ts[i]!r} s)"
                )
        objects = _objects_dict(self.objects)
        col = {k: j for j, k in enumerate(ids.tolist())}
        for oname, (ox, oy) in objects.items():
            j = col.get(oname)
            if j is None or kinds[j] != "object":
                raise ValueError(f"object {oname!r} has no column of kind 'object' in the scene")
            if t and not (np.all(tracks[:, j, 0] == ox) and np.all(tracks[:, j, 1] == oy)):
                raise ValueError(f"object column {oname!r} must sit at ({ox}, {oy}) at every frame")
        n_obj_cols = int((kinds == "object").sum())
        if n_obj_cols != len(objects):
            extra = [i for i, k in zip(ids.tolist(), kinds.tolist(), strict=True) if k == "object"]
            extra = [i for i in extra if i not in objects]
            raise ValueError(f"columns of kind 'object' missing from objects: {extra}")
        try:
            text = json.dumps(self.meta)
        except (TypeError, ValueError) as err:
            raise TypeError(f"meta must be JSON-serialisable: {err}") from None
        if json.loads(text) != self.meta:  # what save writes must load back the same
            raise TypeError(
                "meta must be JSON's own types (str keys, lists rather than tuples, finite "
                f"numbers) so that save / load keep it as it is, got {self.meta!r}"
            )
        self.tracks, self.ids, self.kinds, self.fps, self.timestamps = tracks, ids, kinds, fps, ts
        self.objects = objects
        self.name, self.source = str(self.name), str(self.source)
        self.meta = dict(self.meta)

    # -- shape ------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.tracks.shape[0])

    @property
    def n_agents(self) -> int:
        """Number of columns N (people, robots and static objects)."""
        return int(self.tracks.shape[1])

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last frame (0 for fewer than two frames)."""
        return float(self.timestamps[-1] - self.timestamps[0]) if self.n_frames > 1 else 0.0

    @property
    def static(self) -> np.ndarray:
        """Bool (N,): True for static key-object columns (kind "object")."""
        return self.kinds == "object"

    @property
    def present(self) -> np.ndarray:
        """Bool (T, N): where each column has a position."""
        return ~np.isnan(self.tracks[..., 0])

    def _replace(self, **changes: Any) -> Scene:
        fields = {
            "tracks": self.tracks,
            "ids": self.ids,
            "kinds": self.kinds,
            "fps": self.fps,
            "timestamps": self.timestamps,
            "name": self.name,
            "source": self.source,
            "objects": self.objects,
            "meta": self.meta,
        }
        fields.update(changes)
        return Scene(**fields)

    # -- selection --------------------------------------------------------------------------
    def slice(
        self,
        start_s: float | None = None,
        stop_s: float | None = None,
        *,
        start_frame: int | None = None,
        stop_frame: int | None = None,
    ) -> Scene:
        """The frames in a half-open window, by time or by frame index.

        Times are seconds from the scene's first frame (``timestamps - timestamps[0]``): frames
        with ``start_s <= t < stop_s`` are kept. Frames are Python-style indices
        ``[start_frame, stop_frame)`` (negative counts from the end). Give times or frames, not
        both; a missing bound is open. Timestamps are kept as they are (not shifted).
        """
        if (start_s is not None or stop_s is not None) and (
            start_frame is not None or stop_frame is not None
        ):
            raise ValueError("slice: give start_s/stop_s or start_frame/stop_frame, not both")
        if start_frame is not None or stop_frame is not None:
            for nm, v in (("start_frame", start_frame), ("stop_frame", stop_frame)):
                if v is not None and not isinstance(v, (int, np.integer)):
                    raise TypeError(f"{nm} must be an int, got {type(v).__name__}")
            sel = np.arange(self.n_frames)[slice(start_frame, stop_frame)]
        else:
            rel = self.timestamps - (self.timestamps[0] if self.n_frames else 0.0)
            keep = np.ones(self.n_frames, dtype=bool)
            for nm, v in (("start_s", start_s), ("stop_s", stop_s)):
                ok = isinstance(v, numbers.Real) and not isinstance(v, bool)
                if v is not None and not (ok and math.isfinite(v)):
                    raise ValueError(f"{nm} must be a finite number of seconds, got {v!r}")
            if start_s is not None:
                keep &= rel >= start_s - 1e-9
            if stop_s is not None:
                keep &= rel < stop_s - 1e-9
            sel = np.flatnonzero(keep)
        return self._replace(tracks=self.tracks[sel], timestamps=self.timestamps[sel])

    def select(self, columns: Any) -> Scene:
        """The scene restricted to some columns, in the order given.

        ``columns`` is a bool mask of length N, integer column indices, or ids (str). Static
        objects whose column is dropped leave ``objects`` too.
        """
        sel = np.asarray(columns)
        n = self.n_agents
        if sel.dtype == bool:
            if sel.shape != (n,):
                raise ValueError(f"a column mask must have shape ({n},), got {sel.shape}")
            idx = np.flatnonzero(sel)
        elif sel.dtype.kind in "US":
            col = {k: j for j, k in enumerate(self.ids.tolist())}
            missing = [str(c) for c in np.atleast_1d(sel).tolist() if str(c) not in col]
            if missing:
                raise ValueError(f"select: unknown ids {missing[:5]}")
            idx = np.array([col[str(c)] for c in np.atleast_1d(sel).tolist()], dtype=np.int64)
        elif sel.dtype.kind in "iu" or sel.size == 0:
            idx = np.atleast_1d(sel).astype(np.int64)
            if idx.size and (idx.min() < -n or idx.max() >= n):
                raise ValueError(f"select: column index out of range for N = {n}")
            idx = idx % n if n else idx
            if len(set(idx.tolist())) != idx.size:
                raise ValueError("select: a column is selected twice")
        else:
            raise TypeError(f"columns must be a bool mask, int indices or ids, got {sel.dtype}")
        ids = self.ids[idx]
        objects = {k: v for k, v in self.objects.items() if k in set(ids.tolist())}
        return self._replace(
            tracks=self.tracks[:, idx], ids=ids, kinds=self.kinds[idx], objects=objects
        )

    def with_objects(self, objects: Mapping[str, Sequence[float]]) -> Scene:
        """A copy with static key objects appended as columns of kind "object".

        ``objects`` maps a name to (x, y), e.g. the result of :func:`masi_fast.load_objects`.
        A name already used by a column raises ValueError.
        """
        new = _objects_dict(objects)
        clash = [k for k in new if k in set(self.ids.tolist())]
        if clash:
            raise ValueError(f"with_objects: names already used as ids: {clash}")
        cols = np.empty((self.n_frames, len(new), 2))
        for j, xy in enumerate(new.values()):
            cols[:, j] = xy
        return self._replace(
            tracks=np.concatenate([self.tracks, cols], axis=1),
            ids=np.concatenate([self.ids, np.array(list(new), dtype=str)]),
            kinds=np.concatenate([self.kinds, np.array(["object"] * len(new), dtype=str)]),
            objects={**self.objects, **new},
        )

    # -- resampling -------------------------------------------------------------------------
    def resample(self, fps: float, *, max_gap_s: float | None = None) -> Scene:
        """The scene on a regular timeline at ``fps``, by linear interpolation inside tracks.

        New frames are at ``timestamps[0] + k / fps`` up to the last timestamp. A column gets a
        position at a new time only between two of its own samples that are at most
        ``max_gap_s`` apart (default: 1.5 frame intervals of the current ``fps``, i.e. only
        between consecutive frames), or at one of its samples (within ``GRID_TOL`` of a step:
        clock rounding); nothing is extrapolated beyond a track's ends. Static objects stay
        where they are at every frame.
        """
        new_fps = positive(fps, "fps")
        gap = 1.5 / self.fps if max_gap_s is None else float(max_gap_s)
        if not (math.isfinite(gap) and gap >= 0):
            raise ValueError(f"max_gap_s must be a finite number >= 0, got {max_gap_s!r}")
        ts = self.timestamps
        if self.n_frames == 0:
            return self._replace(fps=new_fps)
        count = last_step(ts[0], ts[-1], new_fps) + 1
        if count > MAX_GRID_FRAMES:
            raise ValueError(
                f"resample: {ts[-1] - ts[0]:g} s at {new_fps:g} fps is {count:,} steps, more "
                f"than {MAX_GRID_FRAMES:,} (timestamps in another unit?)"
            )
        new_ts = ts[0] + np.arange(count) / new_fps
        tol = GRID_TOL / new_fps
        out = np.full((count, self.n_agents, 2), np.nan)
        present = self.present
        for j in range(self.n_agents):
            if self.static[j]:
                out[:, j] = self.tracks[0, j]
                continue
            rows = np.flatnonzero(present[:, j])
            if rows.size == 0:
                continue
            tv, xy = ts[rows], self.tracks[rows, j]
            k = np.searchsorted(tv, new_ts + tol, side="right") - 1  # the last sample at or
            inside = k >= 0  # just after the grid time (GRID_TOL)
            exact = inside & (np.abs(tv[np.clip(k, 0, None)] - new_ts) <= tol)
            k1 = np.clip(k + 1, 0, rows.size - 1)
            k0 = np.clip(k, 0, None)
            bracket = inside & (k + 1 < rows.size) & (tv[k1] - tv[k0] <= gap + 1e-12)
            w = np.where(bracket, (new_ts - tv[k0]) / np.where(bracket, tv[k1] - tv[k0], 1.0), 0)
            val = xy[k0] + w[:, None] * (xy[k1] - xy[k0])
            ok = exact | bracket
            out[ok, j] = np.where(exact[ok, None], xy[k0[ok]], val[ok])
        return self._replace(
            tracks=out,
            timestamps=new_ts,
            fps=new_fps,
            meta={**self.meta, "resampled_from": self.fps},
        )

    # -- persistence ------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the scene to ``path`` as an .npz (atomically: temp file, then rename).

        Every field round-trips exactly through :meth:`Scene.load`. Returns the path.
        """
        path = Path(path)
        names = list(self.objects)
        arrays = {
            "format": np.array(_FORMAT),
            "tracks": self.tracks,
            "ids": self.ids,
            "kinds": self.kinds,
            "fps": np.array(self.fps),
            "timestamps": self.timestamps,
            "name": np.array(self.name),
            "source": np.array(self.source),
            "object_names": np.array(names, dtype=str),
            "object_xy": np.array([self.objects[k] for k in names], dtype=np.float64).reshape(
                -1, 2
            ),
            "meta": np.array(json.dumps(self.meta)),
        }
        # atomic: permissions and links kept, folders made, errors naming the path
        atomic_write(path, lambda fh: np.savez(fh, **arrays), binary=True)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scene:
        """Read a scene written by :meth:`save`."""
        path = Path(path)
        try:
            z = np.load(path, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile):  # a bare .npy array
                raise ValueError("an .npy array, not an .npz archive")
            with z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
            raise ValueError(f"{path}: not a readable masi scene (.npz): {err}") from None
        if str(data.get("format", "")) != _FORMAT:
            raise ValueError(f"{path}: not a masi scene file (format {_FORMAT!r} expected)")
        # Scene's own checks name what is wrong; a missing or misshapen entry is named here
        try:
            fields = scene_fields(data)
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{path}: a damaged masi scene file: {err!r}") from None
        return cls(**fields)

    # -- display ----------------------------------------------------------------------------
    def summary(self) -> str:
        """One paragraph: size, timing, kinds and how full the tracks are."""
        counts = {k: int((self.kinds == k).sum()) for k in KINDS}
        dyn = ~self.static
        fill = float(self.present[:, dyn].mean()) if dyn.any() and self.n_frames else 0.0
        lines = [
            f"Scene {self.name!r} from {self.source or '?'}",
            f"  {self.n_frames} frames at {self.fps:g} fps ({self.duration_s:.1f} s), "
            f"{self.n_agents} columns: {counts['person']} people, {counts['robot']} robots, "
            f"{counts['object']} static objects",
            f"  moving agents present in {100 * fill:.1f}% of (frame, agent) cells",
        ]
        if self.objects:
            lines.append("  objects: " + ", ".join(self.objects))
        skipped = {k: v for k, v in self.meta.items() if k.startswith("skipped")}
        if skipped:
            lines.append(f"  skipped on load: {skipped}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"Scene(name={self.name!r}, frames={self.n_frames}, agents={self.n_agents}, "
            f"fps={self.fps:g}, objects={len(self.objects)})"
        )
