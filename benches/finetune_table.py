"""From scratch vs fine-tuned vs pretrained as it is, per scene of the single-scene benchmark.

    python benches/single_scene.py --out runs/single                     # from scratch
    python benches/single_scene.py --out runs/single_ft --init pretrained:ethucy --horizons 4.8
    python benches/finetune_table.py runs/single runs/single_ft --pretrained pretrained:ethucy

For every scene and cell of the fine-tuned runs (R, T_f), each framework's test score from
scratch / fine-tuned / pretrained (the shipped set on the same test windows, no training) /
baseline: μ(d_QTC) for F^QTC-4, F^QTC-6 and F^ts,1, the ego ADE (m) for F^ts; then, per
framework, on how many scenes fine-tuning is at or below from scratch (on the mean of the
scene's cells).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from single_scene import _entries  # the bench's own reader of a run's test entries

COLS = (
    ("QTC-4", "d_qtc_mean", "persist,1"),
    ("QTC-6", "d_qtc_mean", "persist,2"),
    ("ts,1", "d_qtc_mean", "cv,1"),
    ("ts,1", "ade_ego", "cv,1"),
)


def _pretrained_scores(run: Path, source: str) -> dict:
    """The shipped set's models on the fine-tuned run's test windows."""
    from masi_model.evaluation import evaluate
    from masi_model.pipeline.datasets import datasets
    from masi_model.pipeline.experiments import planned
    from masi_model.pretrained import resolve
    from masi_model.rundir import RunDir

    rd, shipped = RunDir(run), RunDir(resolve(source))
    cfg = rd.saved_config()
    roles = rd.load_scenes(cfg)
    out = {}
    for exp in planned(cfg, roles, rd.preprocess_record()):
        model = shipped.load_model(shipped.saved_config(), exp.key)
        for e in evaluate(model, datasets(cfg, roles, exp)["test"], batch_size=256):
            out[(e["framework"], exp.radius, round(exp.horizon_s, 3))] = e
    return out


def table(scratch: Path, tuned: Path, source: str) -> str:
    head = "| scene | R | T_f | " + " | ".join(
        f"{m} {k.replace('_mean', '').replace('d_qtc', 'd')} scratch / fine-tuned / pretrained / "
        f"baseline"
        for m, k, _ in COLS
    )
    rows = [head + " |", "|" + "---|" * (3 + len(COLS))]
    wins = {c: [0, 0] for c in COLS}
    for run in sorted(p for p in tuned.iterdir() if (p / "metrics.json").is_file()):
        a, b = _entries(scratch / run.name), _entries(run)
        pre = _pretrained_scores(run, source)
        sums = {c: [0.0, 0.0, 0] for c in COLS}  # scratch, fine-tuned, cells with both
        for cell in sorted({(r, h) for (_, r, h) in b}):
            texts = []
            for col in COLS:
                m, key, base = col
                vals = [d.get((m, *cell), {}).get(key) for d in (a, b, pre)]
                vals.append(b.get((base, *cell), {}).get(key))
                texts.append(" / ".join("–" if v is None else f"{v:.3f}" for v in vals))
                if None not in vals[:2]:
                    sums[col][0] += vals[0]
                    sums[col][1] += vals[1]
                    sums[col][2] += 1
            rows.append(
                f"| {run.name} | {cell[0]:g} m | {cell[1]:g} s | " + " | ".join(texts) + " |"
            )
        for col in COLS:
            if sums[col][2]:  # a scene with no cell in both runs is no comparison
                wins[col][0] += sums[col][1] <= sums[col][0]
                wins[col][1] += 1
    rows.append("")
    rows.append(
        "fine-tuned at or below from scratch (scenes): "
        + ", ".join(f"{m} {k}: {w} of {n}" for (m, k, _), (w, n) in wins.items())
    )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scratch", type=Path)
    ap.add_argument("tuned", type=Path)
    ap.add_argument("--pretrained", default="pretrained:ethucy")
    args = ap.parse_args()
    print(table(args.scratch, args.tuned, args.pretrained))


if __name__ == "__main__":
    main()
