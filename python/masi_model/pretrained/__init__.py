"""Pretrained models shipped inside the package: a name ``pretrained:<set>`` works wherever a
run directory does (``Predictor.load``, ``masi stream --model``, ``masi replay --model``,
``train.init``).

A set is a folder beside this file laid out as a run directory (``config.toml``,
``preprocess.json``, ``train/<experiment>/checkpoints/best.pt`` and its
``train_metrics.json``), with ``card.json`` (data, settings, command, commit, licence,
validation and test numbers, and the sha256 of every file) and ``card.md`` beside it. Sets are
made from a finished run by :func:`package` (``python benches/package_pretrained.py``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

#: The prefix that names a shipped set instead of a path.
PREFIX = "pretrained:"
ROOT = Path(__file__).parent


def available() -> list[str]:
    """The names of the shipped sets (``pretrained:<name>``)."""
    return sorted(
        p.name
        for p in ROOT.iterdir()
        if not p.name.startswith((".", "_")) and (p / "card.json").is_file()
    )


def is_name(source: Any) -> bool:
    """Whether ``source`` names a shipped set ("pretrained:...")."""
    return isinstance(source, str) and source.startswith(PREFIX)


def resolve(source: str | os.PathLike) -> Path:
    """The path ``source`` names: a shipped set's folder for ``pretrained:<name>``, a file in
    it for ``pretrained:<name>/<path in the set>`` (how a fine-tuned run records where it
    started), else ``source`` itself as a path."""
    if not is_name(source):
        return Path(source)
    name, slash, rest = str(source)[len(PREFIX) :].partition("/")
    path = ROOT / name
    if not name or not (path / "card.json").is_file():
        have = ", ".join(PREFIX + n for n in available()) or "none"
        raise FileNotFoundError(f"no pretrained set {PREFIX + name!r}; masi ships: {have}")
    if not slash:
        return path
    inside = path / rest  # a relative path in the set: no "", "/...", ".." (outside it)
    if not rest or rest.startswith("/") or ".." in Path(rest).parts or not inside.exists():
        raise FileNotFoundError(f"{source!r}: the set {PREFIX + name} has no file {rest!r}")
    return inside


def card(name: str) -> dict[str, Any]:
    """The card (``card.json``) of a shipped set, by name (with or without the prefix)."""
    path = resolve(name if is_name(name) else PREFIX + name)
    return json.loads((path / "card.json").read_text())


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def verify_set(name: str) -> list[str]:
    """What is wrong with a shipped set: files whose sha256 differs from its card, files
    missing or not on the card (an empty list when it is intact)."""
    path = resolve(name if is_name(name) else PREFIX + name)
    files = card(name)["files"]
    problems = []
    for rel, digest in sorted(files.items()):
        f = path / rel
        if not f.is_file():
            problems.append(f"{rel}: missing")
        elif _sha256(f) != digest:
            problems.append(f"{rel}: sha256 differs from the card")
    for f in sorted(path.rglob("*")):
        rel = f.relative_to(path).as_posix()
        if f.is_file() and rel not in files and rel not in ("card.json", "card.md"):
            problems.append(f"{rel}: not on the card")
    return problems


def listing(verify: bool = False) -> tuple[str, bool]:
    """``masi pretrained``: a paragraph per shipped set (with ``verify``, whether its files
    match its card), and whether every checked set is intact."""
    lines, intact = [], True
    for name in available():
        data = card(name)
        exps = ", ".join(
            f"{e['framework']} R {e['radius_m']:g} m T_f {e['horizon_s']:g} s"
            for e in data["experiments"]
        )
        lines += [f"{PREFIX}{name}: {data.get('summary', '')}"]
        lines += [f"  data: {data.get('data', '')}", f"  models: {exps}"]
        lines += [f"  made by: {_made_by(data)}"]
        if verify:
            problems = verify_set(name)
            intact = intact and not problems
            lines.append("  files: " + ("; ".join(problems) or "intact (sha256 as on the card)"))
    return "\n".join(lines) or "no pretrained sets are shipped in this install", intact


#: What a shipped checkpoint keeps: the weights and how to rebuild the network.
_KEEP = ("model", "model_args", "config", "epoch")


def package(
    run_dir: str | os.PathLike,
    name: str,
    info: dict[str, Any],
    dest: str | os.PathLike = ROOT,
) -> Path:
    """Copy a finished run into a set ``dest/<name>``: its config, preprocess record, every
    experiment's ``best.pt`` (weights only: no optimizer state) and training summary, and a
    card built from ``info`` (data, command, commit, licence, ...) and the run's numbers. The
    set is written beside and moved into place in one step."""
    import torch

    from ..training.checkpoints import load_checkpoint

    run = Path(run_dir)
    record = json.loads((run / "preprocess.json").read_text())
    metrics = json.loads((run / "metrics.json").read_text())["results"]
    out = Path(dest) / name
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=dest))
    try:
        (tmp / "config.toml").write_text(_portable_config(run / "config.toml"))
        clean = {k: record[k] for k in ("fps", "experiments", "scenes")}
        (tmp / "preprocess.json").write_text(json.dumps(clean, indent=1) + "\n")
        experiments = []
        for exp in record["experiments"]:
            key = exp["experiment"]
            src = run / "train" / key
            ck = load_checkpoint(src / "checkpoints" / "best.pt")
            (tmp / "train" / key / "checkpoints").mkdir(parents=True)
            torch.save(
                {k: ck[k] for k in _KEEP if k in ck},
                tmp / "train" / key / "checkpoints" / "best.pt",
            )
            summary = json.loads((src / "train_metrics.json").read_text())
            (tmp / "train" / key / "train_metrics.json").write_text(
                json.dumps({"summary": summary["summary"]}, indent=1) + "\n"
            )
            experiments.append(_experiment_card(exp, summary["summary"], ck, metrics))
        files = {
            f.relative_to(tmp).as_posix(): _sha256(f) for f in sorted(tmp.rglob("*")) if f.is_file()
        }
        data = {**info, "name": PREFIX + name, "experiments": experiments, "files": files}
        (tmp / "card.json").write_text(json.dumps(data, indent=1) + "\n")
        (tmp / "card.md").write_text(card_markdown(data))
        old = tmp.with_name(tmp.name + ".old")
        if out.exists():  # the old set stays whole until the new one is in place
            out.rename(old)
        tmp.rename(out)
        if old.exists():
            shutil.rmtree(old)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out


#: The test entries a card shows beside each framework: its own, then its baselines'.
SHOWN = {
    "QTC-4": ("QTC-4", "persist,1", "cv,1"),
    "QTC-6": ("QTC-6", "persist,2", "cv,2"),
    "ts": ("ts,1", "ts,2", "cv,1", "cv,2"),
}


def _portable_config(path: Path) -> str:
    """A run's config.toml with the scene's path cut to its last two parts (where the data
    came from, e.g. ``ethucy/all_data``, not the packaging machine's folders)."""
    from .. import config as cfgmod
    from ..config.toml_files import dumps_toml

    cfg = cfgmod.load(path)
    changes: dict[str, Any] = {"scene": {"path": "/".join(Path(cfg.scene.path).parts[-2:])}}
    if cfg.train.init:
        changes["train"] = {"init": ""}
    return dumps_toml(cfg.updated(changes))


#: ``[train]`` keys added to masi after a set was made, each with the value that does what
#: was done then: a set whose config.toml lacks one was made as with this value.
ADDED_TRAIN_KEYS: dict[str, Any] = {"shrink": [], "own_frame": False}


def made_with(config_toml: str | os.PathLike) -> dict[str, Any]:
    """A set's (or a run's) config as a dict, the ``[train]`` keys its file lacks
    (:data:`ADDED_TRAIN_KEYS`) at the values it was made with, not today's defaults."""
    import tomllib

    from .. import config as cfgmod

    path = Path(config_toml)
    given = tomllib.loads(path.read_text()).get("train", {})
    cfg = cfgmod.load(path).to_dict()
    for key, value in ADDED_TRAIN_KEYS.items():
        if key not in given:
            cfg["train"][key] = value
    return cfg


def _experiment_card(exp: dict, summary: dict, ck: dict, metrics: list[dict]) -> dict:
    """One experiment's entry of a card: settings, the kept epoch and its validation scores,
    and the test numbers of the run (the model's and its baselines')."""
    test = [
        {k: e.get(k) for k in ("framework", "d_qtc_mean", "ade_ego", "fde_ego", "samples")}
        for e in metrics
        if e["framework"] in SHOWN[exp["framework"]]
        and e.get("test_on", "split") == "split"
        and abs(float(e["radius_m"]) - exp["radius_m"]) < 1e-9
        and abs(float(e["horizon_s"]) - exp["horizon_s"]) < 1e-9
    ]
    return {
        "experiment": exp["experiment"],
        "framework": exp["framework"],
        "radius_m": exp["radius_m"],
        "horizon_s": exp["horizon_s"],
        "history": exp["history"],
        "future": exp["future"],
        "n_members": exp["n_members"],
        "model_args": ck["model_args"],
        "kept": summary.get("kept"),
        "best_epoch": summary.get("best_epoch"),
        "shrink": summary.get("shrink", 1.0),  # F^ts: the kept epoch's output layer scaled
        "validation": summary.get("best_scores"),
        "test": test,
    }


def _made_by(data: dict[str, Any], quote: str = "") -> str:
    """A card's command, commit and torch version (what reproduces the set bit for bit)."""
    made = f"{quote}{data.get('command', '')}{quote} at commit {data.get('commit', '')}"
    return made + (f" with torch {data['torch']}" if data.get("torch") else "")


def card_markdown(data: dict[str, Any]) -> str:
    """The human-readable card of a set."""
    lines = [
        f"# {data['name']}",
        "",
        data.get("summary", ""),
        "",
        f"- Data: {data.get('data', '')}",
        f"- Licence of the data: {data.get('licence', '')}",
        f"- Made by: {_made_by(data, quote='`')}",
        f"- Settings: {data.get('settings', '')}",
        "",
        "| experiment | kept | validation | test (model / baselines) |",
        "|---|---|---|---|",
    ]
    for e in data["experiments"]:
        val = ", ".join(f"{k} {v:.3f}" for k, v in (e.get("validation") or {}).items())
        test = ", ".join(
            f"{t['framework']} "
            + (f"d_QTC {t['d_qtc_mean']:.3f}" if t.get("d_qtc_mean") is not None else "")
            + (f" ADE {t['ade_ego']:.3f}" if t.get("ade_ego") is not None else "")
            for t in e["test"]
        )
        lines.append(f"| {e['experiment']} | {e['kept']} | {val} | {test} |")
    return "\n".join(lines) + "\n"


__all__ = [
    "ADDED_TRAIN_KEYS",
    "PREFIX",
    "available",
    "card",
    "card_markdown",
    "is_name",
    "listing",
    "made_with",
    "package",
    "resolve",
    "verify_set",
]
