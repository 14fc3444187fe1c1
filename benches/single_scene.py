"""The single-scene benchmark: each ETH/UCY file alone, split in time (the paper's protocol).

    python benches/single_scene.py --out runs/single            # all eight files
    python benches/single_scene.py --out runs/single --scenes biwi_eth uni_examples
    python benches/single_scene.py --out runs/single --table    # no training: the table
    python benches/single_scene.py --out runs/single --table --thresholds 0 0.02 0.05 0.1
    masi run --config configs/single_scene_pretrain.toml --out runs/single_pretrain
    python benches/single_scene.py --out runs/single_finetuned --init runs/single_pretrain
    python benches/single_scene.py --out runs/single_ft_ethucy --init pretrained:ethucy \
        --horizons 4.8                                       # the shipped set's T_f only
    python benches/single_scene.py --out runs/single_ft_lr2 --init pretrained:ethucy \
        --horizons 4.8 --lr 2e-4                             # fine-tuning at a tenth of the rate
    python benches/single_scene.py --out runs/single_val --validation-only   # for decisions

Every scene runs ``configs/single_scene.toml`` with ``scene.path`` set to the file (first 80 %
of its time for training, 10 % validation, last 10 % test; ``--split random`` for the paper's
random 80/10/10 split) into ``OUT/<scene>``, a finished run being reused.
``--validation-only`` is the protocol for choosing between variants without the test tenth:
each file cut to its first 90 % of time (a copy in ``OUT/_scenes``), training on the same 80 %,
selection on 80-85 % and the "test" scores on 85-90 %. ``--init RUN``
fine-tunes every experiment from the same experiment of a run directory (``train.init``), e.g.
the pretraining on all eight files' training parts (``configs/single_scene_pretrain.toml``).
The table (stdout and ``OUT/table.md``) has one row per (scene, R, T_f) cell: each learned
framework beside its baseline on the test split, the better of each pair in bold, the kept
epoch of each model (0: the baseline or the init checkpoint; "×0.5": F^ts's epoch with its
output layer shrunk, ``train.shrink``), then how many of the cells each
framework wins, ties and loses. ``--thresholds`` scores the finished runs' F^ts models and the
baselines again with the true labels, persistence and the labels of predicted coordinates all
made at each QTC threshold (F^ts predicts coordinates, so it needs no retraining for that).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "single_scene.toml"
SCENES = (
    "biwi_eth",
    "biwi_hotel",
    "students001",
    "students003",
    "uni_examples",
    "crowds_zara01",
    "crowds_zara02",
    "crowds_zara03",
)
#: (model, baseline, key) of each column.
PAIRS = (
    ("QTC-4", "persist,1", "d_qtc_mean"),
    ("QTC-6", "persist,2", "d_qtc_mean"),
    ("ts,1", "cv,1", "d_qtc_mean"),
    ("ts,2", "cv,2", "d_qtc_mean"),
    ("ts,1", "cv,1", "ade_ego"),
)
HEADER = (
    "| scene | R | T_f | QTC-4 / persist,1 | QTC-6 / persist,2 | ts,1 / cv,1 | ts,2 / cv,2 | "
    "ego ADE ts / cv (m) | kept epoch QTC-4, QTC-6, ts |"
)


def data_root() -> Path:
    """``$MASI_SHARED_DATA`` or the sibling ``../shared/data`` of the repository."""
    import os

    env = os.environ.get("MASI_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


#: ``--validation-only``: where its parts end, as fractions of each file's time: training,
#: selection, the "test" scores (the full protocol's test tenth starts at the last).
VALIDATION_ONLY = (0.8, 0.85, 0.9)


def _cut(fraction: float, steps: int) -> int:
    """The step a fraction of ``steps`` ends at, as the chronological split counts it."""
    return math.floor(round(fraction * steps, 9))


def first_part(path: Path, out: Path, fraction: float) -> tuple[Path, int, int]:
    """A copy of an ETH/UCY file (frame, id, x, y rows; ``#`` comments skipped) at ``out``
    holding the rows of its first ``fraction`` of steps: step s = (frame - first) / interval
    kept while s < floor(fraction * T), T the file's steps, as the chronological split counts
    them. Returns (``out``, T, the copy's steps: its last kept step + 1)."""
    from masi_fast.atomic import write_text

    lines = [ln for ln in path.read_text().splitlines() if ln.strip()[:1] not in ("", "#")]
    if not lines:
        raise ValueError(f"{path}: no rows (frame, id, x, y) to cut")
    try:
        frame_of = [float(ln.split()[0]) for ln in lines]
    except ValueError as e:
        raise ValueError(f"{path}: a row whose first column is not a frame number ({e})") from e
    frames = sorted(set(frame_of))
    interval = min((b - a for a, b in zip(frames, frames[1:])), default=1.0)
    step_of = [round((f - frames[0]) / interval) for f in frame_of]
    steps = max(step_of) + 1
    cut = _cut(fraction, steps)
    kept = [ln for ln, s in zip(lines, step_of) if s < cut]
    if not kept:
        raise ValueError(f"{path}: nothing in its first {fraction:g} of time")
    write_text(out, "\n".join(kept) + "\n")
    return out, steps, max(s for s in step_of if s < cut) + 1


def validation_fractions(steps: int, kept: int) -> list[float]:
    """The split fractions of a copy of ``kept`` steps (of a file of ``steps``) that put its
    cuts at the file's own 80 % and 85 % steps exactly: the same training part as the full
    protocol (``_cut(0.8, steps)``), selection up to ``_cut(0.85, steps)``, the rest scored."""
    c1, c2 = _cut(VALIDATION_ONLY[0], steps), _cut(VALIDATION_ONLY[1], steps)
    if not c1 <= c2 < kept:
        raise ValueError(f"a copy of {kept} of {steps} steps has no part after step {c2}")
    return [c1 / kept, (c2 - c1) / kept, (kept - c2) / kept]


def _same_run(cfg, run: Path) -> bool:
    """Whether the finished run in ``run`` was made with ``cfg`` (its saved config.toml): a
    run of another protocol (``--validation-only`` or not, another init) is never reused."""
    from masi_model import config

    saved = config.load(run / "config.toml").to_dict()
    want = cfg.to_dict()
    for d in (saved, want):
        d["scene"]["path"] = str(Path(d["scene"]["path"]).resolve())
    return saved == want


def run_scene(
    name: str,
    out: Path,
    split: str,
    init: str | None = None,
    horizons: list[float] | None = None,
    lr: float | None = None,
    validation_only: bool = False,
    frameworks: list[str] | None = None,
    seed: int | None = None,
    own_frame: bool | None = None,
) -> Path:
    from masi_model import config
    from masi_model.pipeline.running import run_all

    path = data_root() / "ethucy" / "all_data" / f"{name}.txt"
    if not path.is_file():
        sys.exit(f"{path} not found: set MASI_SHARED_DATA to the folder holding ethucy/")
    base = config.load(CONFIG)
    changes: dict = {
        "name": f"single scene: {name}",
        "scene": {"path": str(path)},
        "split": {"how": split},
    }
    if validation_only:  # the test tenth is never read
        cut, steps, kept = first_part(path, out / "_scenes" / f"{name}.txt", VALIDATION_ONLY[2])
        changes["scene"] = {"path": str(cut.resolve())}
        changes["split"]["fractions"] = validation_fractions(steps, kept)
    train: dict = {}
    if init is not None:  # a run directory, or a shipped set "pretrained:<name>"
        train["init"] = init if init.startswith("pretrained:") else str(Path(init).resolve())
    if lr is not None:
        train["lr"] = lr
    if frameworks:
        train["frameworks"] = list(frameworks)
    if own_frame is not None:
        train["own_frame"] = own_frame
    if train:
        changes["train"] = train
    if seed is not None:
        changes["seed"] = seed
    if horizons:
        changes["samples"] = {"horizons_s": [float(h) for h in horizons]}
    cfg = base.updated(changes)
    run = out / name
    if (run / "metrics.json").is_file():
        if not _same_run(cfg, run):
            sys.exit(
                f"{run} holds a finished run of other settings (another protocol, init or "
                "horizons): choose another --out"
            )
    else:
        run_all(cfg, run)
    return run


def _entries(run: Path) -> dict[tuple[str, float, float], dict]:
    data = json.loads((run / "metrics.json").read_text())
    return {
        (e["framework"], float(e["radius_m"]), round(float(e["horizon_s"]), 3)): e
        for e in data["results"]
        if e.get("test_on", "split") == "split"
    }


def _kept(run: Path, key: str) -> str:
    """The kept epoch of an experiment (0 = the untrained model, its baseline; "v" = the
    untrained model with the velocity skip alone: the QTC states of constant velocity;
    "10×0.5" = epoch 10 with its output layer shrunk by 0.5, ``train.shrink``)."""
    path = run / "train" / key / "train_metrics.json"
    if not path.is_file():
        return "–"
    summary = json.loads(path.read_text())["summary"]
    if summary.get("kept") == "velocity":
        return "v"
    shrink = float(summary.get("shrink", 1.0))
    return str(summary["best_epoch"]) + (f"×{shrink:g}" if shrink != 1.0 else "")


def _pair(a: float | None, b: float | None) -> tuple[str, int]:
    """The cell text and -1 / 0 / 1 for model better / tie / worse."""
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return "–", 0
    left, right = f"{a:.3f}", f"{b:.3f}"
    if a < b:
        return f"**{left}** / {right}", -1
    if b < a:
        return f"{left} / **{right}**", 1
    return f"{left} / {right}", 0


def table(runs: list[Path]) -> str:
    rows = [HEADER, "|" + "---|" * 9]
    tally = {p: [0, 0, 0, 0] for p in PAIRS}  # wins, ties, losses, losses by > 2 %
    for run in runs:
        entries = _entries(run)
        cells = sorted({(r, h) for (_, r, h) in entries})
        for radius, horizon in cells:
            texts = []
            for pair in PAIRS:
                model, base, key = pair
                a = entries.get((model, radius, horizon), {}).get(key)
                b = entries.get((base, radius, horizon), {}).get(key)
                text, sign = _pair(a, b)
                texts.append(text)
                if text != "–":
                    tally[pair][{-1: 0, 0: 1, 1: 2}[sign]] += 1
                    tally[pair][3] += int(sign > 0 and a > 1.02 * b)
            keys = [f"{fw}_R{radius:g}_T{horizon:g}" for fw in ("qtc4", "qtc6", "ts")]
            kept = ", ".join(_kept(run, k) for k in keys)
            rows.append(
                f"| {run.name} | {radius:g} m | {horizon:g} s | "
                + " | ".join(texts)
                + f" | {kept} |"
            )
    summary = ["", "| | " + " | ".join(f"{m} / {b} ({k})" for m, b, k in PAIRS) + " |"]
    summary.append("|" + "---|" * (len(PAIRS) + 1))
    summary.append(
        "| below / equal / above (> 2 % above) | "
        + " | ".join(f"{w} / {t} / {lo} ({big})" for w, t, lo, big in tally.values())
        + " |"
    )
    return "\n".join(rows + summary)


def rescore(runs: list[Path], thresholds: list[float]) -> str:
    """F^ts, constant velocity and persistence on each run's test split, every label made at
    each ``samples.threshold`` (μ(d_QTC), summed over the runs' cells per threshold)."""
    from masi_model.evaluation import evaluate
    from masi_model.evaluation.baselines import ConstantVelocity, Persistence
    from masi_model.pipeline import saved_config
    from masi_model.pipeline.datasets import datasets
    from masi_model.pipeline.evaluation import scored_as_baseline
    from masi_model.pipeline.experiments import planned
    from masi_model.rundir import RunDir
    from masi_model.training import load_model
    from masi_model.training.selection import is_its_baseline_at_zero

    names = ("ts,1", "cv,1", "persist,1", "ts,2", "cv,2", "persist,2")
    sums = {t: dict.fromkeys(names, 0.0) for t in thresholds}
    wins = {t: [0, 0] for t in thresholds}  # cells where ts,1 < cv,1 and ts,1 < persist,1
    cells = 0
    for path in runs:
        run = RunDir(path)
        base = saved_config(path)
        roles = run.load_scenes(base)
        for exp in planned(base, roles, run.preprocess_record()):
            if exp.framework != "ts":
                continue
            cells += 1
            model = load_model(run.best_checkpoint(exp.key))
            summary = (run.train_summary(exp.key) or {}).get("summary", {})
            # a kept baseline is scored as the baseline, as the evaluation does
            baseline = summary.get("kept") == "baseline" and is_its_baseline_at_zero(model)
            for t in thresholds:
                cfg = base.updated({"samples": {"threshold": float(t)}})
                test = datasets(cfg, roles, exp)["test"]
                ours, cv, persist = (
                    evaluate(p, test, batch_size=256, device="cpu")
                    for p in (model, ConstantVelocity(), Persistence())
                )
                if baseline:
                    ours = scored_as_baseline(ours, cv)
                got = {e["framework"]: e["d_qtc_mean"] for e in ours + cv + persist}
                for name in names:
                    sums[t][name] += got[name]
                wins[t][0] += int(got["ts,1"] < got["cv,1"])
                wins[t][1] += int(got["ts,1"] < got["persist,1"])
    head = "| threshold (m) | " + " | ".join(names) + " | ts,1 below cv,1 / persist,1 |"
    rows = [head, "|" + "---|" * (len(names) + 2)]
    for t in thresholds:
        mean = " | ".join(f"{sums[t][n] / max(cells, 1):.3f}" for n in names)
        rows.append(f"| {t:g} | {mean} | {wins[t][0]} / {wins[t][1]} of {cells} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "single")
    ap.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES))
    ap.add_argument("--split", choices=("chronological", "random"), default="chronological")
    ap.add_argument(
        "--init", help="fine-tune from this run directory's models, or 'pretrained:<name>'"
    )
    ap.add_argument(
        "--horizons",
        type=float,
        nargs="+",
        help="only these T_f (s), e.g. 4.8 for pretrained:ethucy",
    )
    ap.add_argument(
        "--frameworks",
        nargs="+",
        choices=("QTC-4", "QTC-6", "ts"),
        help="train only these (default the config's: all three)",
    )
    ap.add_argument("--seed", type=int, help="the run's seed (default the config's: 0)")
    ap.add_argument("--lr", type=float, help="train.lr (default the config's: masi's 2e-3)")
    ap.add_argument(
        "--no-own-frame",
        action="store_true",
        help="train.own_frame = false: F^ts's strangers scored (and selected) with the "
        "cluster's joint prediction",
    )
    ap.add_argument(
        "--table",
        action="store_true",
        help="no training: the table of finished runs (printed, and written to OUT/table.md)",
    )
    ap.add_argument(
        "--validation-only",
        action="store_true",
        help="train on 0-80 %%, select on 80-85 %%, score on 85-90 %% of each file's time",
    )
    ap.add_argument(
        "--thresholds", type=float, nargs="+", help="also rescore at these QTC thresholds (m)"
    )
    args = ap.parse_args(argv)
    if args.validation_only and args.split != "chronological":
        ap.error("--validation-only cuts each file in time: it needs --split chronological")
    runs = []
    for name in args.scenes:
        run = args.out / name
        if not args.table:
            run = run_scene(
                name,
                args.out,
                args.split,
                args.init,
                args.horizons,
                args.lr,
                args.validation_only,
                args.frameworks,
                args.seed,
                False if args.no_own_frame else None,
            )
        if (run / "metrics.json").is_file():
            runs.append(run)
    text = table(runs)
    print(text)
    from masi_fast.atomic import write_text

    if runs:
        write_text(args.out / "table.md", text + "\n")
    if args.thresholds and runs:
        text = rescore(runs, args.thresholds)
        print()
        print(text)
        write_text(args.out / "thresholds.md", text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
