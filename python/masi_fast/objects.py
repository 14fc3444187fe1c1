"""Static key objects (order point, checkout, water station, ...) from a TOML or JSON file.

TOML::

    [[object]]
    name = "order_point"
    x = 2.0
    y = 7.5

JSON: ``{"object": [{"name": ..., "x": ..., "y": ...}, ...]}`` (``"objects"`` is accepted too),
or the bare list. Extra fields of an object (e.g. ``kind`` or ``note``) are allowed and ignored;
their names are reported in a warning so that nothing goes unnoticed.
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any

from .arguments import is_finite_number

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

_FIELDS = ("name", "x", "y")


def parse_objects(data: Any, source: str = "<objects>") -> dict[str, tuple[float, float]]:
    """Validate already-parsed object records (see the module docstring for the layout)."""
    if isinstance(data, dict):
        keys = [k for k in ("object", "objects") if k in data]
        if len(keys) != 1:
            raise ValueError(
                f"{source}: expected one top-level 'object' (TOML [[object]]) or 'objects' list, "
                f"found keys {sorted(data)}"
            )
        records = data[keys[0]]
    else:
        records = data
    if not isinstance(records, list):
        raise ValueError(
            f"{source}: objects must be a list of tables, got {type(records).__name__}"
        )
    out: dict[str, tuple[float, float]] = {}
    extra: set[str] = set()
    for i, rec in enumerate(records):
        where = f"{source}: object #{i}"
        if not isinstance(rec, dict):
            raise ValueError(f"{where} must be a table with name, x, y; got {rec!r}")
        for f in _FIELDS:
            if f not in rec:
                raise ValueError(f"{where} lacks the field {f!r} (needs name, x, y in metres)")
        name = rec["name"]
        if not isinstance(name, str) or not name.strip():
            raise ValueError(f"{where}: field 'name' must be a non-empty string, got {name!r}")
        xy = []
        for f in ("x", "y"):
            v = rec[f]
            if not isinstance(v, (int, float)) or not is_finite_number(v):
                raise ValueError(
                    f"{where} ({name!r}): field {f!r} must be a finite number, got {v!r}"
                )
            xy.append(float(v))
        if name in out:
            raise ValueError(f"{where}: duplicate object name {name!r}")
        out[name] = (xy[0], xy[1])
        extra.update(k for k in rec if k not in _FIELDS)
    if extra:
        warnings.warn(
            f"{source}: ignored object fields {sorted(extra)} (only name, x, y are used)",
            stacklevel=3,
        )
    return out


def load_objects(path: str | os.PathLike[str]) -> dict[str, tuple[float, float]]:
    """Static key objects of a TOML (``.toml``) or JSON (``.json``) file: name -> (x, y).

    The order of the file is kept. Errors (unparsable file, missing or non-numeric field,
    duplicate name) raise ValueError naming the file and the object. Use the result with
    :meth:`masi_fast.Scene.with_objects`.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ValueError(f"{p}: cannot read objects file: {err}") from None
    suffix = p.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(raw.decode("utf-8-sig"))
        elif suffix == ".json":
            data = json.loads(raw.decode("utf-8-sig"))
        else:
            raise ValueError(f"{p}: objects file must end in .toml or .json, got {suffix!r}")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{p}: malformed {suffix[1:].upper()}: {err}") from None
    except RecursionError:
        raise ValueError(f"{p}: malformed {suffix[1:].upper()}: nested too deeply") from None
    return parse_objects(data, str(p))
