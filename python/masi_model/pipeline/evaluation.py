"""Step 3, evaluate: the trained models and the baselines on the test split (and the
domain-shift scene); metrics.json and metrics.csv."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import RunConfig
from ..rundir import RunDir
from ..windows.build import limit
from . import samples as smp
from .datasets import datasets
from .experiments import Experiment, planned

#: The baselines scored beside each framework, on its own test data: constant velocity needs
#: coordinates (the ts data), QTC persistence runs on every framework's data.
BASELINES = {"QTC-4": ("persist,1",), "QTC-6": ("persist,2",), "ts": ("cv,1", "cv,2")}


def evaluate(cfg: RunConfig, out: Path) -> list[dict]:
    """Score the trained models and the baselines; write metrics.json and metrics.csv."""
    from ..evaluation import scoring as ev
    from ..evaluation.results import write_metrics
    from ..training.selection import is_its_baseline_at_zero

    run = RunDir(out)
    roles = run.load_scenes(cfg)
    e = cfg.evaluate
    results: list[dict] = []
    baseline_done: set[tuple] = set()
    fps = smp.run_fps(roles)
    for exp in planned(cfg, roles, run.preprocess_record()):
        ds = datasets(cfg, roles, exp)
        run.check_training_data(cfg, exp.key, record=False)
        model = run.load_model(cfg, exp.key)
        summary = (run.train_summary(exp.key) or {}).get("summary", {})
        train_time = summary.get("train_time_s")
        kept = summary.get("kept", "trained")
        for test_on in ("split", "shift"):
            test = ds.get("test" if test_on == "split" else "shift")
            if test is None:
                continue
            test = limit(test, int(e.max_samples), int(cfg.seed))
            entries = ev.evaluate(model, test, batch_size=int(e.batch_size), progress=True, fps=fps)
            if kept == "baseline" and is_its_baseline_at_zero(model):
                entries = _as_baseline(exp, test, int(e.batch_size), fps, entries)
            for entry in entries:
                entry.update(train_time_s=train_time, kept=kept)
            if e.baselines:
                entries += _baselines(exp, test, int(e.batch_size), baseline_done, test_on, fps)
            for entry in entries:
                entry.update(radius_m=exp.radius, horizon_s=exp.horizon_s, test_on=test_on)
            results.extend(entries)
    write_metrics(out, results, config_name=cfg.name, fps=fps)
    return results


def _as_baseline(
    exp: Experiment, test: Any, batch_size: int, fps: float, entries: list[dict]
) -> list[dict]:
    """A model whose selection kept its untrained baseline (its output layer zero: QTC
    persistence or constant velocity) is scored as that baseline: the network computes the
    same prediction in float32 (and, for F^ts, through the heading frame's rotation), and at
    QTC threshold 0 a rounding error can flip a "0" symbol."""
    from ..evaluation import scoring as ev
    from ..evaluation.baselines import ConstantVelocity, Persistence

    predictor = ConstantVelocity() if exp.framework == "ts" else Persistence()
    base = {b["framework"]: b for b in ev.evaluate(predictor, test, batch_size=batch_size, fps=fps)}
    prefix = {"ts": "cv", "QTC-4": "persist", "QTC-6": "persist"}[exp.framework]
    out = []
    for entry in entries:
        twin = base[f"{prefix},{entry['variant'][1]}"]
        keep = {k: entry[k] for k in ("framework", "latency_ms_per_sample", "latency_ms_per_batch")}
        out.append({**twin, **keep})
    return out


def _baselines(
    exp: Experiment, test: Any, batch_size: int, done: set, test_on: str, fps: float
) -> list[dict]:
    """The baselines of ``exp``'s framework not yet scored at its radius, horizon and test set."""
    from ..evaluation import scoring as ev
    from ..evaluation.baselines import ConstantVelocity, Persistence

    todo = [
        n for n in BASELINES[exp.framework] if (n, exp.radius, exp.horizon_s, test_on) not in done
    ]
    if not todo:
        return []
    predictor = ConstantVelocity() if exp.framework == "ts" else Persistence()
    entries = [
        b
        for b in ev.evaluate(predictor, test, batch_size=batch_size, fps=fps)
        if b["framework"] in todo
    ]
    done.update((b["framework"], exp.radius, exp.horizon_s, test_on) for b in entries)
    return entries
