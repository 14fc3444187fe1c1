"""The run directory: where each step finds what the one before it wrote.

    config.toml               the resolved config (every option, defaults included)
    scenes/<role>_<i>.npz     the scenes used (simulated or loaded), losslessly
    preprocess.json           the scenes, and every experiment with its T_h, T_f, n* and
                              sample count
    train/<experiment>/       checkpoints, per-epoch metrics, config and data.json (the data
                              settings it was trained on) of each trained model
    metrics.json, metrics.csv the results (written by evaluate)
    report.md, plots/*.png    the report (written by report)
    timing.json               each step's seconds; environment.json: the versions (masi run)

The hashes here decide what may be reused: scenes made with other scene settings, or a model
trained on other data, are refused rather than mixed in.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import masi_fast
from masi_fast.atomic import write_json, write_text

from . import config as cfgmod
from .config import RunConfig

#: The names preprocess gives the scenes it saves (its roles, then a number).
SCENE_FILE = r"(all|train|val|test|shift)_\d+\.npz"


#: What the record readers check: a key's type, and its name in the error.
_KINDS: dict[type, str] = {list: "a list", dict: "an object", float: "a number"}


def read_record(
    path: Path, rewrite: str, need: dict[str, type], may: dict[str, type] | None = None
) -> dict:
    """The JSON object masi wrote at ``path``, with every key of ``need`` (and those of
    ``may`` that it has, not null) of its type (``float``: any number). A damaged file
    (copied in part, edited by hand) is one ValueError naming it and what to do
    (``rewrite``), not a decoder's message without the file or a KeyError in a caller."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        raise ValueError(f"{path} is damaged (not JSON: {exc}): {rewrite}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is damaged (not a JSON object): {rewrite}")
    wanted = list(need.items())
    wanted += [(k, t) for k, t in (may or {}).items() if data.get(k) is not None]
    for key, kind in wanted:
        value = data.get(key)
        ok = isinstance(value, (int, float)) if kind is float else isinstance(value, kind)
        if not ok or isinstance(value, bool):
            raise ValueError(
                f"{path} is damaged ({key!r} missing or not {_KINDS[kind]}): {rewrite}"
            )
    return data


def config_hash(data: Any) -> str:
    """A short hash of a JSON-able value (a config or part of one)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def scenes_hash(cfg: RunConfig) -> str:
    """Hash of the settings the saved scenes depend on."""
    d = cfg.to_dict()
    return config_hash(
        {"scene": d["scene"], "test_scene": d["test_scene"], "how": d["split"]["how"]}
    )


def experiments_hash(cfg: RunConfig) -> str:
    """Hash of the settings the experiments' T_h, T_f and n* depend on."""
    d = cfg.to_dict()
    return config_hash(
        {
            "scenes": scenes_hash(cfg),
            "samples": d["samples"],
            "frameworks": d["train"]["frameworks"],
        }
    )


def data_hash(cfg: RunConfig) -> str:
    """Hash of the settings that decide a model's training data (not its budget)."""
    d = cfg.to_dict()
    return config_hash(
        {
            "scenes": scenes_hash(cfg),
            "samples": d["samples"],
            "split": d["split"],
            "seed": d["seed"],
            "max_val_samples": d["train"]["max_val_samples"],
        }
    )


@dataclass(frozen=True)
class RunDir:
    """The files of one run directory (see the module docstring)."""

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))

    @property
    def config_file(self) -> Path:
        return self.path / "config.toml"

    @property
    def preprocess_file(self) -> Path:
        return self.path / "preprocess.json"

    @property
    def scenes_dir(self) -> Path:
        return self.path / "scenes"

    @property
    def metrics_file(self) -> Path:
        return self.path / "metrics.json"

    @property
    def plots_dir(self) -> Path:
        return self.path / "plots"

    def train_dir(self, key: str) -> Path:
        """``train/<experiment key>/``: one trained model."""
        return self.path / "train" / key

    # --- config ---------------------------------------------------------------------------
    def save_config(self, cfg: RunConfig) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_text(self.config_file, cfgmod.dumps_toml(cfg))

    def saved_config(self) -> RunConfig:
        """The config saved by an earlier step."""
        if not self.config_file.is_file():
            raise FileNotFoundError(
                f"{self.path} has no config.toml: start with 'masi preprocess --config FILE "
                f"--out {self.path}' or pass --config"
            )
        return cfgmod.load(self.config_file)

    # --- preprocess.json and the scenes ------------------------------------------------------
    def preprocess_record(self) -> dict | None:
        """The summary preprocess wrote, or None before it ran; ValueError when damaged."""
        if not self.preprocess_file.is_file():
            return None
        # preprocess reads it too (to skip an up-to-date run): it cannot rewrite it in place
        rewrite = (
            f"delete it and run 'masi preprocess --config FILE --out {self.path}' to rewrite it"
        )
        return read_record(self.preprocess_file, rewrite, {"experiments": list, "fps": float})

    def save_scenes(self, roles: dict[str, list[Any]]) -> None:
        """Replace the saved scenes; the preprocess record goes first, so that an interrupted
        rewrite never looks preprocessed."""
        self.scenes_dir.mkdir(parents=True, exist_ok=True)
        self.preprocess_file.unlink(missing_ok=True)
        for old in self.scene_files():  # masi's own only: a user's scene may live there
            old.unlink()
        for role, scenes in roles.items():
            for i, sc in enumerate(scenes):
                sc.save(self.scenes_dir / f"{role}_{i}.npz")

    def scene_files(self) -> list[Path]:
        """The scenes preprocess wrote (``<role>_<i>.npz``), sorted; other files are left."""
        if not self.scenes_dir.is_dir():
            return []
        return sorted(p for p in self.scenes_dir.glob("*.npz") if re.fullmatch(SCENE_FILE, p.name))

    def write_preprocess_record(self, summary: dict) -> None:
        write_json(self.preprocess_file, summary)

    def load_scenes(self, cfg: RunConfig) -> dict[str, list[Any]]:
        """The scenes preprocess saved (so every step sees the same data), by role."""
        record = self.preprocess_record()
        if record is None:
            raise FileNotFoundError(
                f"{self.path} has not been preprocessed: run 'masi preprocess --config FILE "
                f"--out {self.path}'"
            )
        if record.get("scenes_hash") != scenes_hash(cfg):
            raise cfgmod.ConfigError(
                f"the scenes in {self.scenes_dir} were made with other scene/test_scene/split.how "
                f"settings than this config: rerun 'masi preprocess --config FILE --out "
                f"{self.path}' (or use a new --out)"
            )
        roles: dict[str, list[tuple[int, Any]]] = {}
        for path in self.scene_files():
            role, _, idx = path.stem.rpartition("_")
            roles.setdefault(role, []).append((int(idx), masi_fast.Scene.load(path)))
        return {r: [s for _, s in sorted(v, key=lambda x: x[0])] for r, v in roles.items()}

    # --- trained models ------------------------------------------------------------------
    def check_training_data(self, cfg: RunConfig, key: str, *, record: bool = True) -> None:
        """A trained model is resumed or reused only if it saw the data ``cfg`` describes;
        with ``record``, a folder about to be trained for the first time records it."""
        folder = self.train_dir(key)
        marker = folder / "data.json"
        want = data_hash(cfg)
        if marker.is_file():
            if json.loads(marker.read_text()).get("data_hash") != want:
                raise cfgmod.ConfigError(
                    f"{folder} was trained on other data (scene, samples, split, seed or "
                    f"train.max_val_samples changed): use a new --out, or delete {folder} (or "
                    f"{self.path / 'train'}) to retrain"
                )
        elif record:
            write_json(marker, {"data_hash": want})

    def check_no_other_trainings(self, cfg: RunConfig) -> None:
        """Preprocessing replaces the run's config and scenes: refused while the run holds a
        model trained on other data (its config would be gone, and evaluate would refuse it
        without saying why)."""
        want = data_hash(cfg)
        for marker in sorted((self.path / "train").glob("*/data.json")):
            try:
                got = json.loads(marker.read_text()).get("data_hash")
            except (OSError, ValueError, AttributeError):
                got = None
            if got != want:
                raise cfgmod.ConfigError(
                    f"{marker.parent} was trained on other data than this config describes "
                    "(scene, samples, split, seed or train.max_val_samples differ): "
                    "preprocessing would replace the config and scenes it was trained with; "
                    f"use a new --out, or delete {marker.parent} (or {self.path / 'train'})"
                )

    def best_checkpoint(self, key: str) -> Path:
        """``checkpoints/best.pt`` of a trained model, refused when training has not run."""
        path = self.train_dir(key) / "checkpoints" / "best.pt"
        if not path.is_file():
            raise FileNotFoundError(
                f"no trained model for {key} ({path}): run 'masi train --out {self.path}' first"
            )
        return path

    def load_model(self, cfg: RunConfig, key: str, device: Any = "cpu") -> Any:
        """The trained model of ``key`` (``best.pt``), refused when the run's config says
        another network size than the one it was trained with (an edited config.toml)."""
        from .config import ConfigError
        from .training.checkpoints import load_model

        path = self.best_checkpoint(key)
        model = load_model(path, device)
        sizes = [("hidden", model.hidden)]
        if model.categorical:
            sizes.append(("embedding_dim", model.embedding_dim))
        for name, trained in sizes:
            said = getattr(cfg.train, name)
            if said != trained:
                raise ConfigError(
                    f"{self.config_file} says train.{name} = {said}, but {path} was trained "
                    f"with {name} = {trained}: put the value back, or train into a new --out"
                )
        return model

    def train_summary(self, key: str) -> dict | None:
        """``train_metrics.json`` of a trained model ({"summary", "epochs"}), or None;
        ValueError when damaged."""
        path = self.train_dir(key) / "train_metrics.json"
        if not path.is_file():
            return None
        # train skips a finished model (its last.pt): only a retraining rewrites the file
        rewrite = (
            f"delete {self.train_dir(key)} and run 'masi train --out {self.path}' to retrain "
            "that model"
        )
        return read_record(path, rewrite, {"summary": dict}, {"epochs": list})
