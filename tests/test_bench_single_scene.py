"""The single-scene benchmark's ``--validation-only`` protocol: the file is cut to its first
90 % of time, and the cut file's chronological split puts its cuts at the original file's
80 %, 85 % and 90 % (so the test tenth is never read)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _cuts(fractions, total):
    """The chronological split's cut steps (as ``split_rows`` makes them)."""
    f_train, f_val, _ = fractions
    return (
        math.floor(round(f_train * total, 9)),
        math.floor(round((f_train + f_val) * total, 9)),
    )


def _steps(path: Path) -> int:
    """T of a scene file as the runs load it."""
    from masi_model.pipeline.scenes import load_scene_file

    return load_scene_file(path).tracks.shape[0]


def _check_cuts(bench, steps: int, kept: int) -> None:
    """The copy's chronological split cuts exactly where the full protocol's training part
    ends (80 %) and at the file's 85 %, and the copy ends before the test tenth (90 %)."""
    fractions = bench.validation_fractions(steps, kept)
    assert math.isclose(sum(fractions), 1.0)
    full_train_end = _cuts((0.8, 0.1, 0.1), steps)[0]
    assert _cuts(fractions, kept) == (full_train_end, math.floor(0.85 * steps))
    assert kept <= _cuts((0.8, 0.1, 0.1), steps)[1]  # the full protocol's test tenth unread


@pytest.mark.parametrize("steps", [1000, 1237, 360])
def test_first_part_keeps_the_first_90_percent_of_steps(tmp_path, steps, load_bench):
    bench = load_bench("single_scene")
    cut = math.floor(0.9 * steps)
    rows = [
        f"{10 * s + 780}\t{p:.1f}\t{s * 0.4:.2f}\t{p:.2f}"
        for s in range(steps)
        for p in (1, 2)
        if s != cut - 1  # nobody in the last step kept: the copy is one step shorter
    ]
    rows = [r for i, r in enumerate(rows) if i % 7 != 3]  # some agents missing in some frames
    src = tmp_path / "scene.txt"
    src.write_text("# frame id x y\n" + "\n".join(rows) + "\n")
    out, total, kept_steps = bench.first_part(src, tmp_path / "cut" / "scene.txt", 0.9)
    kept = np.loadtxt(out)
    whole = np.loadtxt(src)
    assert np.array_equal(kept, whole[(whole[:, 0] - 780) / 10 < cut])
    assert (total, kept_steps) == (steps, cut - 1) == (_steps(src), _steps(out))
    _check_cuts(bench, total, kept_steps)
    (tmp_path / "empty.txt").write_text("# nothing\n")
    with pytest.raises(ValueError, match="no rows"):
        bench.first_part(tmp_path / "empty.txt", tmp_path / "x.txt", 0.9)


def test_the_real_files_cut_where_the_full_protocol_does(tmp_path, load_bench):
    bench = load_bench("single_scene")
    root = bench.data_root() / "ethucy" / "all_data"
    if not root.is_dir():
        pytest.skip("no shared ETH/UCY data (MASI_SHARED_DATA)")
    for name in bench.SCENES:
        src = root / f"{name}.txt"
        out, total, kept = bench.first_part(src, tmp_path / f"{name}.txt", 0.9)
        assert (total, kept) == (_steps(src), _steps(out)), name
        _check_cuts(bench, total, kept)


def test_a_finished_run_of_other_settings_is_not_reused(tmp_path, load_bench):
    bench = load_bench("single_scene")
    from masi_model import config

    cfg = config.load(bench.CONFIG)
    run = tmp_path / "run"
    run.mkdir()
    from masi_model.config.toml_files import dumps_toml

    (run / "config.toml").write_text(dumps_toml(cfg))  # what a run saves
    assert bench._same_run(cfg, run)
    assert not bench._same_run(cfg.updated({"split": {"fractions": [0.7, 0.2, 0.1]}}), run)


def test_first_part_skips_indented_comments(tmp_path, load_bench):
    """A comment line that starts with spaces was read as a row ('#' is no frame number); the
    library's loader skips it, so the cut must too."""
    bench = load_bench("single_scene")
    src = tmp_path / "s.txt"
    src.write_text(
        "".join(f"{10 * f} 1 {f / 10} 0\n" for f in range(20)).replace("\n", "\n  # note\n", 1)
    )
    out, total, kept = bench.first_part(src, tmp_path / "cut.txt", 0.9)
    assert (total, kept) == (20, 18) and "#" not in out.read_text()


def test_finetune_table_counts_only_scenes_it_can_compare(tmp_path, load_bench, monkeypatch):
    """A scene whose two runs share no cell (a from-scratch run of other horizons) counted as
    fine-tuned at or below from scratch: 8 of 8 with nothing compared. It is left out now."""
    import json

    monkeypatch.syspath_prepend(str(ROOT / "benches"))
    table = load_bench("finetune_table")
    monkeypatch.setattr(table, "_pretrained_scores", lambda run, source: {})

    def run(folder, horizon, mu):
        folder.mkdir(parents=True)
        rows = [
            {"framework": fw, "radius_m": 1.2, "horizon_s": horizon, "d_qtc_mean": mu,
             "ade_ego": mu, "test_on": "split"}
            for fw in ("QTC-4", "QTC-6", "ts,1", "persist,1", "persist,2", "cv,1")
        ]  # fmt: skip
        (folder / "metrics.json").write_text(json.dumps({"results": rows}))

    run(tmp_path / "scratch" / "a", 3.2, 1.0)  # other horizon: nothing to compare
    run(tmp_path / "tuned" / "a", 4.8, 2.0)
    run(tmp_path / "scratch" / "b", 4.8, 1.0)  # compared: fine-tuning is worse
    run(tmp_path / "tuned" / "b", 4.8, 2.0)
    text = table.table(tmp_path / "scratch", tmp_path / "tuned", "pretrained:ethucy")
    assert "QTC-4 d_qtc_mean: 0 of 1" in text and "ts,1 ade_ego: 0 of 1" in text


def test_ethucy_table_refuses_runs_of_several_horizons(tmp_path, load_bench):
    """Its entries are keyed by (framework, R): a run of two T_f let one replace the other
    silently (a review's finding; every configs/ethucy_*.toml has one T_f)."""
    import json

    table = load_bench("ethucy_table")
    rows = [
        {"framework": "ts,1", "radius_m": 1.2, "horizon_s": h, "d_qtc_mean": 1.0}
        for h in (3.2, 4.8)
    ]
    (tmp_path / "metrics.json").write_text(json.dumps({"results": rows}))
    with pytest.raises(SystemExit, match="several T_f"):
        table._entries(tmp_path)
    (tmp_path / "metrics.json").write_text(json.dumps({"results": rows[:1]}))
    assert list(table._entries(tmp_path)) == [("ts,1", 1.2)]


def test_frameworks_and_seed_reach_the_run_config(tmp_path, load_bench, monkeypatch):
    bench = load_bench("single_scene")
    if not (bench.data_root() / "ethucy" / "all_data" / "biwi_hotel.txt").is_file():
        pytest.skip("no ../shared data")
    from masi_model.pipeline import running

    seen = {}
    monkeypatch.setattr(running, "run_all", lambda cfg, run: seen.update(cfg=cfg))
    bench.run_scene(
        "biwi_hotel", tmp_path, "chronological", frameworks=["ts"], seed=3, horizons=[4.8]
    )
    cfg = seen["cfg"]
    assert list(cfg.train.frameworks) == ["ts"] and cfg.seed == 3
    assert list(cfg.samples.horizons_s) == [4.8]
    bench.run_scene("biwi_hotel", tmp_path, "chronological")
    assert list(seen["cfg"].train.frameworks) == ["QTC-4", "QTC-6", "ts"]
    assert seen["cfg"].seed == 0
