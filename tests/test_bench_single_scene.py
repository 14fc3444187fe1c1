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
