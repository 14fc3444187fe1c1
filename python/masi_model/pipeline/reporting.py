"""Step 4, report: report.md (the paper's layout, notes on the baselines) and the figures."""

from __future__ import annotations

import json
from pathlib import Path

from ..checks import is_finite_number
from .experiments import planned
from .figures import figures, test_replay
from .rundir import RunDir

#: Each model's result and the baseline it must beat to be worth its training.
RIVALS = (("ts,1", "cv,1"), ("ts,2", "cv,2"), ("QTC-4", "persist,1"), ("QTC-6", "persist,2"))


def report(cfg: dict, out: Path) -> Path:
    """Write report.md and the plots from metrics.json (and the training logs)."""
    from ..report import write_report

    run = RunDir(out)
    if not run.metrics_file.is_file():
        raise FileNotFoundError(f"{out} has no metrics.json: run 'masi evaluate --out {out}' first")
    metrics = json.loads(run.metrics_file.read_text())
    results = metrics["results"]
    roles = run.load_scenes(cfg)
    exps = planned(cfg, roles, run.preprocess_record())
    plots = figures(cfg, run, roles, exps, results, float(metrics.get("fps") or 15.0))
    replays = test_replay(cfg, run, roles, exps)
    return write_report(
        out,
        results,
        title=cfg["name"],
        paper_table=cfg["report"]["paper_table"],
        notes=notes(cfg, results),
        plots=[str(p.relative_to(run.path)) for p in plots],
        replays=[str(p.relative_to(run.path)) for p in replays],
    )


def notes(cfg: dict, results: list[dict]) -> list[str]:
    """One line per model result: whether it beats its baseline; then the training budget."""
    lines = []
    for fw, base in RIVALS:
        for e in results:
            if e["framework"] != fw:
                continue
            match = [
                b
                for b in results
                if b["framework"] == base
                and b["radius_m"] == e["radius_m"]
                and b["horizon_s"] == e["horizon_s"]
                and b.get("test_on") == e.get("test_on")
            ]
            if (
                match
                and is_finite_number(e["d_qtc_mean"])
                and is_finite_number(match[0]["d_qtc_mean"])
            ):
                b = match[0]
                verdict = "beats" if e["d_qtc_mean"] < b["d_qtc_mean"] else "does NOT beat"
                lines.append(
                    f"{fw} {verdict} the {base} baseline at R = {e['radius_m']:g} m, "
                    f"T_f = {e['horizon_s']:g} s ({e.get('test_on')}): μ {e['d_qtc_mean']:.3f} vs "
                    f"{b['d_qtc_mean']:.3f}"
                )
    t = cfg["train"]
    lines.append(
        f"Budget: epochs {t['epochs'] or 'paper'}, batch {t['batch_size'] or 'paper'}, hidden "
        f"{t['hidden']}, max batches/epoch {t['max_batches_per_epoch'] or 'all'}; scale up with "
        "the config (configs/cafe_demo_full.toml)."
    )
    return lines
