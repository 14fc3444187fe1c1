"""Edges of report and replay: damaged run files are one error naming the file and the command
that rewrites it; replay durations that leave no picture are refused; the replay command's
errors name its flags (--every, --start, --duration, --radius, --fps), and --fps for a run's
models (which predict at the run's rate) is refused instead of ignored."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

import masi_fast
from masi_model.cli import main
from masi_model.rundir import RunDir

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TRUNCATED = '{\n  "results": [\n    {\n      "framework": "ts,1",\n      "radius_m": 1.2\n'


def _run(tmp_path, **files: str):
    """A run directory holding an empty config.toml (all defaults) and ``files``."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("")
    for name, text in files.items():
        (run / name.replace("__", "/")).write_text(text)
    return run


@pytest.mark.parametrize(
    "text, problem",
    [
        (TRUNCATED, "not JSON"),
        ('{"fps": 5}', "'results'"),
        ('{"results": 3}', "'results'"),
        ("[1, 2]", "not a JSON object"),
        ('{"results": [{"framework": "ts,1"}]}', "'radius_m'"),
    ],
)
def test_report_of_a_damaged_metrics_json_says_evaluate(tmp_path, capsys, text, problem):
    run = _run(tmp_path, **{"metrics.json": text})
    assert main(["report", "--out", str(run)]) == 1
    err = capsys.readouterr().err
    assert f"{run / 'metrics.json'} is damaged" in err and problem in err
    assert f"run 'masi evaluate --out {run}'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 2  # + MASI_DEBUG hint


@pytest.mark.parametrize("text", [TRUNCATED, "[]", '{"fps": 15}', '{"fps": 15, "experiments": 1}'])
def test_a_damaged_preprocess_json_names_it_and_preprocess(tmp_path, capsys, text):
    run = _run(tmp_path, **{"preprocess.json": text})
    with pytest.raises(ValueError, match="preprocess.json is damaged") as got:
        RunDir(run).preprocess_record()
    assert "masi preprocess --config FILE --out" in str(got.value)
    assert main(["evaluate", "--out", str(run)]) == 1  # load_scenes reads it first
    err = capsys.readouterr().err
    assert "preprocess.json is damaged" in err and "Traceback" not in err


def test_missing_run_records_are_still_none(tmp_path):
    run = RunDir(tmp_path)
    assert run.preprocess_record() is None
    assert run.train_summary("ts_R1.2_T3.2") is None


@pytest.mark.parametrize(
    "text", [TRUNCATED, '"x"', '{"summary": 3}', '{"summary": {}, "epochs": 1}']
)
def test_a_damaged_train_metrics_json_names_it_and_train(tmp_path, text):
    run = RunDir(tmp_path)
    run.train_dir("ts_R1.2_T3.2").mkdir(parents=True)
    (run.train_dir("ts_R1.2_T3.2") / "train_metrics.json").write_text(text)
    with pytest.raises(ValueError, match="train_metrics.json is damaged") as got:
        run.train_summary("ts_R1.2_T3.2")
    assert f"masi train --out {tmp_path}" in str(got.value)
    assert str(run.train_dir("ts_R1.2_T3.2")) in str(got.value)  # what to delete


# --- write_replay ---------------------------------------------------------------------------
def _replay(tmp_path):
    from masi_model.replay import replay
    from masi_model.stream import Predictor

    steps = 30
    tracks = np.stack(
        [
            np.stack([np.linspace(0, 3, steps), np.full(steps, 1.0)], axis=1),
            np.stack([np.linspace(3, 0, steps), np.full(steps, 1.5)], axis=1),
        ],
        axis=1,
    )
    scene = masi_fast.Scene(tracks, ["a", "b"], ["person", "person"], 10.0, name="two")
    cv = Predictor.constant_velocity(fps=10.0, radius=2.0, history=4, horizon_s=0.6, n_members=3)
    return replay(scene, cv, tmp_path / "r.html", duration_s=2.0, every=2, progress=False)


@pytest.mark.parametrize("suffix", [".gif", ".html"])
def test_write_replay_refuses_durations_that_leave_no_picture(tmp_path, suffix):
    from masi_model.replay import write_replay

    result = _replay(tmp_path)
    out = tmp_path / f"x{suffix}"
    for bad in (0, 0.0, -5, float("nan"), float("inf"), "1"):
        with pytest.raises(ValueError, match="duration_s must be a finite number of seconds"):
            write_replay(result, out, duration_s=bad, progress=False)  # 0: was StopIteration
    with pytest.raises(ValueError, match="has no pictures to write"):
        write_replay(dataclasses.replace(result, pictures=[]), out, progress=False)
    assert not out.exists()
    part = write_replay(result, out, duration_s=0.05, progress=False)  # the first picture only
    assert part.frames == 1 and out.is_file()


# --- the replay command -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "flags, said",
    [
        (["--every", "0"], "argument --every: must be an integer >= 1, got 0"),
        (["--start", "-1"], "argument --start: must be a finite number of seconds >= 0"),
        (["--start", "inf"], "argument --start: must be a finite number of seconds >= 0"),
        (["--duration", "nan"], "argument --duration: must be a finite number of seconds > 0"),
        (["--duration", "0"], "argument --duration: must be a finite number of seconds > 0"),
    ],
)
def test_replay_flags_are_checked_by_their_names(tmp_path, capsys, flags, said):
    cv = ["--model", "cv", "--fps", "10", "--radius", "2", "--out", str(tmp_path / "r.gif")]
    with pytest.raises(SystemExit) as done:
        main(["replay", str(tmp_path / "s.npz"), *cv, *flags])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert said in err
    assert "every must" not in err and "_s must" not in err


def test_replay_of_a_bare_checkpoint_asks_for_radius_and_fps(quick_demo, tmp_path, capsys):
    scene = str(quick_demo / "scenes" / "all_0.npz")
    loose = shutil.copy(quick_demo / "train" / "ts_R3.7_T3.2" / "checkpoints" / "best.pt", tmp_path)
    args = ["replay", scene, "--model", str(loose), "--out", str(tmp_path / "r.html")]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "is a checkpoint outside a run directory: give --radius and --fps" in err
    assert "radius=" not in err
    assert main([*args, "--radius", "3.7"]) == 1
    assert "give --fps (" in capsys.readouterr().err
    assert main([*args, "--radius", "3.7", "--fps", "15", "--duration", "0.5"]) == 0


def test_replay_refuses_fps_for_a_run(quick_demo, tmp_path, capsys):
    scene = str(quick_demo / "scenes" / "all_0.npz")
    ckpt = quick_demo / "train" / "ts_R3.7_T3.2" / "checkpoints" / "best.pt"
    out = tmp_path / "r.html"
    for model in (quick_demo, ckpt):  # was: silently re-timed / ignored
        assert main(["replay", scene, "--model", str(model), "--out", str(out), "--fps", "10"]) == 1
        err = capsys.readouterr().err
        assert "--fps applies only to --model cv or a bare checkpoint" in err
        assert "at its own rate (15 fps" in err
    assert not out.exists()
    cv = ["--model", "cv", "--fps", "10", "--radius", "2", "--duration", "1"]
    assert main(["replay", scene, *cv, "--out", str(out)]) == 0  # cv takes --fps
    assert out.is_file()
