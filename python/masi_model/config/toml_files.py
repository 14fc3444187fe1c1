"""Config files: TOML in (with data paths relative to the file), TOML out."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .errors import ConfigError
from .tables import RunConfig


def read(path: str | Path) -> dict[str, Any]:
    """The raw table of a TOML config file (not yet merged with the defaults)."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"config file {p} is a directory: give the TOML file in it")
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist (see configs/ for examples)")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {p} is not valid TOML: {exc}") from None


def with_absolute_paths(cfg: dict[str, Any], folder: str | Path) -> dict[str, Any]:
    """Make relative data paths (scene/test_scene ``path`` and ``objects``, ``train.init``)
    relative to ``folder`` (the config file's), in place; returns ``cfg``. A shipped set's
    name (``train.init = "pretrained:ethucy"``) stays a name."""
    for section, key in (
        ("scene", "path"),
        ("scene", "objects"),
        ("test_scene", "path"),
        ("test_scene", "objects"),
        ("train", "init"),
    ):
        value = cfg[section].get(key)
        if isinstance(value, str) and value.startswith("pretrained:"):
            continue  # a shipped set's name, not a path
        if value and not Path(value).is_absolute():
            cfg[section][key] = str((Path(folder) / value).resolve())
    return cfg


def dumps_toml(config: RunConfig) -> str:
    """A TOML rendering of a resolved config (None values are left out). JSON's scalars are
    TOML's; ``ensure_ascii=False`` keeps characters beyond the BMP as they are (JSON's
    surrogate-pair escapes are not TOML)."""
    cfg = config.to_dict()
    lines: list[str] = []
    tables = [(k, v) for k, v in cfg.items() if isinstance(v, dict)]
    for key, value in cfg.items():
        if not isinstance(value, dict) and value is not None:
            lines.append(f"{key} = {json.dumps(value, ensure_ascii=False)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        for key, value in table.items():
            if value is not None:
                lines.append(f"{key} = {json.dumps(value, ensure_ascii=False)}")
    return "\n".join(lines) + "\n"
