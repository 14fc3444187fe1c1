"""Step 3, evaluate: the trained models and the baselines on the test split (and the
domain-shift scene); metrics.json and metrics.csv."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import RunConfig
from ..frameworks import BASELINE_OF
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
        kept, shrink = summary.get("kept", "trained"), summary.get("shrink", 1.0)
        for test_on in ("split", "shift"):
            test = ds.get("test" if test_on == "split" else "shift")
            if test is None:
                continue
            test = limit(test, int(e.max_samples), int(cfg.seed))
            batch = int(e.batch_size)
            entries = ev.evaluate(model, test, batch_size=batch, progress=True, fps=fps)
            twin = kept == "baseline" and is_its_baseline_at_zero(model)
            base = []  # the baseline's entries on this test set, scored once
            if twin or e.baselines:
                base = ev.evaluate(baseline_of(exp), test, batch_size=batch, fps=fps)
            if twin:
                entries = scored_as_baseline(entries, base)
            for entry in entries:
                entry.update(train_time_s=train_time, kept=kept, shrink=shrink)
            if e.baselines:
                entries += _new_baselines(exp, base, baseline_done, test_on)
            for entry in entries:
                entry.update(radius_m=exp.radius, horizon_s=exp.horizon_s, test_on=test_on)
            results.extend(entries)
    write_metrics(out, results, config_name=cfg.name, fps=fps)
    return results


def baseline_of(exp: Experiment) -> Any:
    """The baseline an experiment's model is scored beside (and starts as)."""
    from ..evaluation.baselines import ConstantVelocity, Persistence

    return ConstantVelocity() if exp.framework == "ts" else Persistence()


def scored_as_baseline(entries: list[dict], baseline: list[dict]) -> list[dict]:
    """The entries of a model whose selection kept its untrained baseline (its output layer
    zero: QTC persistence or constant velocity), scored as that baseline (``baseline``: its
    entries on the same test set): the network computes the same prediction in float32 (and,
    for F^ts, through the heading frame's rotation), and at QTC threshold 0 a rounding error
    can flip a "0" symbol. The names and the network's latencies stay the model's."""
    by_name = {b["framework"]: b for b in baseline}
    out = []
    for entry in entries:
        keep = {k: entry[k] for k in ("framework", "latency_ms_per_sample", "latency_ms_per_batch")}
        out.append({**by_name[BASELINE_OF[entry["framework"]]], **keep})
    return out


def _new_baselines(exp: Experiment, entries: list[dict], done: set, test_on: str) -> list[dict]:
    """The baselines of ``exp``'s framework (among ``entries``) not yet reported at its
    radius, horizon and test set."""
    todo = [
        n for n in BASELINES[exp.framework] if (n, exp.radius, exp.horizon_s, test_on) not in done
    ]
    new = [b for b in entries if b["framework"] in todo]
    done.update((b["framework"], exp.radius, exp.horizon_s, test_on) for b in new)
    return new
