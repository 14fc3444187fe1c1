"""report.md and metrics files from a list of results."""

from __future__ import annotations

import csv
import json

import pytest

from masi_model.evaluation.results import markdown_table, write_metrics, write_report


def _entry(fw, mu, sd, radius=1.2, horizon=3.2):
    return {
        "framework": fw,
        "horizon_s": horizon,
        "radius_m": radius,
        "d_qtc_mean": mu,
        "d_qtc_std": sd,
        "d_qtc_masked_mean": mu / 2,
        "samples": 10,
    }


def test_best_is_bold_and_paper_numbers_beside():
    res = [_entry("QTC-4", 7.0, 4.0), _entry("ts,1", 0.5, 0.3), _entry("cv,1", 0.6, 0.2)]
    table = markdown_table(res, paper_table="table1")
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    assert "**0.500** [0.464]" in rows["F^ts,1 (3.2 s)"]
    assert "**0.200**" in rows["const. velocity, C1 (3.2 s)"]
    assert "7.000 [7.545]" in rows["F^QTC-4 (3.2 s)"]
    assert "**" not in rows["F^QTC-4 (3.2 s)"]


def test_metrics_files_agree(tmp_path):
    res = [_entry("ts,2", 0.7, 0.1, radius=3.7), _entry("ts,1", 0.5, 0.3)]
    write_metrics(tmp_path, res, config_name="t")
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert [e["framework"] for e in data["results"]] == ["ts,1", "ts,2"]
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["d_qtc_mean"]) for r in rows] == [0.5, 0.7]
    path = write_report(tmp_path, data["results"], title="T", notes=["n1"], plots=["plots/a.png"])
    text = path.read_text()
    assert "# T" in text and "- n1" in text and "![a](plots/a.png)" in text
    assert "R = 3.7 m" in text


def test_notes_say_beats_ties_or_not_and_why():
    from masi_model import config
    from masi_model.pipeline.reporting import notes

    def entry(fw, mu, **kw):
        base = {"framework": fw, "radius_m": 1.2, "horizon_s": 3.2, "test_on": "split"}
        return {**base, "d_qtc_mean": mu, "accuracy": 0.5, "labels": 100, **kw}

    results = [
        entry("ts,1", 1.0, ade_ego=0.3, fde_ego=0.6, d_qtc_masked_mean=2.0),
        entry("cv,1", 1.5, ade_ego=0.4, fde_ego=0.8, d_qtc_masked_mean=2.5),
        entry("ts,2", 2.0, d_qtc_masked_mean=3.0),
        entry("cv,2", 1.9, d_qtc_masked_mean=2.0),
        entry("QTC-4", 2.0),
        entry("persist,1", 2.0, accuracy=0.91),
    ]
    cfg = config.resolve({"train": {"epochs": 2}})
    lines = notes(cfg, results)
    assert lines[0].startswith("ts,1 beats the cv,1 baseline") and "ego ADE / FDE 0.300" in lines[0]
    assert (
        lines[1].startswith("ts,2 does NOT beat the cv,2") and "masked μ 3.000 vs 2.000" in lines[1]
    )
    assert lines[2].startswith("QTC-4 ties with the persist,1") and "91% of the 100" in lines[2]
    kept = [e if e["framework"] != "QTC-4" else {**e, "kept": "baseline"} for e in results]
    line = notes(cfg, kept)[2]
    assert line.startswith("QTC-4 ties with") and "kept the untrained model" in line
    assert lines[-1] == (
        "Training: preset masi; epochs 2, batch of the preset, hidden 64, max batches/epoch "
        "all; scale up with configs/cafe_demo_full.toml."  # the simulated café (the default)
    )


def test_paper_tables_put_the_in_domain_split_first_and_table1_only_there():
    """Table II's first column is the in-domain 10 % split ("shift" sorted before "split" as a
    string); Table I's published numbers are the café's own test split, not a domain shift."""
    res = [
        {
            "framework": f,
            "horizon_s": 3.2,
            "radius_m": 1.2,
            "test_on": t,
            "d_qtc_mean": 1.0,
            "d_qtc_std": 2.0,
        }
        for f in ("QTC-6", "ts,1")
        for t in ("shift", "split")
    ]
    header = markdown_table(res, paper_table="table2").splitlines()[0]
    assert header.index("test split") < header.index("domain shift")
    row = markdown_table(res, paper_table="table1").splitlines()[2]
    assert row.count("[") == 2  # mu and sigma of the split column only


def test_plots_of_nothing_are_refused_clearly(tmp_path):
    """An empty list of results (or of training logs) is refused naming it, before any file
    is made (matplotlib's own error was about a figure of 0 columns)."""
    pytest.importorskip("matplotlib")
    from masi_model import plots

    with pytest.raises(ValueError, match="results is empty"):
        plots.dqtc_per_step([], 2.5, tmp_path / "a.png")
    with pytest.raises(ValueError, match="histories is empty"):
        plots.training_curves({}, tmp_path / "b.png")
    assert not list(tmp_path.iterdir())
