"""Check that a fresh run reproduces a shipped pretrained set bit for bit.

    masi run --config configs/pretrain_ethucy.toml --out runs/pretrain_repro
    python benches/reproduce_pretrained.py runs/pretrain_repro --name ethucy

Packages the run as ``package_pretrained.py`` does, into a temporary folder, and compares every
file's sha256 with the shipped card's (weights, config, preprocess record, training summaries;
the card itself names the commit and command, so it is not compared; a training summary counts
as the same when it differs only in its wall time, in fields added after the set was made and
in its validation scores within 1e-4 (today's scoring),
the config when it differs only in [train] keys added since, at the values the set was made
with: ``masi_model.pretrained.ADDED_TRAIN_KEYS``; a checkpoint when every weight is identical
and its settings differ only in such keys). Bit for bit needs the torch version the card
names (``torch``): another version's kernels round differently.
Where a checkpoint differs it says by how much (the largest absolute difference of any
weight). Exit status 0 when every file is the same (identical, or the same by those rules), 1
otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

from masi_model.pretrained import made_with, package, resolve
from masi_model.training.checkpoints import load_checkpoint

SKIP = ("card.json", "card.md")
#: Fields of a training summary that say how long, not what: never compared.
TIMINGS = ("train_time_s",)


def _largest_difference(old: dict, new: dict) -> str:
    sa, sb = old["model"], new["model"]
    if sa.keys() != sb.keys():
        return "different parameters"
    worst = max(float((sa[k].float() - sb[k].float()).abs().max()) for k in sa)
    return f"largest weight difference {worst:.3g}"


def _same_checkpoint(old: dict, new: dict) -> str | None:
    """Why two loaded checkpoints count as the same (None: they differ): every weight equal
    bit for bit, the same epoch, and their settings equal but for keys newer than the set, at
    the values it was made with (``[train]``: ``ADDED_TRAIN_KEYS``; model options: the model's
    default, which old checkpoints load with)."""
    import torch

    from masi_model.model.darnn import DARNN
    from masi_model.pretrained import ADDED_TRAIN_KEYS

    sa, sb = old["model"], new["model"]
    if sa.keys() != sb.keys() or not all(torch.equal(sa[k], sb[k]) for k in sa):
        return None
    if old.get("epoch") != new.get("epoch"):
        return None
    made = {"config": ADDED_TRAIN_KEYS, "model_args": DARNN(**old["model_args"]).init_args}
    added = []
    for part in ("config", "model_args"):
        x, y = old[part], new[part]
        if any(x[k] != y.get(k) for k in x):
            return None
        for k in sorted(set(y) - set(x)):
            value = list(y[k]) if isinstance(y[k], tuple) else y[k]  # TrainConfig: tuples
            if k not in made[part] or value != made[part][k]:
                return None
            added.append(f"{'train' if part == 'config' else 'model'}.{k}")
    extra = f"; keys newer than the set, at its values: {', '.join(added)}" if added else ""
    return f"every weight identical{extra}"


#: Summary fields holding validation scores: recomputed by today's scoring, compared to
#: this relative tolerance (the weights are compared bit for bit).
SCORES = ("best_scores", "start_scores")
SCORE_RTOL = 1e-4


def _close(x: object, y: object) -> bool:
    """Equal, or score dicts whose numbers agree within ``SCORE_RTOL`` (a score that is
    null, i.e. NaN written as JSON, on one side only differs)."""
    if not (isinstance(x, dict) and isinstance(y, dict)) or x.keys() != y.keys():
        return x == y

    def number(v: object) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    return all(
        math.isclose(x[k], y[k], rel_tol=SCORE_RTOL)
        if number(x[k]) and number(y[k])
        else x[k] == y[k]
        for k in x
    )


def _same_summary(a: Path, b: Path) -> str | None:
    """Why two training summaries count as the same (None: they differ): equal but for the
    timings, for fields newer than the shipped set, and for validation scores within
    ``SCORE_RTOL`` (the scoring changes between versions; the kept epoch may not)."""
    old = json.loads(a.read_text())["summary"]
    new = json.loads(b.read_text())["summary"]
    added = sorted(set(new) - set(old))
    keep = [k for k in old if k not in TIMINGS and k not in SCORES]
    if any(old[k] != new.get(k) for k in keep):
        return None
    if not all(_close(old.get(k), new.get(k)) for k in SCORES if k in old):
        return None
    close = [k for k in SCORES if k in old and old[k] != new.get(k)]
    extra = f"; fields newer than the set: {', '.join(added)}" if added else ""
    scores = f"; {', '.join(close)} within {SCORE_RTOL:g}" if close else ""
    return f"but {', '.join(TIMINGS)}{extra}{scores}"


def _settings(config_toml: Path) -> dict:
    """:func:`made_with` with the scene paths relative to the file's folder again (loading
    resolves them, so two copies of one file would differ by where they lie)."""
    import os

    cfg = made_with(config_toml)
    for section in ("scene", "test_scene"):
        part = cfg.get(section) or {}
        if part.get("path"):
            # loading resolved the path (links followed): relative to the resolved folder
            part["path"] = os.path.relpath(part["path"], config_toml.parent.resolve())
    return cfg


def compare(run: Path, name: str) -> list[str]:
    """The lines of the comparison; the first word of each is "same" or "DIFFERS"."""
    shipped = resolve(f"pretrained:{name}")
    card = json.loads((shipped / "card.json").read_text())
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        fresh = package(run, name, {"commit": "fresh", "command": "reproduce"}, tmp)
        mine = json.loads((fresh / "card.json").read_text())["files"]
        for path in sorted(set(card["files"]) | set(mine)):
            if path in SKIP:
                continue
            want, got = card["files"].get(path), mine.get(path)
            if want == got:
                lines.append(f"same     {path}")
                continue
            why = "missing" if want is None or got is None else "sha256"
            if why == "sha256" and path.endswith("train_metrics.json"):
                same = _same_summary(shipped / path, fresh / path)
                if same is not None:
                    lines.append(f"same     {path} ({same})")
                    continue
            if why == "sha256" and path == "config.toml":
                if _settings(shipped / path) == _settings(fresh / path):
                    lines.append(f"same     {path} (but keys newer than the set, at its values)")
                    continue
            if why == "sha256" and path.endswith(".pt"):
                old, new = load_checkpoint(shipped / path), load_checkpoint(fresh / path)
                same = _same_checkpoint(old, new)
                if same is not None:
                    lines.append(f"same     {path} ({same})")
                    continue
                why = _largest_difference(old, new)
            lines.append(f"DIFFERS  {path} ({why})")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a finished run of the set's config (masi run)")
    ap.add_argument("--name", default="ethucy", help="the shipped set (pretrained:<name>)")
    args = ap.parse_args()
    lines = compare(args.run, args.name)
    import torch

    made = json.loads((resolve(f"pretrained:{args.name}") / "card.json").read_text()).get("torch")
    if made and made != torch.__version__.split("+")[0]:
        print(
            f"note: torch {torch.__version__} here, the set was made with torch {made}: "
            "another version's kernels round differently, so weights may differ"
        )
    print("\n".join(lines))
    bad = sum(line.startswith("DIFFERS") for line in lines)
    print(f"{len(lines) - bad} of {len(lines)} files the same as pretrained:{args.name}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
