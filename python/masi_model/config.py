"""Run configuration: TOML files with a default for every option, checked key by key.

A config has the sections below; every key is optional. Unknown sections or keys are an error
that names the key and lists the valid ones, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import copy
import json
import re
import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from masi_fast._validate import is_positive_number

from .frameworks import FRAMEWORKS
from .training.settings import CHOICES, RECOMMENDED_COMMON, RECOMMENDED_QTC, RECOMMENDED_TS

#: masi's recommended training values: one source for the run config and TrainConfig.
_MASI = {**RECOMMENDED_COMMON, **RECOMMENDED_TS, **RECOMMENDED_QTC}

SOURCES = ("simulate", "jrdb", "ethucy", "trajnet", "csv", "npz")
SPLITS = ("chronological", "random", "folders")
_DEVICE = re.compile(r"auto|cpu|cuda(:[0-9]+)?")

_SCENE = {
    "source": "simulate",  # one of SOURCES
    "path": None,  # file or folder (jrdb: dataset root)
    "sequence": None,  # jrdb sequence name
    "objects": None,  # TOML/JSON file of static key objects to add
    "fps": None,  # resample to this rate (None: keep the scene's own)
    "max_distance": None,  # jrdb: drop boxes farther than this from the robot (m)
    "include_robot": False,  # jrdb: add the robot as an agent
    "duration_s": 180.0,  # simulate: length of the café scene
    "people": 40,  # simulate: people arriving
    "seed": 0,  # simulate: seed
}

DEFAULTS: dict[str, Any] = {
    "name": "masi-run",
    "seed": 0,
    "scene": dict(_SCENE),
    # Domain shift: train on `scene`, test on 100% of `test_scene` (empty table = off).
    "test_scene": {},
    "samples": {
        "radii": [1.2, 3.7],  # cluster radius R (m), the paper's R1 and R2
        "horizons_s": [3.2, 4.8],  # T_f in seconds, converted with the scene's fps
        "history_qtc": 10,  # T_h (steps) of F^QTC-4 / F^QTC-6 (paper: 10)
        "history_ts": 5,  # T_h (steps) of F^ts (paper: 5)
        "stride": 1,  # window starts every `stride` steps
        "max_members": 16,  # n*; 0 = the largest cluster seen
        "membership": "history",  # "history" or "window" (see masi_fast.build_samples)
    },
    "split": {
        # chronological | random | folders (scene.path/train, /val, /test)
        "how": "chronological",
        "fractions": [0.8, 0.1, 0.1],
    },
    "train": {
        # "masi" (recommended: the defaults below, its values from train_config) or "paper"
        # (the paper's settings for every key of this table the config does not set: see
        # PAPER_TRAIN).
        "preset": "masi",
        "frameworks": list(FRAMEWORKS),
        "epochs": 0,  # 0 = the preset's (masi 8 QTC, 12 ts; paper 120 QTC, 80 ts)
        "batch_size": 0,  # 0 = the preset's (masi 256; paper 10 QTC, 5 ts)
        "hidden": _MASI["hidden"],
        "embedding_dim": _MASI["embedding_dim"],
        "lr": _MASI["lr"],
        # constant | cosine (one-epoch warm-up, decay to 0)
        "lr_schedule": _MASI["lr_schedule"],
        "weight_decay": 0.0,
        "grad_clip": _MASI["grad_clip"],  # clip the gradient norm; 0 = off
        "max_batches_per_epoch": 0,  # 0 = no limit (a budget for quick runs)
        "max_time_s": 0.0,  # stop a training after this many seconds; 0 = no limit
        "max_val_samples": 0,  # validate on a fixed random subset of this size; 0 = all
        "patience": 0,  # early stopping on validation loss; 0 = off
        "mask_fake": _MASI["mask_fake"],  # leave fake series out of the loss
        # mirror half the samples (QTC labels relabelled)
        "augment_mirror": _MASI["augment_mirror"],
        "teacher_forcing": 0.0,
        # F^ts: output rule (none | position | velocity), input features (position |
        # motion), the ego's heading frame, random rotations, loss (rmse | l2) and the
        # cluster-membership term (weight, softness in metres; weight 0 = off)
        "residual": _MASI["residual"],
        "coord_features": _MASI["coord_features"],
        "heading_frame": _MASI["heading_frame"],
        "augment_rotate": _MASI["augment_rotate"],
        "ts_loss": _MASI["ts_loss"],
        "membership_weight": _MASI["membership_weight"],
        "membership_tau": 0.3,
        # F^QTC: output layer dictionary | factored, logits start from "the last state
        # persists", decoding argmax | min_distance
        "output": _MASI["output"],
        "persistence_skip": _MASI["persistence_skip"],
        "decode": _MASI["decode"],
        "num_threads": 0,  # torch CPU threads while training; 0 = masi's default
        "device": "auto",  # auto (CUDA when present) | cpu | cuda | cuda:N
    },
    "report": {
        # Put the paper's published numbers beside ours: "table1" (café), "table2" (domain
        # shift) or "" (not a paper experiment).
        "paper_table": "",
    },
    "evaluate": {
        "baselines": True,  # constant velocity and QTC persistence beside the models
        "batch_size": 64,
        "max_samples": 0,  # 0 = the whole test split
    },
}


#: The paper's training settings (Sec. IV): what ``train.preset = "paper"`` puts in every key
#: of the ``train`` table that the config leaves out (epochs and batch 0 = the paper's values
#: per framework, 120 / 80 epochs and batch 10 / 5).
PAPER_TRAIN: dict[str, Any] = {
    "hidden": 256,
    "embedding_dim": 32,
    "lr": 1e-3,
    "lr_schedule": "constant",
    "grad_clip": 0.0,
    "mask_fake": False,
    "augment_mirror": False,
    "residual": "none",
    "coord_features": "position",
    "heading_frame": False,
    "augment_rotate": False,
    "ts_loss": "rmse",
    "membership_weight": 0.0,
    "persistence_skip": False,
    "decode": "argmax",
    "output": "dictionary",
}
PRESETS = ("masi", "paper")


class ConfigError(ValueError):
    """A config file or option that cannot be used; the message says which and why."""


def _merge(base: dict[str, Any], update: dict[str, Any], where: str) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if key not in base:
            valid = ", ".join(sorted(base))
            raise ConfigError(f"unknown config key '{where}{key}'; valid keys here: {valid}")
        default = base[key]
        if isinstance(default, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{where}{key}' must be a table")
            sub = _SCENE if key == "test_scene" else default
            out[key] = _merge(sub, value, f"{where}{key}.") if value else {}
        elif default is not None and not _same_kind(default, value):
            raise ConfigError(
                f"config key '{where}{key}' must be {type(default).__name__}, got {value!r}"
            )
        else:
            out[key] = value
    return out


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, type(default))


def _numbers(cfg: dict[str, Any], section: str, key: str) -> None:
    values = cfg[section][key]
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise ConfigError(f"{section}.{key} must be a list of numbers, got {values!r}")


def _check(cfg: dict[str, Any]) -> None:
    for section, key in (("samples", "radii"), ("samples", "horizons_s"), ("split", "fractions")):
        _numbers(cfg, section, key)
    _check_scenes(cfg)
    if not cfg["train"]["frameworks"]:
        raise ConfigError(f"train.frameworks is empty; valid frameworks: {', '.join(FRAMEWORKS)}")
    for fw in cfg["train"]["frameworks"]:
        if fw not in FRAMEWORKS:
            raise ConfigError(
                f"train.frameworks holds {fw!r}; valid frameworks: {', '.join(FRAMEWORKS)}"
            )
    table = cfg["report"]["paper_table"]
    if table not in ("", "table1", "table2"):
        raise ConfigError(f"report.paper_table must be '', 'table1' or 'table2'; got {table!r}")
    if cfg["split"]["how"] not in SPLITS:
        raise ConfigError(
            f"split.how must be one of {', '.join(SPLITS)}; got {cfg['split']['how']!r}"
        )
    fr = cfg["split"]["fractions"]
    if len(fr) != 3 or any(f < 0 for f in fr) or abs(sum(fr) - 1.0) > 1e-6:
        raise ConfigError(f"split.fractions must be three non-negative numbers summing to 1: {fr}")
    if cfg["split"]["how"] != "folders" and (fr[0] <= 0 or fr[2] <= 0):
        raise ConfigError(
            f"split.fractions = {fr} leaves no train or no test samples: give train (first) "
            "and test (last) a fraction > 0"
        )
    s = cfg["samples"]
    if not s["radii"] or any(r <= 0 for r in s["radii"]):
        raise ConfigError(f"samples.radii must be positive metres, got {s['radii']}")
    if not s["horizons_s"] or any(h <= 0 for h in s["horizons_s"]):
        raise ConfigError(f"samples.horizons_s must be positive seconds, got {s['horizons_s']}")
    for key in ("history_qtc", "history_ts", "stride"):
        if s[key] < 1:
            raise ConfigError(f"samples.{key} must be >= 1, got {s[key]}")
    if s["membership"] not in ("history", "window"):
        raise ConfigError(
            f"samples.membership must be 'history' or 'window'; got {s['membership']!r}"
        )
    if s["max_members"] < 0:
        raise ConfigError(
            f"samples.max_members must be >= 0 (0 = largest cluster), got {s['max_members']}"
        )
    _check_train(cfg)
    e = cfg["evaluate"]
    if e["batch_size"] < 1:
        raise ConfigError(f"evaluate.batch_size must be >= 1, got {e['batch_size']}")
    if e["max_samples"] < 0:
        raise ConfigError(f"evaluate.max_samples must be >= 0 (0 = all), got {e['max_samples']}")


def _check_scenes(cfg: dict[str, Any]) -> None:
    """The [scene] and [test_scene] tables: source, strings and positive numbers."""
    for section in ("scene", "test_scene"):
        src = cfg[section].get("source")
        if cfg[section] and src not in SOURCES:
            raise ConfigError(f"{section}.source must be one of {', '.join(SOURCES)}; got {src!r}")
        spec = cfg[section]
        for key in ("path", "sequence", "objects"):
            if spec.get(key) is not None and not isinstance(spec[key], str):
                raise ConfigError(f"{section}.{key} must be a string, got {spec[key]!r}")
        for key in ("fps", "max_distance"):
            v = spec.get(key)
            if v is not None and not is_positive_number(v):
                raise ConfigError(f"{section}.{key} must be a positive number, got {v!r}")


def _check_train(cfg: dict[str, Any]) -> None:
    """The [train] table's numbers, choices and device (its frameworks: :func:`_check`)."""
    t = cfg["train"]
    for key in ("epochs", "batch_size", "max_batches_per_epoch", "max_val_samples", "patience"):
        if t[key] < 0:
            raise ConfigError(f"train.{key} must be >= 0 (0 = default / off), got {t[key]}")
    for key in ("hidden", "embedding_dim"):
        if t[key] < 1:
            raise ConfigError(f"train.{key} must be >= 1, got {t[key]}")
    for key in ("weight_decay", "grad_clip", "max_time_s", "membership_weight", "num_threads"):
        if t[key] < 0:
            raise ConfigError(f"train.{key} must be >= 0 (0 = off / default), got {t[key]}")
    if not is_positive_number(t["membership_tau"]):
        raise ConfigError(f"train.membership_tau must be > 0 (metres), got {t['membership_tau']}")
    for key, options in CHOICES.items():
        if t[key] not in options:
            raise ConfigError(f"train.{key} must be one of {', '.join(options)}; got {t[key]!r}")
    if not is_positive_number(t["lr"]):
        raise ConfigError(f"train.lr must be > 0, got {t['lr']}")
    if not 0.0 <= t["teacher_forcing"] <= 1.0:
        raise ConfigError(f"train.teacher_forcing must be in [0, 1], got {t['teacher_forcing']}")
    if not _DEVICE.fullmatch(t["device"]):
        raise ConfigError(
            f"train.device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got {t['device']!r}"
        )


def resolve(overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The defaults (of ``train.preset``) updated with ``overrides`` (a nested dict),
    validated."""
    overrides = overrides or {}
    base = DEFAULTS
    train = overrides.get("train")
    preset = train.get("preset", "masi") if isinstance(train, dict) else "masi"
    if preset not in PRESETS:
        raise ConfigError(f"train.preset must be one of {', '.join(PRESETS)}; got {preset!r}")
    if preset == "paper":
        base = copy.deepcopy(DEFAULTS)
        base["train"].update(PAPER_TRAIN)
    cfg = _merge(base, overrides, "")
    _check(cfg)
    return cfg


def read(path: str | Path) -> dict[str, Any]:
    """The raw table of a TOML config file (not yet merged with the defaults)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist (see configs/ for examples)")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {p} is not valid TOML: {exc}") from None


def with_absolute_paths(cfg: dict[str, Any], folder: str | Path) -> dict[str, Any]:
    """Make relative data paths (scene/test_scene ``path`` and ``objects``) relative to
    ``folder`` (the config file's), in place; returns ``cfg``."""
    for section in ("scene", "test_scene"):
        for key in ("path", "objects"):
            value = cfg[section].get(key)
            if value and not Path(value).is_absolute():
                cfg[section][key] = str((Path(folder) / value).resolve())
    return cfg


def load(path: str | Path | None) -> dict[str, Any]:
    """Read a TOML config (None: the defaults) and validate it; relative data paths are
    relative to the config file."""
    if path is None:
        return resolve()
    return with_absolute_paths(resolve(read(path)), Path(path).parent)


def dumps_toml(cfg: dict[str, Any]) -> str:
    """A TOML rendering of a resolved config (None values are left out)."""
    lines: list[str] = []
    tables = [(k, v) for k, v in cfg.items() if isinstance(v, dict)]
    for key, value in cfg.items():
        if not isinstance(value, dict) and value is not None:
            lines.append(f"{key} = {json.dumps(value)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        for key, value in table.items():
            if value is not None:
                lines.append(f"{key} = {json.dumps(value)}")
    return "\n".join(lines) + "\n"
