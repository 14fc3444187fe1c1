"""Step 4, report: report.md (the paper's layout, notes on the baselines) and the figures."""

from __future__ import annotations

from pathlib import Path

from masi_fast.arguments import is_finite_number

from ..config import RunConfig
from ..frameworks import BASELINE_OF
from ..rundir import RunDir, read_record
from .experiments import planned
from .figures import figures, test_replay


def report(cfg: RunConfig, out: Path) -> Path:
    """Write report.md and the plots from metrics.json (and the training logs)."""
    from ..evaluation.results import write_report

    run = RunDir(out)
    metrics = _metrics(run)
    results = metrics["results"]
    roles = run.load_scenes(cfg)
    exps = planned(cfg, roles, run.preprocess_record())
    plots = figures(cfg, run, roles, exps, results, float(metrics.get("fps") or 15.0))
    replays = test_replay(cfg, run, roles, exps) if cfg.report.replay else []
    return write_report(
        out,
        results,
        title=cfg.name,
        paper_table=cfg.report.paper_table,
        notes=notes(cfg, results),
        plots=[str(p.relative_to(run.path)) for p in plots],
        replays=[str(p.relative_to(run.path)) for p in replays],
    )


#: The keys of a result that the report reads (evaluate writes them in every one).
RESULT_KEYS = ("framework", "radius_m", "horizon_s", "d_qtc_mean", "d_qtc_std")


def _metrics(run: RunDir) -> dict:
    """metrics.json, refused with what to do when it is missing or damaged."""
    path = run.metrics_file
    evaluate = f"run 'masi evaluate --out {run.path}'"
    if not path.is_file():
        raise FileNotFoundError(f"{run.path} has no metrics.json: {evaluate} first")
    rewrite = f"{evaluate} to rewrite it"
    metrics = read_record(path, rewrite, {"results": list}, {"fps": float})
    for i, entry in enumerate(metrics["results"]):
        missing = [k for k in RESULT_KEYS if not isinstance(entry, dict) or k not in entry]
        if missing:
            raise ValueError(
                f"{path} is damaged (result {i} has no {', '.join(map(repr, missing))}): {rewrite}"
            )
    return metrics


def notes(cfg: RunConfig, results: list[dict]) -> list[str]:
    """One line per model result: whether it beats its baseline (and, when it does not, the
    evidence of why); then the training budget."""
    lines = []
    for fw, base in BASELINE_OF.items():
        for e in results:
            b = _rival(results, e, base) if e["framework"] == fw else None
            if b is None:
                continue
            diff = e["d_qtc_mean"] - b["d_qtc_mean"]
            verdict = (
                "beats" if diff < -1e-12 else ("ties with" if diff <= 1e-12 else "does NOT beat")
            )
            line = (
                f"{fw} {verdict} the {base} baseline at R = {e['radius_m']:g} m, "
                f"T_f = {e['horizon_s']:g} s ({e.get('test_on')}): μ {e['d_qtc_mean']:.3f} vs "
                f"{b['d_qtc_mean']:.3f}"
            )
            if verdict != "beats":
                line += _why(e, b)
            if fw == "ts,1" and is_finite_number(e.get("ade_ego")):
                line += (
                    f"; ego ADE / FDE {e['ade_ego']:.3f} / {e['fde_ego']:.3f} m vs "
                    f"{b['ade_ego']:.3f} / {b['fde_ego']:.3f} m"
                )
            lines.append(line)
    lines.append(_budget(cfg))
    return lines


def _rival(results: list[dict], e: dict, base: str) -> dict | None:
    """The ``base`` entry of the same radius, horizon and test set as ``e`` (scores finite)."""
    for b in results:
        if (
            b["framework"] == base
            and b["radius_m"] == e["radius_m"]
            and b["horizon_s"] == e["horizon_s"]
            and b.get("test_on") == e.get("test_on")
            and is_finite_number(e["d_qtc_mean"])
            and is_finite_number(b["d_qtc_mean"])
        ):
            return b
    return None


def _why(e: dict, b: dict) -> str:
    """The evidence behind a model that does not beat its baseline."""
    if e.get("kept") == "velocity":
        return (
            " -- the model selection kept the untrained model with the velocity skip alone "
            "(the QTC states of constant velocity): no trained epoch beat it on the validation "
            "windows by the selection's margin"
        )
    if e.get("kept") == "baseline":
        return (
            " -- the model selection kept the untrained model, which is this baseline: no "
            "trained epoch beat it on the validation windows by the selection's margin"
        )
    if b["framework"].startswith("persist") and is_finite_number(b.get("accuracy")):
        return (
            f" -- the last observed state is still the true one for {b['accuracy']:.0%} of the "
            f"{b['labels']} test labels, and the network ({e['accuracy']:.0%} exact) has not "
            "learned to call the changes better than 'no change' within this budget"
        )
    if is_finite_number(e.get("d_qtc_masked_mean")) and is_finite_number(
        b.get("d_qtc_masked_mean")
    ):
        return (
            f" -- masked μ {e['d_qtc_masked_mean']:.3f} vs {b['d_qtc_masked_mean']:.3f} (only "
            "where the true member is inside the cluster)"
        )
    return ""


def _budget(cfg: RunConfig) -> str:
    t = cfg.train
    line = (
        f"Training: preset {t.preset}; epochs {t.epochs or 'of the preset'}, batch "
        f"{t.batch_size or 'of the preset'}, hidden {t.hidden}, max batches/epoch "
        f"{t.max_batches_per_epoch or 'all'}"
    )
    if cfg.scene.source == "simulate":
        line += "; scale up with configs/cafe_demo_full.toml"
    return line + "."
