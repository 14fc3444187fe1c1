"""The typed run config: one frozen dataclass per TOML table, built from a merged and checked
table (:func:`masi_model.config.resolve`), so that code reads ``cfg.samples.radii`` instead of
``cfg["samples"]["radii"]``. The values (and their defaults) live in
:mod:`masi_model.config.defaults` only; :meth:`RunConfig.to_dict` gives back exactly the merged
table (the run directory's hashes and ``config.toml`` are made from it)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields
from typing import Any


@dataclass(frozen=True)
class SceneTable:
    """``[scene]`` (and ``[test_scene]``): where the tracks come from."""

    source: str
    path: str | None
    sequence: str | None
    objects: str | None
    fps: float | None
    max_distance: float | None
    include_robot: bool
    duration_s: float
    people: int
    warmup_s: float
    arrivals_until: float
    seed: int


@dataclass(frozen=True)
class SamplesTable:
    """``[samples]``: the radial clusters and windows of every experiment (``max_members``:
    n*, from 0 = the largest cluster seen to ``defaults.MAX_MEMBERS`` = 1,000)."""

    radii: tuple[float, ...]
    horizons_s: tuple[float, ...]
    history_qtc: int
    history_ts: int
    stride: int
    max_members: int
    membership: str
    definition: str
    threshold: float
    angle_threshold: float

    def qtc_options(self) -> Any:
        """The :class:`~masi_model.evaluation.labels.QtcOptions` of every label of the run."""
        from ..evaluation.labels import QtcOptions

        return QtcOptions(self.definition, self.threshold, self.angle_threshold)


@dataclass(frozen=True)
class SplitTable:
    """``[split]``: how a scene's windows are divided into train / val / test."""

    how: str
    fractions: tuple[float, ...]


@dataclass(frozen=True)
class TrainTable:
    """``[train]``: the frameworks to train and their settings (0 = the preset's value / off)."""

    preset: str
    frameworks: tuple[str, ...]
    init: str
    epochs: int
    batch_size: int
    hidden: int
    embedding_dim: int
    lr: float
    lr_schedule: str
    weight_decay: float
    grad_clip: float
    max_batches_per_epoch: int
    max_time_s: float
    max_val_samples: int
    patience: int
    select: str
    select_margin: float
    shrink: tuple[float, ...]
    mask_fake: bool
    augment_mirror: bool
    teacher_forcing: float
    residual: str
    coord_features: str
    heading_frame: bool
    own_frame: bool
    augment_rotate: bool
    ts_loss: str
    membership_weight: float
    membership_tau: float
    output: str
    persistence_skip: bool
    velocity_skip: bool
    decode: str
    num_threads: int
    device: str


@dataclass(frozen=True)
class ReportTable:
    """``[report]``: the paper's numbers to show beside ours, and whether to draw the replay."""

    paper_table: str
    replay: bool


@dataclass(frozen=True)
class EvaluateTable:
    """``[evaluate]``: the test-split scoring."""

    baselines: bool
    batch_size: int
    max_samples: int


_TABLES = {
    "scene": SceneTable,
    "test_scene": SceneTable,
    "samples": SamplesTable,
    "split": SplitTable,
    "train": TrainTable,
    "report": ReportTable,
    "evaluate": EvaluateTable,
}


@dataclass(frozen=True)
class RunConfig:
    """A whole run config. ``test_scene`` is None when the domain-shift test is off."""

    name: str
    seed: int
    scene: SceneTable
    test_scene: SceneTable | None
    samples: SamplesTable
    split: SplitTable
    train: TrainTable
    report: ReportTable
    evaluate: EvaluateTable

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> RunConfig:
        """The typed form of a merged, checked table (every key present)."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            value = table[f.name]
            if f.name in _TABLES:
                value = _table(_TABLES[f.name], value) if value else None
            values[f.name] = value
        return cls(**values)

    def updated(self, overrides: dict[str, Any]) -> RunConfig:
        """This config with ``overrides`` (a nested dict, e.g. ``{"train": {"epochs": 1}}``)
        merged in and checked like a config file's tables."""
        from . import from_table

        return from_table(deep_update(self.to_dict(), overrides))

    def to_dict(self) -> dict[str, Any]:
        """The merged table this config was built from (lists for tuples, ``{}`` for an unset
        ``test_scene``), in the defaults' key order."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _TABLES:
                value = {} if value is None else _plain(value)
            out[f.name] = value
        return out


def _table(kind: type, values: dict[str, Any]) -> Any:
    return kind(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def _plain(table: Any) -> dict[str, Any]:
    return {
        f.name: list(v) if isinstance(v := getattr(table, f.name), tuple) else v
        for f in fields(table)
    }


def deep_update(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``update``'s tables merged in key by key (an empty table in
    ``base`` is replaced whole)."""
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and out[key]:
            out[key] = deep_update(out[key], value)
        else:
            out[key] = value
    return out
