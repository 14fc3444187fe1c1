"""The run config's values, checked table by table after the merge: each message names the key
and what it may hold."""

from __future__ import annotations

import math
from typing import Any

import masi_fast
from masi_fast.arguments import is_finite_number, is_positive_number
from masi_fast.sim import MAX_PEOPLE, MAX_SECONDS  # the simulated café's bounds (API and configs)

from ..frameworks import FRAMEWORKS
from ..training.settings import CHOICES
from .defaults import _DEVICE, MAX_MEMBERS, SOURCES, SPLITS
from .errors import ConfigError


def _numbers(cfg: dict[str, Any], section: str, key: str) -> None:
    values = cfg[section][key]
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise ConfigError(f"{section}.{key} must be a list of numbers, got {values!r}")


def _finite(value: Any, where: str) -> None:
    """No NaN or infinity anywhere (TOML reads them; no key means anything by them, and the
    saved config.toml could not hold them)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _finite(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list):
        for v in value:
            _finite(v, where)
    elif isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where} must be finite, got {value!r}")


def check(cfg: dict[str, Any]) -> None:
    """Refuse the first bad value of a merged table (every key present) with a
    :class:`ConfigError` naming its key and what it may hold."""
    _finite(cfg, "")
    for section, key in (("samples", "radii"), ("samples", "horizons_s"), ("split", "fractions")):
        _numbers(cfg, section, key)
    _check_frameworks(cfg["train"]["frameworks"])
    # Item types are checked above: set() below cannot meet an unhashable list or table.
    for section, key in (("samples", "radii"), ("samples", "horizons_s"), ("train", "frameworks")):
        if len(set(cfg[section][key])) != len(cfg[section][key]):  # each would run twice
            raise ConfigError(f"{section}.{key} holds a value twice: {cfg[section][key]!r}")
    _check_scenes(cfg)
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
    _check_samples(cfg["samples"])
    _check_train(cfg)
    seeds = [("seed", cfg.get("seed", 0)), ("scene.seed", cfg["scene"].get("seed", 0))]
    if cfg["test_scene"]:
        seeds.append(("test_scene.seed", cfg["test_scene"].get("seed", 0)))
    for where, seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
            raise ConfigError(f"{where} must be a whole number in [0, 2**32), got {seed!r}")
    e = cfg["evaluate"]
    if e["batch_size"] < 1:
        raise ConfigError(f"evaluate.batch_size must be >= 1, got {e['batch_size']}")
    if e["max_samples"] < 0:
        raise ConfigError(f"evaluate.max_samples must be >= 0 (0 = all), got {e['max_samples']}")


def _check_frameworks(frameworks: list[Any]) -> None:
    """train.frameworks: a non-empty list of framework names (strings, not lists or tables)."""
    valid = ", ".join(FRAMEWORKS)
    if not frameworks:
        raise ConfigError(f"train.frameworks is empty; valid frameworks: {valid}")
    for fw in frameworks:
        if not isinstance(fw, str) or fw not in FRAMEWORKS:
            raise ConfigError(f"train.frameworks holds {fw!r}; valid frameworks: {valid}")


def _check_samples(s: dict[str, Any]) -> None:
    """The [samples] table: radii, horizons, windows, membership and QTC options."""
    if not s["radii"] or not all(is_positive_number(r) for r in s["radii"]):
        raise ConfigError(f"samples.radii must be finite metres > 0, got {s['radii']}")
    if not s["horizons_s"] or not all(is_positive_number(h) for h in s["horizons_s"]):
        raise ConfigError(f"samples.horizons_s must be finite seconds > 0, got {s['horizons_s']}")
    for key in ("history_qtc", "history_ts", "stride"):
        if s[key] < 1:
            raise ConfigError(f"samples.{key} must be >= 1, got {s[key]}")
    if s["membership"] not in ("history", "window"):
        raise ConfigError(
            f"samples.membership must be 'history' or 'window'; got {s['membership']!r}"
        )
    if s["definition"] not in masi_fast.DEFINITIONS:
        raise ConfigError(
            f"samples.definition must be one of {', '.join(masi_fast.DEFINITIONS)}; got "
            f"{s['definition']!r}"
        )
    for key in ("threshold", "angle_threshold"):
        if not is_finite_number(s[key]) or s[key] < 0:
            raise ConfigError(f"samples.{key} must be a finite number >= 0, got {s[key]!r}")
    if s["max_members"] < 0:
        raise ConfigError(
            f"samples.max_members must be >= 0 (0 = largest cluster), got {s['max_members']}"
        )
    if s["max_members"] > MAX_MEMBERS:  # n* columns per window: a huge n* exhausts memory
        raise ConfigError(
            f"samples.max_members must be at most {MAX_MEMBERS:,} members (0 = the largest "
            f"cluster seen), got {s['max_members']}"
        )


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
        if spec:
            _check_source_keys(section, spec)
        if spec and not is_positive_number(spec.get("duration_s")):
            raise ConfigError(
                f"{section}.duration_s must be a finite number of seconds > 0, got "
                f"{spec.get('duration_s')!r}"
            )
        warm, share = spec.get("warmup_s"), spec.get("arrivals_until")
        if spec and not (is_finite_number(warm) and warm >= 0):
            raise ConfigError(f"{section}.warmup_s must be a finite number >= 0, got {warm!r}")
        if spec and warm + spec["duration_s"] > MAX_SECONDS:
            raise ConfigError(
                f"{section}.warmup_s + {section}.duration_s must be at most {MAX_SECONDS:,.0f} "
                f"seconds (a day of café), got {warm!r} + {spec['duration_s']!r}"
            )
        if spec and not (is_positive_number(share) and share <= 1):
            raise ConfigError(f"{section}.arrivals_until must be in (0, 1], got {share!r}")
        people = spec.get("people")
        if spec and not (isinstance(people, int) and 1 <= people <= MAX_PEOPLE):
            raise ConfigError(
                f"{section}.people must be a whole number from 1 to {MAX_PEOPLE:,} (the "
                f"simulated café's arrivals), got {people!r}"
            )


def _check_train(cfg: dict[str, Any]) -> None:
    """The [train] table's numbers, choices and device (frameworks: :func:`_check_frameworks`)."""
    t = cfg["train"]
    if not isinstance(t["init"], str):
        raise ConfigError(f"train.init must be a run directory (a string), got {t['init']!r}")
    for key in ("epochs", "batch_size", "max_batches_per_epoch", "max_val_samples", "patience"):
        if t[key] < 0:
            raise ConfigError(f"train.{key} must be >= 0 (0 = default / off), got {t[key]}")
    for key in ("hidden", "embedding_dim"):
        if t[key] < 1:
            raise ConfigError(f"train.{key} must be >= 1, got {t[key]}")
    for key in (
        "weight_decay",
        "grad_clip",
        "max_time_s",
        "membership_weight",
        "num_threads",
        "select_margin",
    ):
        if t[key] < 0:
            raise ConfigError(f"train.{key} must be >= 0 (0 = off / default), got {t[key]}")
    _numbers(cfg, "train", "shrink")
    if not all(0 < a < 1 for a in t["shrink"]):
        raise ConfigError(f"train.shrink must hold factors in (0, 1) ([] = off), got {t['shrink']}")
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


def _check_source_keys(section: str, spec: dict[str, Any]) -> None:
    """Refuse the keys a [scene] / [test_scene] source would silently ignore: a ``path`` for
    the simulated café (it reads no file) and the JRDB options for any other source. (The
    simulator's keys have values by default, so they cannot be told apart from unset ones.)"""
    src = spec["source"]
    if src == "simulate" and spec.get("path") is not None:
        loaders = ", ".join(s for s in SOURCES if s != "simulate")
        raise ConfigError(
            f"{section}.path {spec['path']!r} is set, but {section}.source 'simulate' reads no "
            f"file (it simulates a café): set {section}.source to the file's loader "
            f"({loaders}) or leave {section}.path out"
        )
    if src == "jrdb":
        return
    for key, unset in (("sequence", None), ("max_distance", None), ("include_robot", False)):
        if spec.get(key, unset) != unset:
            raise ConfigError(
                f"{section}.{key} = {spec[key]!r} is only for source 'jrdb', but "
                f"{section}.source is {src!r}: leave {section}.{key} out"
            )
