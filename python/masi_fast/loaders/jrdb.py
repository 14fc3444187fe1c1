"""JRDB: 3-D boxes in the robot's frame, moved to the world with the robot's odometry."""

from __future__ import annotations

import json
import math
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..arguments import is_finite_number, positive
from ..scene import Scene
from ..transform import to_local, to_world, yaw_from_quaternion
from .records import PathLike, check_fps, grid_frames, sorted_columns


def _load_json(path: Path, what: str) -> Any:
    if not path.is_file():
        raise ValueError(f"{path}: {what} file not found")
    try:
        with path.open("rb") as fh:
            return json.load(fh)
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: malformed JSON ({what}): {err}") from None
    except RecursionError:
        raise ValueError(f"{path}: malformed JSON ({what}): nested too deeply") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot read {what}: {err}") from None


def _frame_number(name: Any, source: Path) -> int:
    stem = str(name).split(".", 1)[0]
    if not stem.isdecimal():  # "²" is a digit to isdigit, not a number to int
        raise ValueError(f"{source}: frame key {name!r} is not of the form '000123.pcd'")
    return int(stem)


def _number(obj: Mapping[str, Any], field: str, where: str) -> float:
    if field not in obj:
        raise ValueError(f"{where}: missing field {field!r}")
    v = obj[field]
    if not isinstance(v, (int, float)) or not is_finite_number(v):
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
    _no_two_keys(zip(keys, data["odometry"], strict=True), source)
    yaw = yaw_from_quaternion(np.array(quat, dtype=np.float64).reshape(-1, 4))
    return {k: (x, y, float(a)) for k, (x, y), a in zip(keys, xyz, np.atleast_1d(yaw), strict=True)}


def _url_frame(entry: Any) -> int | None:
    """The frame an entry's first point cloud names (".../000123.pcd"), if it names one."""
    clouds = entry.get("pointclouds") if isinstance(entry, dict) else None
    first = clouds[0] if isinstance(clouds, list) and clouds else None
    url = first.get("url") if isinstance(first, dict) else None
    m = re.search(r"(\d+)\.pcd$", url) if isinstance(url, str) else None
    return int(m.group(1)) if m else None


def _by_frame(entries: list, path: Path) -> dict[int, Any]:
    """The timestamp entries by frame: the number in each point cloud's ``url``
    (".../000123.pcd") where every entry has one, else the entry's position in the list."""
    frames = [_url_frame(e) for e in entries]
    if not entries or None in frames:
        return dict(enumerate(entries))
    out: dict[int, Any] = {}
    for f, e in zip(frames, entries):
        if f in out:
            raise ValueError(f"{path}: two timestamps for frame {f} (their urls)")
        out[f] = e
    return out


def _timestamps(path: Path, frames: np.ndarray, fps: float) -> tuple[np.ndarray, bool]:
    if not path.is_file():
        return frames / fps, False
    data = _load_json(path, "timestamps")
    if not isinstance(data, dict) or not isinstance(data.get("data"), list):
        raise ValueError(f"{path}: expected {{'data': [{{'pointclouds': [...]}}, ...]}}")
    entries = _by_frame(data["data"], path)
    out = np.empty(frames.size)
    for i, f in enumerate(frames.tolist()):
        if f not in entries:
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
    rate = check_fps(fps)
    if anchor not in (None, "odometry", "first"):
        raise ValueError(f"anchor must be None, 'odometry' or 'first', got {anchor!r}")
    max_d = None if max_distance is None else positive(max_distance, "max_distance", "metres")
    cats = {categories} if isinstance(categories, str) else set(categories)
    labels_path = root_p / "labels" / "labels_3d" / f"{sequence}.json"
    frame_boxes = _labelled_frames(labels_path)
    odo_src, poses = _odometry(root_p, sequence, odometry)
    if not frame_boxes:
        raise ValueError(f"{labels_path}: no labelled frames")
    frames = grid_frames(frame_boxes[0][0], frame_boxes[-1][0], labels_path)
    boxes = _Boxes(labels_path, cats, max_d)
    for f, key, frame in frame_boxes:
        boxes.add_frame(f - int(frames[0]), key, frame, f in poses)
    pose_arr = np.array([poses.get(f, (np.nan,) * 3) for f in frames.tolist()]).reshape(-1, 3)
    world, ids, kinds = boxes.world(pose_arr, include_robot)
    if anchor == "first":
        world = _anchor_first(world, pose_arr, odo_src)
    timestamps, have_ts = _timestamps(
        root_p / "timestamps" / sequence / "frames_pc.json", frames, rate
    )
    meta: dict[str, Any] = {
        "first_frame": int(frames[0]),
        "anchor": anchor or "odometry",
        **boxes.counts(),
        "timestamps_from_file": have_ts,
    }
    if boxes.no_odo_frames:
        warnings.warn(
            f"{labels_path}: skipped {boxes.no_odo_boxes} boxes in {boxes.no_odo_frames} frames "
            f"that have no odometry entry in {odo_src} (those rows are NaN)",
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


def _anchor_first(world: np.ndarray, poses: np.ndarray, odo_src: Path) -> np.ndarray:
    """World tracks re-anchored at the robot's first pose (one pose (x, y, yaw) per row)."""
    valid = np.flatnonzero(~np.isnan(poses[:, 0]))
    if valid.size == 0:
        raise ValueError(f"{odo_src}: no odometry for any labelled frame; cannot anchor")
    return to_local(world, np.repeat(poses[valid[0]][None], len(poses), axis=0))


def _odometry(
    root: Path, sequence: str, odometry: PathLike | Mapping[str, Any] | None
) -> tuple[Path, dict[int, tuple[float, float, float]]]:
    """Where the poses come from, and the pose (x, y, yaw) of every frame that has one."""
    if isinstance(odometry, Mapping):
        return Path("<odometry mapping>"), _odometry_poses(odometry, Path("<odometry mapping>"))
    src = Path(odometry) if odometry is not None else root / "odometry" / f"{sequence}.json"
    return src, _odometry_poses(_load_json(src, "odometry"), src)


def _labelled_frames(labels_path: Path) -> list[tuple[int, str, Any]]:
    """(frame number, frame key, boxes) of every labelled frame, in frame order."""
    labels = _load_json(labels_path, "labels")
    if not isinstance(labels, dict) or not isinstance(labels.get("labels"), dict):
        raise ValueError(f"{labels_path}: expected {{'labels': {{'000000.pcd': [box, ...]}}}}")
    frames = sorted(
        ((_frame_number(k, labels_path), k, v) for k, v in labels["labels"].items()),
        key=lambda r: r[0],
    )
    _no_two_keys(((f, k) for f, k, _ in frames), labels_path)
    return frames


def _no_two_keys(numbered: Any, source: Path) -> None:
    """ValueError when two keys name one frame ("000001.pcd" and "1.pcd"): one of them would
    replace the other's boxes or pose without a word."""
    first: dict[int, str] = {}
    for frame, key in numbered:
        if frame in first:
            raise ValueError(f"{source}: keys {first[frame]!r} and {key!r} both name frame {frame}")
        first[frame] = key


class _Boxes:
    """The kept boxes of a sequence, frame by frame, in the robot's frame; what is left out is
    counted."""

    def __init__(self, labels_path: Path, categories: set[str], max_d: float | None) -> None:
        self.labels_path, self.categories, self.max_d = labels_path, categories, max_d
        self.order: dict[str, int] = {}  # label id -> first-seen column
        self.rows: list[int] = []
        self.cols: list[int] = []
        self.local: list[tuple[float, float]] = []
        self.no_odo_frames = self.no_odo_boxes = self.other_cat = self.too_far = 0

    def add_frame(self, row: int, key: str, boxes: Any, has_pose: bool) -> None:
        where = f"{self.labels_path}: frame {key!r}"
        if not isinstance(boxes, list):
            raise ValueError(f"{where}: expected a list of boxes")
        if not has_pose:
            if boxes:
                self.no_odo_frames += 1
                self.no_odo_boxes += len(boxes)
            return
        seen_in_frame: set[str] = set()
        for b, box in enumerate(boxes):
            kept = self._box(f"{where} box #{b}", box)
            if kept is None:
                continue
            lid, cx, cy = kept
            if lid in seen_in_frame:
                raise ValueError(f"{where} box #{b}: label_id {lid!r} appears twice in this frame")
            seen_in_frame.add(lid)
            if lid not in self.order:
                self.order[lid] = len(self.order)
            self.rows.append(row)
            self.cols.append(self.order[lid])
            self.local.append((cx, cy))

    def _box(self, bw: str, box: Any) -> tuple[str, float, float] | None:
        """(label id, cx, cy) of a box, or None when its category or distance leaves it out."""
        if not isinstance(box, dict):
            raise ValueError(f"{bw}: expected an object")
        lid = box.get("label_id")
        if not isinstance(lid, str) or not lid:
            raise ValueError(f"{bw}: missing or non-string field 'label_id'")
        if lid.split(":", 1)[0] not in self.categories:
            self.other_cat += 1
            return None
        geom = box.get("box")
        if not isinstance(geom, dict):
            raise ValueError(f"{bw} ({lid}): missing field 'box'")
        cx, cy = (
            _number(geom, "cx", f"{bw} ({lid}) box"),
            _number(geom, "cy", f"{bw} ({lid}) box"),
        )
        if self.max_d is not None:
            attrs = box.get("attributes")
            if isinstance(attrs, dict) and "distance" in attrs:
                dist = _number(attrs, "distance", f"{bw} ({lid}) attributes")
            else:
                dist = math.hypot(cx, cy)
            if dist > self.max_d:
                self.too_far += 1
                return None
        return lid, cx, cy

    def world(self, pose_arr: np.ndarray, include_robot: bool) -> tuple[np.ndarray, list, list]:
        """World tracks (T, N, 2) in natural id order, ids and kinds (the robot last)."""
        t, n = pose_arr.shape[0], len(self.order)
        final = sorted_columns(self.order)
        remap = np.array([final[k] for k in self.order], dtype=np.int64)
        pts = np.full((t, n, 2), np.nan)
        if self.rows:
            pts[np.array(self.rows), remap[np.array(self.cols)]] = np.array(self.local)
        world = to_world(pts, pose_arr)
        ids, kinds = list(final), ["person"] * n
        if include_robot:
            if "robot" in final:
                raise ValueError(
                    f"{self.labels_path}: a label is called 'robot', clashing with the robot"
                )
            world = np.concatenate([world, pose_arr[:, None, :2].copy()], axis=1)
            ids.append("robot")
            kinds.append("robot")
        return world, ids, kinds

    def counts(self) -> dict[str, int]:
        """What was left out, for the scene's meta."""
        return {
            "skipped_frames_without_odometry": self.no_odo_frames,
            "skipped_boxes_without_odometry": self.no_odo_boxes,
            "filtered_other_categories": self.other_cat,
            "filtered_max_distance": self.too_far,
        }
