"""The run config: TOML files with a default for every option, checked key by key, read into a
typed :class:`RunConfig` (a frozen dataclass per table).

A config has the tables of :data:`DEFAULTS`; every key is optional. Unknown tables or keys are
an error that names the key and lists the valid ones, so a typo never silently falls back to a
default; bad values are refused (:class:`ConfigError`) before any work.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .defaults import DEFAULTS, PAPER_TRAIN, PRESETS, SOURCES, SPLITS
from .errors import ConfigError
from .merge import resolve_table
from .tables import (
    EvaluateTable,
    ReportTable,
    RunConfig,
    SamplesTable,
    SceneTable,
    SplitTable,
    TrainTable,
)
from .toml_files import dumps_toml, read, with_absolute_paths

__all__ = [
    "DEFAULTS",
    "PAPER_TRAIN",
    "PRESETS",
    "SOURCES",
    "SPLITS",
    "ConfigError",
    "EvaluateTable",
    "ReportTable",
    "RunConfig",
    "SamplesTable",
    "SceneTable",
    "SplitTable",
    "TrainTable",
    "dumps_toml",
    "from_table",
    "load",
    "read",
    "resolve",
]


def from_table(table: dict[str, Any] | None, folder: str | Path | None = None) -> RunConfig:
    """The config of a raw (nested dict) table: merged onto the defaults of its
    ``train.preset``, checked, relative data paths made relative to ``folder`` (if given)."""
    merged = resolve_table(table)
    if folder is not None:
        with_absolute_paths(merged, folder)
    return RunConfig.from_dict(merged)


def resolve(overrides: dict[str, Any] | None = None) -> RunConfig:
    """The defaults updated with ``overrides`` (a nested dict), checked."""
    return from_table(overrides)


def load(path: str | Path | None) -> RunConfig:
    """Read a TOML config (None: the defaults) and check it; relative data paths are relative
    to the config file."""
    if path is None:
        return resolve()
    return from_table(read(path), Path(path).parent)
