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
    except UnicodeDecodeError as exc:  # TOML is UTF-8: a Latin-1 file is not TOML either
        raise ConfigError(f"config file {p} is not UTF-8 text (save it as UTF-8): {exc}") from None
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


#: The escapes of TOML's basic strings; every other control character is written \uXXXX.
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string. TOML forbids raw control characters (U+0000-U+001F
    and U+007F) in a string, which json.dumps leaves as they are for U+007F; everything else
    (non-ASCII text included) is written as it is."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ch < " " or ch == "\x7f":
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    """A TOML rendering of a config value: a string, bool, number or list of them (the
    numbers are finite, checked when the config was read)."""
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(value)  # JSON's true/false, ints and floats (1e-05, 2.5) are TOML's


def dumps_toml(config: RunConfig) -> str:
    """A TOML rendering of a resolved config (None values are left out) that reads back to
    the same config (:func:`_toml_string`)."""
    cfg = config.to_dict()
    lines: list[str] = []
    tables = [(k, v) for k, v in cfg.items() if isinstance(v, dict)]
    for key, value in cfg.items():
        if not isinstance(value, dict) and value is not None:
            lines.append(f"{key} = {_toml_value(value)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        for key, value in table.items():
            if value is not None:
                lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"
