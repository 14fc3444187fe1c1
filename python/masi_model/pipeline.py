"""The experiment pipeline behind ``masi``: preprocess -> train -> evaluate -> report.

A run directory holds everything a step needs from the one before it, so each step can be rerun
alone and an interrupted run resumes:

    config.toml               the resolved config (every option, defaults included)
    scenes/<role>_<i>.npz     the scenes used (simulated or loaded), losslessly
    preprocess.json           sample counts per experiment
    train/<experiment>/       checkpoints, per-epoch metrics, config and data.json (the data
                              settings it was trained on) of each trained model
    metrics.json, metrics.csv the results (written by evaluate)
    report.md, plots/*.png    the report (written by report)
"""

from __future__ import annotations

import copy
import math
import re
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import masi_fast

from . import config as cfgmod
from .frameworks import get_framework
from .io import write_json, write_text

# What training and evaluation read off a dataset; copied onto ConcatDataset / Subset wrappers.
_DS_ATTRS = ("n_members", "history", "future", "framework", "n_series", "n_classes", "radius")


# --- config ---------------------------------------------------------------------------------
def demo_config(*, quick: bool = False, seed: int = 0, overrides: str | None = None) -> dict:
    """The settings of ``masi demo`` (small budgets; ``quick``: seconds), plus TOML overrides."""
    demo: dict[str, Any] = {
        "name": "masi demo: simulated café",
        "seed": seed,
        "scene": {"source": "simulate", "duration_s": 180.0, "people": 40, "seed": seed},
        "samples": {
            "radii": [1.2, 3.7],
            "horizons_s": [3.2, 4.8],
            "max_members": 8,
            "stride": 5,
        },
        "train": {
            "epochs": 3,
            "batch_size": 64,
            "hidden": 64,
            "embedding_dim": 16,
            "max_batches_per_epoch": 40,
            "max_val_samples": 1000,
        },
        "evaluate": {"batch_size": 128, "max_samples": 2000},
    }
    if quick:
        demo["scene"].update(duration_s=60.0, people=12)
        demo["samples"].update(radii=[1.2, 3.7], horizons_s=[3.2], max_members=4, stride=10)
        demo["train"].update(
            epochs=1,
            batch_size=16,
            hidden=16,
            embedding_dim=8,
            max_batches_per_epoch=3,
            max_val_samples=64,
        )
        demo["evaluate"].update(batch_size=64, max_samples=128)
    cfg = cfgmod.resolve(demo)
    if overrides:
        user = cfgmod.read(overrides)
        cfg = cfgmod.resolve(_deep_update(cfg, user))
        cfgmod.with_absolute_paths(cfg, Path(overrides).parent)
    return cfg


def _deep_update(base: dict, update: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and out[key]:
            out[key] = _deep_update(out[key], value)
        else:
            out[key] = value
    return out


def saved_config(out: Path) -> dict:
    """The config saved in a run directory by an earlier step."""
    path = Path(out) / "config.toml"
    if not path.is_file():
        raise FileNotFoundError(
            f"{out} has no config.toml: start with 'masi preprocess --config FILE --out {out}' "
            "or pass --config"
        )
    return cfgmod.load(path)


def _save_config(cfg: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.toml", cfgmod.dumps_toml(cfg))


# --- scenes ---------------------------------------------------------------------------------
def _load_scenes(spec: dict, where: str = "scene") -> list[Any]:
    src = spec["source"]
    path = spec.get("path")
    if src == "simulate":
        scenes = [
            masi_fast.simulate_cafe(
                seed=int(spec["seed"]),
                duration_s=float(spec["duration_s"]),
                people=int(spec["people"]),
            )
        ]
    else:
        if not path:
            raise ValueError(f"{where}.path is required for source {src!r}: set it in the config")
        p = Path(path)
        if not p.exists():
            raise _missing_path(where, src, p)
        if src == "jrdb":
            if not spec.get("sequence"):
                raise ValueError(
                    f"{where}.sequence is required for source 'jrdb'{_jrdb_choices(p)}"
                )
            if not (p / "labels" / "labels_3d" / f"{spec['sequence']}.json").is_file():
                raise FileNotFoundError(
                    f"{where}.sequence {spec['sequence']!r}: JRDB sequence not found under "
                    f"{p / 'labels' / 'labels_3d'}{_jrdb_choices(p)}"
                )
            scenes = [
                masi_fast.load_jrdb(
                    p,
                    spec["sequence"],
                    max_distance=spec.get("max_distance"),
                    include_robot=bool(spec.get("include_robot")),
                )
            ]
        elif src == "ethucy":
            loaded = masi_fast.load_ethucy(p)
            scenes = (
                list(loaded.values())
                if isinstance(loaded, dict)
                else (list(loaded) if isinstance(loaded, (list, tuple)) else [loaded])
            )
        elif src == "npz":
            scenes = [masi_fast.Scene.load(p)]
        elif src == "csv":
            scenes = [masi_fast.load_csv(p)]
        else:
            scenes = [masi_fast.load_trajnet(p)]
    if spec.get("objects"):
        objects = masi_fast.load_objects(spec["objects"])
        scenes = [s.with_objects(objects) for s in scenes]
    if spec.get("fps"):
        scenes = [s.resample(float(spec["fps"])) for s in scenes]
    return scenes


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


def _scene_roles(cfg: dict) -> dict[str, list[Any]]:
    """Scenes by role: "all" (split by time or at random) or "train"/"val"/"test" (folders),
    plus "shift" for a domain-shift test scene."""
    spec = cfg["scene"]
    roles: dict[str, list[Any]] = {}
    if cfg["split"]["how"] == "folders":
        if not spec["path"]:
            raise ValueError(
                "split.how = 'folders' needs scene.path (a folder with train/, val/ and test/)"
            )
        base = Path(spec["path"])
        if not base.exists():
            raise _missing_path("scene", spec["source"], base)
        for role in ("train", "val", "test"):
            sub = dict(spec, path=str(base / role))
            if not Path(sub["path"]).is_dir():
                raise FileNotFoundError(
                    f"split.how = 'folders' needs {sub['path']}/ (train/, val/ and test/ under "
                    "scene.path)"
                )
            roles[role] = _load_scenes(sub)
    else:
        roles["all"] = _load_scenes(spec)
    if cfg["test_scene"]:
        roles["shift"] = _load_scenes(cfg["test_scene"], "test_scene")
    return roles


def _scenes_dir(out: Path) -> Path:
    return out / "scenes"


def _cached_roles(cfg: dict, out: Path) -> dict[str, list[Any]]:
    """The scenes preprocess saved (so every step sees the same data)."""
    import json

    folder = _scenes_dir(out)
    done = out / "preprocess.json"
    if not done.is_file():
        raise FileNotFoundError(
            f"{out} has not been preprocessed: run 'masi preprocess --config FILE --out {out}'"
        )
    made_with = json.loads(done.read_text()).get("scenes_hash")
    if made_with is not None and made_with != _scenes_hash(cfg):
        raise cfgmod.ConfigError(
            f"the scenes in {folder} were made with other scene/test_scene/split.how settings "
            f"than this config: rerun 'masi preprocess --config FILE --out {out}' (or use a new "
            "--out)"
        )
    roles: dict[str, list[Any]] = {}
    for path in sorted(folder.glob("*.npz")):
        role, _, idx = path.stem.rpartition("_")
        roles.setdefault(role, []).append((int(idx), masi_fast.Scene.load(path)))
    return {r: [s for _, s in sorted(v, key=lambda x: x[0])] for r, v in roles.items()}


# --- experiments ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    """One trained model: a framework at a radius and horizon."""

    framework: str
    radius: float
    horizon_s: float

    @property
    def key(self) -> str:
        return f"{get_framework(self.framework).key}_R{self.radius:g}_T{self.horizon_s:g}"


def experiments(cfg: dict) -> list[Experiment]:
    """Every (framework, radius, horizon) the config asks for."""
    return [
        Experiment(fw, float(r), float(h))
        for r in cfg["samples"]["radii"]
        for h in cfg["samples"]["horizons_s"]
        for fw in cfg["train"]["frameworks"]
    ]


def _history(cfg: dict, framework: str) -> int:
    s = cfg["samples"]
    return int(s["history_ts"] if framework == "ts" else s["history_qtc"])


def _steps(seconds: float, fps: float) -> int:
    return max(1, int(round(seconds * fps)))


def _n_members(
    cfg: dict, roles: dict[str, list[Any]], radius: float, history: int, future: int
) -> int:
    fixed = int(cfg["samples"]["max_members"])
    if fixed > 0:
        return fixed
    largest = 1
    for scenes in roles.values():
        for sc in scenes:
            smp = _samples(cfg, sc, radius, history, future, None)
            if smp is not None:
                largest = max(largest, smp.n_members)
    return largest


def _samples(
    cfg: dict, scene: Any, radius: float, history: int, future: int, n_members: int | None
) -> Any:
    if scene.tracks.shape[0] < history + future:
        warnings.warn(
            f"scene {scene.name!r} ({scene.tracks.shape[0]} steps) is shorter than a window of "
            f"{history + future} steps: skipped",
            stacklevel=2,
        )
        return None
    return masi_fast.build_samples(
        scene.tracks,
        radius,
        history,
        future,
        stride=int(cfg["samples"]["stride"]),
        max_members=n_members,
        membership=cfg["samples"]["membership"],
        static=np.asarray(scene.static, dtype=bool),
    )


def datasets(cfg: dict, roles: dict[str, list[Any]], exp: Experiment) -> dict[str, Any]:
    """Train/val/test (and shift) datasets of one experiment."""
    from torch.utils.data import ConcatDataset

    from .data import ClusterDataset, split_rows

    fps = float(_first_scene(roles).fps)
    history, future = _history(cfg, exp.framework), _steps(exp.horizon_s, fps)
    n_members = _n_members(cfg, roles, exp.radius, history, future)
    kind = get_framework(exp.framework).key
    parts: dict[str, list[Any]] = {"train": [], "val": [], "test": [], "shift": []}
    for role, scenes in roles.items():
        for sc in scenes:
            if abs(float(sc.fps) - fps) > 1e-9:
                raise ValueError(
                    f"scene {sc.name!r} runs at {sc.fps} fps, the first at {fps}: set scene.fps "
                    "to resample them to one rate"
                )
            smp = _samples(cfg, sc, exp.radius, history, future, n_members)
            if smp is None or len(smp) == 0:
                continue
            if role == "all":
                rows = split_rows(
                    smp,
                    cfg["split"]["how"],
                    tuple(cfg["split"]["fractions"]),
                    seed=int(cfg["seed"]),
                    n_steps=sc.tracks.shape[0],
                )
                for name, r in zip(("train", "val", "test"), rows):
                    if len(r):
                        parts[name].append(ClusterDataset(sc.tracks, smp, kind, rows=r))
            else:
                parts[role].append(ClusterDataset(sc.tracks, smp, kind))
    out: dict[str, Any] = {}
    for name, dss in parts.items():
        if not dss:
            continue
        ds = dss[0] if len(dss) == 1 else ConcatDataset(dss)
        for attr in _DS_ATTRS:
            if not hasattr(ds, attr):
                setattr(ds, attr, getattr(dss[0], attr))
        out[name] = ds
    longest = max(sc.tracks.shape[0] for scenes in roles.values() for sc in scenes)
    for name in ("train", "test"):
        if name in out:
            continue
        window = f"T_h = {history} + T_f = {future} steps at {fps:g} fps, R = {exp.radius:g} m"
        if longest < history + future:
            todo = (
                f"every scene is shorter than a window ({longest} < {history + future} steps): "
                "lower samples.horizons_s or samples.history_qtc/history_ts, or use a longer "
                "scene"
            )
        elif cfg["split"]["how"] == "folders":
            todo = f"the {name}/ scenes give no window: check the scenes in scene.path/{name}/"
        else:
            todo = (
                f"the {name} part of split.fractions = {cfg['split']['fractions']} holds no "
                "whole window: raise its fraction, use a longer scene, or lower "
                "samples.horizons_s / samples.stride"
            )
        raise ValueError(f"experiment {exp.key}: no {name} samples ({window}): {todo}")
    return out


def _first_scene(roles: dict[str, list[Any]]) -> Any:
    for scenes in roles.values():
        if scenes:
            return scenes[0]
    raise ValueError("no scene was loaded")


# --- steps ----------------------------------------------------------------------------------
def _scenes_hash(cfg: dict) -> str:
    """Hash of the settings the saved scenes depend on."""
    return _config_hash(
        {"scene": cfg["scene"], "test_scene": cfg["test_scene"], "how": cfg["split"]["how"]}
    )


def _config_hash(cfg: dict) -> str:
    import hashlib
    import json

    return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:16]


def preprocess(cfg: dict, out: Path) -> dict:
    """Load or simulate the scenes, save them, count samples per experiment.

    Skipped when the run directory was already preprocessed with the same config.
    """
    import json

    out = Path(out)
    done = out / "preprocess.json"
    if done.is_file():
        summary = json.loads(done.read_text())
        if summary.get("config_hash") == _config_hash(cfg):
            print(f"  preprocess: up to date ({done})")
            return summary
    _save_config(cfg, out)
    t0 = time.perf_counter()
    roles = _scene_roles(cfg)
    folder = _scenes_dir(out)
    folder.mkdir(parents=True, exist_ok=True)
    # Marker first: an interrupted rewrite of scenes/ never looks preprocessed.
    done.unlink(missing_ok=True)
    for old in folder.glob("*.npz"):
        old.unlink()
    for role, scenes in roles.items():
        for i, sc in enumerate(scenes):
            sc.save(folder / f"{role}_{i}.npz")
    fps = float(_first_scene(roles).fps)
    counts = []
    for exp in experiments(cfg):
        history, future = _history(cfg, exp.framework), _steps(exp.horizon_s, fps)
        n_members = _n_members(cfg, roles, exp.radius, history, future)
        total = 0
        for scenes in roles.values():
            for sc in scenes:
                smp = _samples(cfg, sc, exp.radius, history, future, n_members)
                total += 0 if smp is None else len(smp)
        counts.append(
            {
                "experiment": exp.key,
                "framework": exp.framework,
                "radius_m": exp.radius,
                "horizon_s": exp.horizon_s,
                "history": history,
                "future": future,
                "n_members": n_members,
                "samples": total,
            }
        )
    for exp, c in zip(experiments(cfg), counts):
        if c["samples"] == 0:
            datasets(cfg, roles, exp)  # raises the message that says what to change
    summary = {
        "scenes": {r: [_scene_summary(s) for s in v] for r, v in roles.items()},
        "fps": fps,
        "experiments": counts,
        "seconds": time.perf_counter() - t0,
        "config_hash": _config_hash(cfg),
        "scenes_hash": _scenes_hash(cfg),
    }
    write_json(out / "preprocess.json", summary)
    for c in counts:
        print(
            f"  {c['experiment']:>18}: {c['samples']:7d} samples (T_h {c['history']}, "
            f"T_f {c['future']}, n* {c['n_members']})"
        )
    return summary


def _scene_summary(scene: Any) -> dict:
    return {
        "name": scene.name,
        "frames": int(scene.tracks.shape[0]),
        "agents": int(scene.tracks.shape[1]),
        "fps": float(scene.fps),
        "objects": int(np.sum(np.asarray(scene.static, dtype=bool))),
    }


def _train_config(cfg: dict, exp: Experiment, ds: dict[str, Any]) -> Any:
    from .train import TrainConfig

    t = cfg["train"]
    changes: dict[str, Any] = {
        "history": int(ds["train"].history),
        "future": int(ds["train"].future),
        "hidden": int(t["hidden"]),
        "embedding_dim": int(t["embedding_dim"]),
        "lr": float(t["lr"]),
        "seed": int(cfg["seed"]),
        "device": t["device"],
        "mask_fake": bool(t["mask_fake"]),
        "teacher_forcing": float(t["teacher_forcing"]),
    }
    # 0 in the config means "the paper's value" (epochs, batch) or "off" (budgets, patience).
    for key in ("epochs", "batch_size"):
        if int(t[key]) > 0:
            changes[key] = int(t[key])
    if int(t["patience"]) > 0:
        changes["patience"] = int(t["patience"])
    if int(t["max_batches_per_epoch"]) > 0:
        changes["max_batches_per_epoch"] = int(t["max_batches_per_epoch"])
    return TrainConfig.paper(exp.framework, **changes)


def train(cfg: dict, out: Path) -> dict[str, Any]:
    """Train every experiment; a finished one is skipped, an interrupted one resumes."""
    from .train import fit

    out = Path(out)
    _check_device(cfg)
    roles = _cached_roles(cfg, out)
    exps = experiments(cfg)
    for exp in exps:  # refuse before the saved config is replaced
        _check_training_data(cfg, out / "train" / exp.key, out, record=False)
    _save_config(cfg, out)
    results = {}
    for i, exp in enumerate(exps, 1):
        print(
            f"[{i}/{len(exps)}] training {exp.framework} "
            f"(R = {exp.radius:g} m, T_f = {exp.horizon_s:g} s)"
        )
        ds = datasets(cfg, roles, exp)
        tcfg = _train_config(cfg, exp, ds)
        val = ds.get("val")
        if val is not None:
            # A fixed subset keeps validation from costing as much as the epoch itself.
            val = _limit(val, int(cfg["train"]["max_val_samples"]), int(cfg["seed"]))
        folder = out / "train" / exp.key
        _check_training_data(cfg, folder, out)
        try:
            results[exp.key] = fit(tcfg, ds["train"], val, folder, resume=True)
        except ValueError as exc:
            which = re.search(r"different config \((.*) differ\)", str(exc))
            if which is None:
                raise
            raise cfgmod.ConfigError(
                f"{folder} holds a training with other train settings ({which.group(1)} "
                f"differ): to keep it use a new --out, to retrain delete {folder}"
            ) from None
    return results


def _data_hash(cfg: dict) -> str:
    """Hash of the settings that decide a model's training data (not its budget)."""
    return _config_hash(
        {
            "scenes": _scenes_hash(cfg),
            "samples": cfg["samples"],
            "split": cfg["split"],
            "seed": cfg["seed"],
            "max_val_samples": cfg["train"]["max_val_samples"],
        }
    )


def _check_training_data(cfg: dict, folder: Path, out: Path, *, record: bool = True) -> None:
    """A trained model in ``folder`` is resumed or reused only if it saw the same data."""
    import json

    marker = folder / "data.json"
    want = _data_hash(cfg)
    if marker.is_file():
        if json.loads(marker.read_text()).get("data_hash") != want:
            raise cfgmod.ConfigError(
                f"{folder} was trained on other data (scene, samples, split, seed or "
                f"train.max_val_samples changed): use a new --out, or delete {folder} (or "
                f"{out / 'train'}) to retrain"
            )
    elif record and not (folder / "checkpoints").is_dir():
        # (a folder trained before data.json existed has nothing to compare against)
        write_json(marker, {"data_hash": want})


def _check_device(cfg: dict) -> None:
    """Fail before any work when train.device asks for a GPU that is not there."""
    from .utils import resolve_device

    try:
        resolve_device(cfg["train"]["device"])
    except ValueError:
        raise cfgmod.ConfigError(
            f"train.device = {cfg['train']['device']!r} but torch sees no usable GPU: set "
            'train.device = "auto" (CUDA when present) or "cpu"'
        ) from None


def _load_model(out: Path, exp: Experiment) -> Any:
    from .train import load_model

    path = out / "train" / exp.key / "checkpoints" / "best.pt"
    if not path.is_file():
        raise FileNotFoundError(
            f"no trained model for {exp.key} ({path}): run 'masi train --out {out}' first"
        )
    return load_model(path)


def evaluate(cfg: dict, out: Path) -> list[dict]:
    """Score the trained models and the baselines; write metrics.json and metrics.csv."""
    from . import evaluate as ev
    from .report import write_metrics

    out = Path(out)
    roles = _cached_roles(cfg, out)
    e = cfg["evaluate"]
    results: list[dict] = []
    baseline_done: set[tuple] = set()
    for exp in experiments(cfg):
        ds = datasets(cfg, roles, exp)
        _check_training_data(cfg, out / "train" / exp.key, out, record=False)
        model = _load_model(out, exp)
        train_time = _train_time(out, exp)
        for test_on in ("split", "shift"):
            test = ds.get("test" if test_on == "split" else "shift")
            if test is None:
                continue
            test = _limit(test, int(e["max_samples"]), int(cfg["seed"]))
            entries = ev.evaluate(model, test, batch_size=int(e["batch_size"]), progress=True)
            for entry in entries:
                entry["train_time_s"] = train_time
            if e["baselines"]:
                entries += _baselines(exp, test, int(e["batch_size"]), baseline_done, test_on)
            for entry in entries:
                entry.update(radius_m=exp.radius, horizon_s=exp.horizon_s, test_on=test_on)
            results.extend(entries)
    write_metrics(out, results, config_name=cfg["name"], fps=float(_first_scene(roles).fps))
    return results


def _baselines(exp: Experiment, test: Any, batch_size: int, done: set, test_on: str) -> list[dict]:
    """Constant velocity on the ts data; QTC persistence on each framework's own data."""
    from . import evaluate as ev
    from .baselines import ConstantVelocity, Persistence

    keep = {"QTC-4": ("persist,1",), "QTC-6": ("persist,2",), "ts": ("cv,1", "cv,2")}[exp.framework]
    todo = [n for n in keep if (n, exp.radius, exp.horizon_s, test_on) not in done]
    if not todo:
        return []
    predictor = ConstantVelocity() if exp.framework == "ts" else Persistence()
    entries = [
        b for b in ev.evaluate(predictor, test, batch_size=batch_size) if b["framework"] in todo
    ]
    done.update((b["framework"], exp.radius, exp.horizon_s, test_on) for b in entries)
    return entries


def _limit(ds: Any, max_samples: int, seed: int) -> Any:
    if max_samples <= 0 or len(ds) <= max_samples:
        return ds
    from torch.utils.data import Subset

    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(ds), size=max_samples, replace=False))
    sub = Subset(ds, idx.tolist())
    for attr in _DS_ATTRS:
        if hasattr(ds, attr):
            setattr(sub, attr, getattr(ds, attr))
    return sub


def _train_time(out: Path, exp: Experiment) -> float | None:
    import json

    path = out / "train" / exp.key / "train_metrics.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text()).get("summary", {}).get("train_time_s")


def report(cfg: dict, out: Path) -> Path:
    """Write report.md and the plots from metrics.json (and the training logs)."""
    import json

    from .report import write_report

    out = Path(out)
    path = out / "metrics.json"
    if not path.is_file():
        raise FileNotFoundError(f"{out} has no metrics.json: run 'masi evaluate --out {out}' first")
    metrics = json.loads(path.read_text())
    results = metrics["results"]
    plots = _plots(cfg, out, results, float(metrics.get("fps") or 15.0))
    notes = _notes(cfg, out, results)
    return write_report(
        out,
        results,
        title=cfg["name"],
        paper_table=cfg["report"]["paper_table"],
        notes=notes,
        plots=[str(p.relative_to(out)) for p in plots],
    )


def _notes(cfg: dict, out: Path, results: list[dict]) -> list[str]:
    notes = []
    for fw, base in (
        ("ts,1", "cv,1"),
        ("ts,2", "cv,2"),
        ("QTC-4", "persist,1"),
        ("QTC-6", "persist,2"),
    ):
        for e in results:
            if e["framework"] != fw:
                continue
            match = [
                b
                for b in results
                if b["framework"] == base
                and b["radius_m"] == e["radius_m"]
                and b["horizon_s"] == e["horizon_s"]
                and b.get("test_on") == e.get("test_on")
            ]
            if match and _finite(e["d_qtc_mean"]) and _finite(match[0]["d_qtc_mean"]):
                b = match[0]
                verdict = "beats" if e["d_qtc_mean"] < b["d_qtc_mean"] else "does NOT beat"
                notes.append(
                    f"{fw} {verdict} the {base} baseline at R = {e['radius_m']:g} m, "
                    f"T_f = {e['horizon_s']:g} s ({e.get('test_on')}): μ {e['d_qtc_mean']:.3f} vs "
                    f"{b['d_qtc_mean']:.3f}"
                )
    t = cfg["train"]
    notes.append(
        f"Budget: epochs {t['epochs'] or 'paper'}, batch {t['batch_size'] or 'paper'}, hidden "
        f"{t['hidden']}, max batches/epoch {t['max_batches_per_epoch'] or 'all'}; scale up with "
        "the config (configs/cafe_demo_full.toml)."
    )
    return notes


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _plots(cfg: dict, out: Path, results: list[dict], fps: float) -> list[Path]:
    import json

    from . import plots

    folder = out / "plots"
    made: list[Path] = []
    histories = {}
    for exp in experiments(cfg):
        path = out / "train" / exp.key / "train_metrics.json"
        if path.is_file():
            hist = json.loads(path.read_text()).get("epochs")
            if hist:
                histories[exp.key] = hist
    if histories:
        made.append(plots.training_curves(histories, folder / "training_curves.png"))
    made.append(plots.dqtc_per_step(results, fps, folder / "dqtc_per_step.png"))
    roles = _cached_roles(cfg, out)
    made.append(_snapshot(cfg, roles, folder / "scene_snapshot.png"))
    ts = [e for e in experiments(cfg) if e.framework == "ts"]
    if ts:
        made.append(_track_plot(cfg, out, roles, ts[0], folder / "tracks_ts_vs_cv.png"))
    return made


def _snapshot(cfg: dict, roles: dict[str, list[Any]], path: Path) -> Path:
    from . import plots

    scene = _first_scene(roles)
    tracks = scene.tracks
    present = (~np.isnan(tracks[..., 0])).sum(axis=1)
    step = int(np.argmax(present))
    step = max(step, 1)
    radius = float(cfg["samples"]["radii"][0])
    movers = [
        j
        for j in range(tracks.shape[1])
        if not np.asarray(scene.static)[j] and not np.isnan(tracks[step, j, 0])
    ]
    sym = masi_fast.encode_qtc(tracks[step - 1 : step + 1], "c1")[1]
    labels: dict[tuple[int, int], np.ndarray] = {}
    egos = []
    for ego in movers:
        d = np.linalg.norm(tracks[step] - tracks[step, ego], axis=1)
        near = [j for j in np.flatnonzero(d <= radius) if j != ego]
        if near:
            egos.append(ego)
            for j in near:
                labels[(ego, int(j))] = sym[ego, j]
        if len(egos) >= 4:
            break
    return plots.scene_snapshot(
        tracks,
        scene.kinds,
        step,
        radius,
        egos,
        labels,
        path,
        objects=dict(scene.objects),
        title=f"{scene.name}: step {step}, R = {radius:g} m, QTC_C1",
    )


def _track_plot(
    cfg: dict, out: Path, roles: dict[str, list[Any]], exp: Experiment, path: Path
) -> Path:
    import torch
    from torch.utils.data import default_collate

    from . import plots
    from .baselines import ConstantVelocity

    ds = datasets(cfg, roles, exp)["test"]
    model = _load_model(out, exp)
    # Samples with the most real members are the interesting ones.
    n = min(3, len(ds))
    items = [ds[i] for i in np.linspace(0, len(ds) - 1, num=min(len(ds), 30)).astype(int)]
    items = sorted(items, key=lambda it: -int(it["x_mask"][-1].sum()))[:n]
    batch = default_collate(items)
    with torch.no_grad():
        pred = model(batch["x"]).numpy().astype(float)
    cv = ConstantVelocity().predict_coords(batch["x"], batch["x_mask"], int(ds.future))
    fake = ~batch["x_mask"].numpy().any(axis=1)  # (B, S)
    pred[np.broadcast_to(fake[:, None, :], pred.shape[:-1])] = np.nan
    hist = _nan_masked(batch["x"], batch["x_mask"])
    truth = _nan_masked(batch["y"], batch["y_mask"])
    return plots.predicted_tracks(
        hist,
        truth,
        {"ts": pred, "cv": cv},
        path,
        title=f"R = {exp.radius:g} m, T_f = {exp.horizon_s:g} s",
    )


def _nan_masked(values: Any, mask: Any) -> np.ndarray:
    arr = np.asarray(values, dtype=float).copy()
    arr[~np.asarray(mask, dtype=bool)] = np.nan
    return arr


def run_all(cfg: dict, out: Path) -> Path:
    """preprocess, train, evaluate, report; prints the table at the end."""
    out = Path(out)
    t0 = time.perf_counter()
    print(f"masi: {cfg['name']} -> {out}")
    _check_device(cfg)  # before the preprocessing, not after it
    print("[1/4] preprocess")
    preprocess(cfg, out)
    print("[2/4] train")
    train(cfg, out)
    print("[3/4] evaluate")
    results = evaluate(cfg, out)
    print("[4/4] report")
    path = report(cfg, out)
    from .report import markdown_table

    print()
    print(markdown_table(results, paper_table=cfg["report"]["paper_table"]))
    print(f"report: {path}  ({time.perf_counter() - t0:.0f} s)")
    print(
        "scale up: a longer, busier scene and the paper's budgets with "
        "'masi demo --config configs/cafe_demo_full.toml' (or edit "
        f"{out / 'config.toml'} and run 'masi run --config FILE --out DIR')"
    )
    return path
