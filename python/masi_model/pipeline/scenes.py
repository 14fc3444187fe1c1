"""Scene loading: the one dispatcher from a source (a config's ``scene.source`` or a file's
suffix) to the ``masi_fast`` loader, and the scenes of a config by role."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import masi_fast

from ..config import RunConfig, SceneTable

#: The loader of a scene file, chosen by its suffix (``masi encode``).
SUFFIXES = {
    ".npz": "npz",
    ".csv": "csv",
    ".ndjson": "trajnet",
    ".jsonl": "trajnet",
    ".txt": "ethucy",
}


def load_source(source: str, path: Path, spec: SceneTable | None = None) -> list[Any]:
    """The scenes of a file or folder ``path`` read as ``source`` (with a config's JRDB
    options in ``spec``); an ETH/UCY folder gives one scene per file."""
    if source == "jrdb":
        if spec is None:
            raise ValueError("a JRDB scene needs its sequence: give the [scene] table")
        scene = masi_fast.load_jrdb(
            path,
            spec.sequence,
            max_distance=spec.max_distance,
            include_robot=bool(spec.include_robot),
        )
        return [scene]
    if source == "ethucy":
        loaded = masi_fast.load_ethucy(path)
        return list(loaded.values()) if isinstance(loaded, dict) else [loaded]
    if source == "npz":
        return [masi_fast.Scene.load(path)]
    if source == "csv":
        return [masi_fast.load_csv(path)]
    if source == "trajnet":
        return [masi_fast.load_trajnet(path)]
    raise ValueError(f"unknown scene source {source!r}")


def load_scene_file(path: str | Path) -> Any:
    """A Scene from a file, the loader chosen by suffix (.npz, .csv, .ndjson, .txt)."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"scene file {p} does not exist")
    source = SUFFIXES.get(p.suffix.lower())
    if source is None:
        raise ValueError(
            f"cannot tell the format of {p}: use .npz (masi scene), .csv (frame,agent_id,x,y), "
            ".ndjson (TrajNet++) or .txt (ETH/UCY)"
        )
    return load_source(source, p)[0]


def load_scenes(spec: SceneTable, where: str = "scene") -> list[Any]:
    """The scenes a ``scene`` / ``test_scene`` table describes: simulated or loaded, with its
    static objects added and resampled to its ``fps``."""
    src = spec.source
    if src == "simulate":
        scenes = [
            masi_fast.simulate_cafe(
                seed=int(spec.seed),
                duration_s=float(spec.duration_s),
                people=int(spec.people),
                warmup_s=float(spec.warmup_s),
                arrivals_until=float(spec.arrivals_until),
            )
        ]
    else:
        scenes = load_source(src, _checked_path(spec, where), spec)
    if spec.objects:
        objects = masi_fast.load_objects(spec.objects)
        scenes = [s.with_objects(objects) for s in scenes]
    if spec.fps:
        scenes = [s.resample(float(spec.fps)) for s in scenes]
    return scenes


def _checked_path(spec: SceneTable, where: str) -> Path:
    """``spec.path``, refused with what to change when it cannot be loaded."""
    src, path = spec.source, spec.path
    if not path:
        raise ValueError(f"{where}.path is required for source {src!r}: set it in the config")
    p = Path(path)
    if not p.exists():
        raise _missing_path(where, src, p)
    if src == "jrdb":
        if not spec.sequence:
            raise ValueError(f"{where}.sequence is required for source 'jrdb'{_jrdb_choices(p)}")
        if not (p / "labels" / "labels_3d" / f"{spec.sequence}.json").is_file():
            raise FileNotFoundError(
                f"{where}.sequence {spec.sequence!r}: JRDB sequence not found under "
                f"{p / 'labels' / 'labels_3d'}{_jrdb_choices(p)}"
            )
    return p


def _missing_path(where: str, src: str, p: Path) -> FileNotFoundError:
    hint = {
        "jrdb": "download JRDB and lay it out as in README.md ('Running the paper's "
        "experiments on JRDB')",
        "ethucy": "point it at an ETH/UCY split folder, e.g. ../shared/data/ethucy/eth",
    }.get(src, "point it at an existing file or folder")
    return FileNotFoundError(
        f"{where}.path {p} does not exist: {hint} (a relative path is relative to the config file)"
    )


def _jrdb_choices(root: Path) -> str:
    """'; sequences there: a, b, ...' for a JRDB root, or a hint when it has none."""
    names = sorted(f.stem for f in (root / "labels" / "labels_3d").glob("*.json"))
    if not names:
        return f" ({root} holds no labels/labels_3d/*.json: is scene.path the JRDB root?)"
    return "; sequences there: " + ", ".join(names)


def scene_roles(cfg: RunConfig) -> dict[str, list[Any]]:
    """Scenes by role: "all" (split by time or at random) or "train"/"val"/"test" (folders),
    plus "shift" for a domain-shift test scene."""
    spec = cfg.scene
    roles: dict[str, list[Any]] = {}
    if cfg.split.how == "folders":
        if not spec.path:
            raise ValueError(
                "split.how = 'folders' needs scene.path (a folder with train/, val/ and test/)"
            )
        base = Path(spec.path)
        if not base.exists():
            raise _missing_path("scene", spec.source, base)
        for role in ("train", "val", "test"):
            sub = dataclasses.replace(spec, path=str(base / role))
            if not Path(sub.path).is_dir():
                raise FileNotFoundError(
                    f"split.how = 'folders' needs {sub.path}/ (train/, val/ and test/ under "
                    "scene.path)"
                )
            roles[role] = load_scenes(sub)
    else:
        roles["all"] = load_scenes(spec)
    if cfg.test_scene:
        roles["shift"] = load_scenes(cfg.test_scene, "test_scene")
    return roles


def first_scene(roles: dict[str, list[Any]]) -> Any:
    """The first scene of the first role that has one (its fps is the run's)."""
    for scenes in roles.values():
        if scenes:
            return scenes[0]
    raise ValueError("no scene was loaded")


def simulate_scene(
    output: str | Path,
    *,
    seed: int,
    duration_s: float,
    people: int,
    warmup_s: float = 0.0,
    arrivals_until: float = 0.6,
) -> Path:
    """Simulate the café and save it as a .npz scene."""
    out = Path(output)
    if out.suffix.lower() != ".npz":
        raise ValueError(f"output {out} must end in .npz")
    scene = masi_fast.simulate_cafe(
        seed=seed,
        duration_s=duration_s,
        people=people,
        warmup_s=warmup_s,
        arrivals_until=arrivals_until,
    )
    scene.save(out)
    print(f"simulated {scene!r} -> {out}")
    return out
