"""A config's tables merged onto the defaults, strictly: an unknown key or a value of another
kind is an error that names it (a typo never falls back to a default silently)."""

from __future__ import annotations

import copy
from typing import Any

from .defaults import _SCENE, DEFAULTS, PAPER_TRAIN, PRESETS
from .errors import ConfigError
from .validation import check


def _merge(base: dict[str, Any], update: dict[str, Any], where: str) -> dict[str, Any]:
    """``base`` updated with ``update`` key by key; ``where`` prefixes the keys named in errors."""
    out = copy.deepcopy(base)
    for key, value in update.items():
        if key not in base:
            valid = ", ".join(sorted(base))
            raise ConfigError(f"unknown config key '{where}{key}'; valid keys here: {valid}")
        default = base[key]
        if isinstance(default, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{where}{key}' must be a table")
            if key == "test_scene" and not value:
                out[key] = {}  # an empty [test_scene]: no domain-shift test
                continue
            # Any other table, even an empty one, is its defaults updated key by key.
            sub = _SCENE if key == "test_scene" else default
            out[key] = _merge(sub, value, f"{where}{key}.")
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


def resolve_table(overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The defaults (of ``train.preset``) updated with ``overrides`` (a nested dict),
    validated: the merged table of :class:`~masi_model.config.RunConfig`."""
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
    check(cfg)
    return cfg
