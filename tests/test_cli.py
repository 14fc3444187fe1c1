"""The masi command: help texts, the quick demo end to end, encode/simulate, clear failures."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from masi_model.cli import build_parser, main
from masi_model.stream import replay_frames as stream_frames

COMMANDS = (
    "demo",
    "preprocess",
    "train",
    "evaluate",
    "report",
    "run",
    "encode",
    "stream",
    "replay",
    "simulate",
)


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as ex:
        build_parser().parse_args(["--help"])
    assert ex.value.code == 0
    out = capsys.readouterr().out
    for cmd in COMMANDS:
        assert cmd in out


@pytest.mark.parametrize("cmd", COMMANDS)
def test_command_help(cmd, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([cmd, "--help"])
    assert "usage: masi " + cmd in capsys.readouterr().out


def test_stated_defaults_match_the_parser():
    """A help text that states a default states the parser's default."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    checked = 0
    for name, p in sub.choices.items():
        for action in p._actions:
            text = action.help or ""
            if "default" not in text or action.default is None or action.default is False:
                continue
            stated = re.search(r"default:? ([^ ;)]+)", text)
            if stated is None:  # "; default: the <out>/config.toml an earlier step saved"
                continue
            value = stated.group(1).rstrip(",")
            if isinstance(action.default, float):
                assert float(value) == action.default, (name, action.dest)
            else:
                assert value == str(action.default), (name, action.dest)
            checked += 1
    assert checked >= 7


def test_console_script_runs():
    res = subprocess.run(
        [sys.executable, "-m", "masi_model.cli", "--help"], capture_output=True, text=True
    )
    assert res.returncode == 0 and "demo" in res.stdout


def test_bad_config_key_is_reported(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[train]\nepochz = 1\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "epochz" in err and "epochs" in err


def test_steps_out_of_order_say_what_to_do(tmp_path, capsys):
    assert main(["evaluate", "--out", str(tmp_path / "nothing")]) == 1
    assert "masi preprocess" in capsys.readouterr().err


def test_missing_data_path(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scene]\nsource = 'csv'\npath = 'missing.csv'\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    assert "missing.csv" in capsys.readouterr().err


def test_type_errors_are_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    import masi_model.pipeline.encoding as tools

    def bad(*args, **kwargs):
        raise TypeError("tracks must be real numbers, got strings")

    monkeypatch.setattr(tools, "encode_scene", bad)
    assert main(["encode", "scene.csv", str(tmp_path / "q.npz")]) == 1
    err = capsys.readouterr().err
    assert "masi encode: error: tracks must be real numbers" in err and "MASI_DEBUG" in err
    monkeypatch.setenv("MASI_DEBUG", "1")
    with pytest.raises(TypeError):
        main(["encode", "scene.csv", str(tmp_path / "q.npz")])


def test_missing_data_path_names_the_key(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scene]\nsource = 'ethucy'\npath = 'nowhere'\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "scene.path" in err and "nowhere" in err and "ethucy" in err
    assert not (tmp_path / "run" / "preprocess.json").exists()


def test_folders_split_with_missing_root(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scene]\nsource = 'ethucy'\npath = 'eth'\n[split]\nhow = 'folders'\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert f"scene.path {tmp_path / 'eth'} does not exist" in err and "ethucy/eth" in err
    (tmp_path / "eth").mkdir()
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    assert "needs " + str(tmp_path / "eth" / "train") in capsys.readouterr().err


def test_jrdb_sequence_missing_lists_the_ones_there(tmp_path, capsys):
    labels = tmp_path / "jrdb" / "labels" / "labels_3d"
    labels.mkdir(parents=True)
    (labels / "bytes-cafe-2019-02-07_0.json").write_text("{}")
    (labels / "gates-ai-lab-2019-02-08_0.json").write_text("{}")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scene]\nsource = 'jrdb'\npath = 'jrdb'\nsequence = 'bytes-cafe'\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "scene.sequence 'bytes-cafe'" in err
    assert "bytes-cafe-2019-02-07_0, gates-ai-lab-2019-02-08_0" in err


def test_jrdb_root_without_labels(tmp_path, capsys):
    (tmp_path / "jrdb").mkdir()
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scene]\nsource = 'jrdb'\npath = 'jrdb'\n")
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "scene.sequence is required" in err and "is scene.path the JRDB root?" in err


def test_cuda_without_gpu_fails_before_any_work(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is visible")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[train]\ndevice = 'cuda'\n")
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "train.device = 'cuda'" in err and '"cpu"' in err
    assert not out.exists()


def _tiny_csv(tmp_path, steps: int) -> str:
    rows = ["# fps = 10", "frame,agent_id,x,y"]
    for t in range(steps):
        rows += [f"{t},1,{0.1 * t},0.0", f"{t},2,{2.0 - 0.1 * t},0.5"]
    path = tmp_path / "scene.csv"
    path.write_text("\n".join(rows) + "\n")
    return path.name


def test_scene_too_short_fails_at_preprocess(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    name = _tiny_csv(tmp_path, 20)
    cfg.write_text(
        f"[scene]\nsource = 'csv'\npath = '{name}'\n[samples]\nhorizons_s = [3.2]\n"
        "[train]\nframeworks = ['ts']\n"
    )
    with pytest.warns(UserWarning, match="shorter than a window"):
        code = main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")])
    assert code == 1
    err = capsys.readouterr().err
    assert "every scene is shorter than a window (20 < 37 steps)" in err
    assert "samples.horizons_s" in err
    assert not (tmp_path / "run" / "preprocess.json").exists()


def test_empty_test_split_says_which_fraction(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    name = _tiny_csv(tmp_path, 60)
    cfg.write_text(
        f"[scene]\nsource = 'csv'\npath = '{name}'\n[samples]\nradii = [3.7]\n"
        "horizons_s = [1.0]\n[split]\nfractions = [0.97, 0.02, 0.01]\n"
        "[train]\nframeworks = ['ts']\n"
    )
    assert main(["preprocess", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 0
    assert main(["train", "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "no test samples" in err and "split.fractions = [0.97, 0.02, 0.01]" in err


def test_evaluate_before_train_says_train_first(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    name = _tiny_csv(tmp_path, 200)
    cfg.write_text(
        f"[scene]\nsource = 'csv'\npath = '{name}'\n[samples]\nradii = [3.7]\n"
        "horizons_s = [1.0]\n[train]\nframeworks = ['ts']\n"
    )
    out = tmp_path / "run"
    assert main(["preprocess", "--config", str(cfg), "--out", str(out)]) == 0
    assert main(["evaluate", "--out", str(out)]) == 1
    assert f"run 'masi train --out {out}' first" in capsys.readouterr().err
    assert not (out / "metrics.json").exists()


def test_train_with_other_scene_settings_is_refused(tmp_path, capsys):
    name = _tiny_csv(tmp_path, 200)
    body = (
        "[samples]\nradii = [3.7]\nhorizons_s = [1.0]\n[train]\nframeworks = ['ts']\n"
        "epochs = 1\nhidden = 4\nmax_batches_per_epoch = 1\n"
    )
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(f"[scene]\nsource = 'csv'\npath = '{name}'\n" + body)
    b.write_text(f"[scene]\nsource = 'csv'\npath = '{name}'\nfps = 5.0\n" + body)
    out = tmp_path / "run"
    assert main(["preprocess", "--config", str(a), "--out", str(out)]) == 0
    assert main(["train", "--config", str(b), "--out", str(out)]) == 1
    assert "made with other scene" in capsys.readouterr().err
    assert not (out / "train").exists()


def test_trained_models_are_not_reused_on_other_data(tmp_path, capsys):
    name = _tiny_csv(tmp_path, 200)
    text = (
        f"[scene]\nsource = 'csv'\npath = '{name}'\n[samples]\nradii = [3.7]\n"
        "horizons_s = [1.0]\nstride = 2\n[train]\nframeworks = ['ts']\nepochs = 1\nhidden = 4\n"
        "max_batches_per_epoch = 1\n"
    )
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 0
    best = out / "train" / "ts_R3.7_T1" / "checkpoints" / "best.pt"
    stamp = best.stat().st_mtime_ns
    # Other windows (stride): the old model must not be reused silently.
    cfg.write_text(text.replace("stride = 2", "stride = 3"))
    saved = (out / "config.toml").read_text()
    assert main(["train", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "was trained on other data" in err and "use a new --out" in err
    assert (out / "config.toml").read_text() == saved  # the refused config is not saved
    other = tmp_path / "other.toml"
    other.write_text(text.replace("stride = 2", "stride = 3"))
    assert main(["evaluate", "--config", str(other), "--out", str(out)]) == 1
    assert "was trained on other data" in capsys.readouterr().err
    # Other network settings on the same data: refused with CLI advice (not resume=False).
    cfg.write_text(text.replace("hidden = 4", "hidden = 6"))
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "other train settings" in err and "hidden" in err and "resume=False" not in err
    assert best.stat().st_mtime_ns == stamp
    # A larger budget on the same data continues the training.
    cfg.write_text(text.replace("epochs = 1", "epochs = 2"))
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 0
    hist = json.loads((best.parent.parent / "train_metrics.json").read_text())["epochs"]
    assert len(hist) == 2


def test_interrupted_preprocess_does_not_look_done(tmp_path, monkeypatch, capsys):
    import masi_fast

    name = _tiny_csv(tmp_path, 200)
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f"[scene]\nsource = 'csv'\npath = '{name}'\n[samples]\nradii = [3.7]\n"
        "horizons_s = [1.0]\n[train]\nframeworks = ['ts']\n"
    )
    out = tmp_path / "run"
    assert main(["preprocess", "--config", str(cfg), "--out", str(out)]) == 0
    cfg.write_text(cfg.read_text().replace("[samples]", "fps = 5.0\n[samples]"))

    def boom(self, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(masi_fast.Scene, "save", boom)
    assert main(["preprocess", "--config", str(cfg), "--out", str(out)]) == 130
    monkeypatch.undo()
    assert not (out / "preprocess.json").exists()
    assert main(["train", "--out", str(out)]) == 1
    assert "has not been preprocessed" in capsys.readouterr().err


def test_demo_quick_writes_the_report(quick_demo):
    out = quick_demo
    for name in ("config.toml", "metrics.json", "metrics.csv", "report.md", "preprocess.json"):
        assert (out / name).is_file(), name
    import torch

    env = json.loads((out / "environment.json").read_text())  # what reproducing needs
    assert env["torch"] == torch.__version__.split("+")[0] and env["numpy"] == np.__version__
    for plot in ("training_curves", "dqtc_per_step", "scene_snapshot", "tracks_ts_vs_cv"):
        assert (out / "plots" / f"{plot}.png").stat().st_size > 1000, plot
    # The test split's replay, linked from the report (the gif shown, the player linked).
    report = (out / "report.md").read_text()
    assert "![replay (preview)](replay/test_replay.gif)" in report
    assert "[test_replay.html](replay/test_replay.html)" in report
    from PIL import Image

    with Image.open(out / "replay" / "test_replay.gif") as gif:
        assert gif.n_frames >= 10  # the quick demo's test split: 6 s, 5 pictures a second
    # Every picture of the player draws the agents of the scene at its frame.
    import masi_fast

    page = (out / "replay" / "test_replay.html").read_text()
    data = json.loads(page.split("const D = ", 1)[1].split(";\n", 1)[0])
    scene = masi_fast.Scene.load(out / "scenes" / "all_0.npz")
    assert len(data["frames"]) >= 10 and len(data["objects"]) == int(scene.static.sum())
    for frame in data["frames"]:
        here = ~np.isnan(scene.tracks[frame["f"], :, 0]) & ~scene.static
        assert sorted(a[0] for a in frame["agents"]) == sorted(scene.ids[here].tolist())


def test_readme_run_directory_list_matches_the_demo(quick_demo):
    """Every file the README's run-directory list names exists in a demo run, and every
    metrics field it names is in every entry."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    part = readme.split("A run directory (`runs/demo`", 1)[1].split("Shipped configs", 1)[0]
    names = re.findall(r"`([\w/.-]+\.(?:toml|json|csv|md|png|pt))`", part)
    assert len(names) >= 12
    for name in names:
        if name.startswith("train/") or "_0.npz" in name:
            continue
        if name in ("checkpoints/last.pt", "checkpoints/best.pt") or "/" not in name:
            hits = list(quick_demo.rglob(Path(name).name))
            assert hits, name
        else:
            assert (quick_demo / name).is_file(), name
    assert (quick_demo / "train" / "ts_R1.2_T3.2" / "checkpoints" / "best.pt").is_file()
    fields = part.split("with `framework`", 1)[1].split("per-step", 1)[0]
    keys = ["framework", *re.findall(r"`([a-z_]+)`", fields)]
    keys = [k for k in keys if k not in ("split", "shift")]
    results = json.loads((quick_demo / "metrics.json").read_text())["results"]
    for e in results:
        assert set(keys) <= set(e), set(keys) - set(e)


def test_demo_numbers_are_finite_and_consistent(quick_demo):
    out = quick_demo
    results = json.loads((out / "metrics.json").read_text())["results"]
    names = {e["framework"] for e in results}
    assert {"QTC-4", "QTC-6", "ts,1", "ts,2", "cv,1", "cv,2", "persist,1", "persist,2"} <= names
    for e in results:
        # The fields every entry must have.
        for key in (
            "framework",
            "horizon_s",
            "radius_m",
            "d_qtc_mean",
            "d_qtc_std",
            "d_qtc_masked_mean",
            "samples",
        ):
            assert key in e
        assert math.isfinite(e["d_qtc_mean"]) and math.isfinite(e["d_qtc_std"])
        assert e["d_qtc_masked_mean"] is None or math.isfinite(e["d_qtc_masked_mean"])
        assert e["samples"] > 0
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(results)
    for row, e in zip(rows, results):
        assert row["framework"] == e["framework"]
        assert float(row["d_qtc_mean"]) == pytest.approx(e["d_qtc_mean"])
    # Every number in the report's tables is a value of metrics.json (to 3 decimals), and the
    # main table's means are exactly the results' means.
    table = (out / "report.md").read_text()
    known = {f"{v:.3f}" for e in results for v in e.values() if isinstance(v, (int, float))}
    cells = re.findall(r"\|\s*\**([0-9]+\.[0-9]{3})\**", table)
    assert cells and set(cells) <= known
    main_rows = [line for line in table.splitlines() if line.startswith("| F^")]
    for e in results:
        if e["framework"] in ("QTC-4", "QTC-6", "ts,1", "ts,2"):
            assert any(f"{e['d_qtc_mean']:.3f}" in row for row in main_rows)


def test_rerun_resumes_without_retraining(quick_demo, capsys):
    before = {p: p.stat().st_mtime_ns for p in (quick_demo / "train").rglob("best.pt")}
    assert before
    assert main(["train", "--out", str(quick_demo)]) == 0
    after = {p: p.stat().st_mtime_ns for p in (quick_demo / "train").rglob("best.pt")}
    assert before == after


def test_encode_npz_and_csv(quick_demo, tmp_path):
    scene = next((quick_demo / "scenes").glob("*.npz"))
    out_npz = tmp_path / "q.npz"
    assert main(["encode", str(scene), str(out_npz), "--variant", "c2"]) == 0
    import masi_fast

    sc = masi_fast.Scene.load(scene)
    data = np.load(out_npz)
    np.testing.assert_array_equal(data["indices"], masi_fast.encode_qtc_indices(sc.tracks, "c2"))
    out_csv = tmp_path / "q.csv"
    assert main(["encode", str(scene), str(out_csv)]) == 0
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    idx = masi_fast.encode_qtc_indices(sc.tracks, "c1")
    assert len(rows) == int((idx != masi_fast.impossible_index("c1")).sum())


def test_interrupted_run_resumes(tmp_path, monkeypatch, capsys, quick_demo):
    """Ctrl-C during training: a clear message, nothing half-written, the rerun finishes and
    does not retrain the experiment that was already done; and its scores are those of the
    uninterrupted quick demo (same seed: same numbers)."""
    import masi_model.training.loop as train_mod

    out = tmp_path / "run"
    real_fit = train_mod.fit
    calls = []

    def flaky_fit(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(train_mod, "fit", flaky_fit)
    assert main(["demo", "--quick", "--out", str(out)]) == 130
    assert "rerun" in capsys.readouterr().err
    assert not list(out.rglob("*.tmp")), "a temp file was left behind"
    assert not (out / "metrics.json").exists()
    done = sorted((out / "train").rglob("best.pt"))
    assert len(done) == 1
    first = done[0].stat().st_mtime_ns
    monkeypatch.setattr(train_mod, "fit", real_fit)
    assert main(["run", "--config", str(out / "config.toml"), "--out", str(out)]) == 0
    assert done[0].stat().st_mtime_ns == first
    assert len(list((out / "train").rglob("best.pt"))) == 6
    assert (out / "report.md").is_file()
    ours = json.loads((out / "metrics.json").read_text())["results"]
    ref = json.loads((quick_demo / "metrics.json").read_text())["results"]
    assert len(ours) == len(ref)
    timing = ("latency_ms_per_sample", "latency_ms_per_batch", "train_time_s")
    for a, b in zip(ours, ref):
        assert {k: v for k, v in a.items() if k not in timing} == {
            k: v for k, v in b.items() if k not in timing
        }


def test_ethucy_config_runs_on_one_split(shared_data, tmp_path):
    """The shipped ETH/UCY leave-one-out config, with a tiny budget, end to end."""
    from masi_model import config, pipeline

    cfg = config.load(Path(__file__).resolve().parents[1] / "configs" / "ethucy_zara1.toml")
    cfg = cfg.updated(
        {
            "scene": {"path": str(shared_data / "ethucy" / "zara1")},
            "samples": {"radii": [3.7], "stride": 4},
            "train": {"epochs": 1, "hidden": 8, "embedding_dim": 4, "max_batches_per_epoch": 2},
            "evaluate": {"max_samples": 64},
        }
    )
    out = tmp_path / "eth"
    pipeline.run_all(cfg, out)
    results = json.loads((out / "metrics.json").read_text())["results"]
    names = {e["framework"] for e in results}
    assert {"QTC-4", "QTC-6", "ts,1", "ts,2", "cv,1", "persist,2"} <= names
    assert all(math.isfinite(e["d_qtc_mean"]) for e in results)
    pre = json.loads((out / "preprocess.json").read_text())
    # train/ and val/ hold the parts of the seven other sequences; test/ the held-out one.
    assert len(pre["scenes"]["train"]) == 7 and len(pre["scenes"]["test"]) == 1
    assert pre["fps"] == 2.5


def test_report_step_rewrites_the_report(quick_demo):
    before = (quick_demo / "report.md").read_text()
    (quick_demo / "report.md").unlink()
    plots = sorted((quick_demo / "plots").glob("*.png"))
    for p in plots:
        p.unlink()
    assert main(["report", "--out", str(quick_demo)]) == 0
    assert (quick_demo / "report.md").read_text() == before
    assert sorted((quick_demo / "plots").glob("*.png")) == plots and len(plots) == 4


def _scene_lines(scene, stop):
    for t, ids, pos, kinds in stream_frames(scene, stop=stop):
        agents = [
            {"id": i, "x": x, "y": y, "kind": k} for i, (x, y), k in zip(ids, pos.tolist(), kinds)
        ]
        yield json.dumps({"t": t, "agents": agents})


def test_stream_round_trips_a_recorded_scene(quick_demo, monkeypatch, capsys, one_torch_thread):
    """The run's scene as JSON lines on stdin: one line per frame on stdout, the predictions
    of the Python predictor for the same frames; a bad line gets its error line."""
    import io

    import masi_fast
    from masi_model.stream import Predictor

    scene = masi_fast.Scene.load(quick_demo / "scenes" / "all_0.npz")
    lines = list(_scene_lines(scene, 40))
    lines.insert(20, '{"t": "later", "agents": []}')
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(lines) + "\n"))
    assert main(["stream", "--model", str(quick_demo), "--radius", "3.7"]) == 0  # one thread
    captured = capsys.readouterr()
    assert "ts_R3.7_T3.2" in captured.err
    out = [json.loads(line) for line in captured.out.splitlines()]
    assert len(out) == 41 and out[20] == {
        "t": None,
        "line": 21,
        "error": "timestamp must be a number of seconds, got str",
    }
    p = Predictor.load(quick_demo, radius=3.7)
    for got, (t, ids, pos, kinds) in zip(out[:20] + out[21:], stream_frames(scene, stop=40)):
        want = json.loads(json.dumps(p.update(t, ids, pos, kinds=kinds).record()))
        assert got["egos"] == want["egos"] and got["step"] == want["step"]
    assert any(len(r.get("egos", ())) for r in out)


def test_predictor_from_a_checkpoint(quick_demo, tmp_path, one_torch_thread):
    """A checkpoint inside its run directory is that run's experiment; elsewhere it needs the
    radius and frame rate it was trained with."""
    import masi_fast
    from masi_model.stream import Predictor

    best = quick_demo / "train" / "qtc4_R3.7_T3.2" / "checkpoints" / "best.pt"
    a = Predictor.load(best)
    b = Predictor.load(quick_demo, framework="QTC-4", radius=3.7)
    assert (
        (a.framework, a.radius, a.history, a.future, a.n_members, a.fps)
        == (b.framework, b.radius, b.history, b.future, b.n_members, b.fps)
        == ("QTC-4", 3.7, 10, 48, 4, 15.0)
    )
    alone = tmp_path / "best.pt"
    alone.write_bytes(best.read_bytes())
    with pytest.raises(ValueError, match="give radius= and fps="):
        Predictor.load(alone)
    c = Predictor.load(alone, radius=3.7, fps=15.0)
    scene = masi_fast.Scene.load(quick_demo / "scenes" / "all_0.npz")
    for t, ids, pos, kinds in stream_frames(scene, start=300, stop=320):
        ra = a.update(t, ids, pos, kinds=kinds)
        rc = c.update(t, ids, pos, kinds=kinds)
    assert ra.state_probs.shape == ra.labels["QTC-4"].shape and len(ra.egos) > 0
    assert ra.probs is None  # the whole distribution only with full_probs=True
    np.testing.assert_array_equal(ra.labels["QTC-4"], rc.labels["QTC-4"])
    np.testing.assert_array_equal(ra.state_probs, rc.state_probs)


def test_stream_and_replay_refuse_what_they_cannot_use(tmp_path, capsys, quick_demo):
    assert main(["stream", "--model", "cv"]) == 1
    assert "--model cv needs --fps and --radius" in capsys.readouterr().err
    assert main(["stream", "--model", str(tmp_path)]) == 1
    assert "neither a checkpoint nor a run directory" in capsys.readouterr().err
    cv = ["stream", "--model", "cv", "--fps", "15", "--radius", "3.7", "--horizon", "0"]
    assert main(cv) == 1  # was the default 3.2 s
    assert "horizon_s must be a finite number > 0" in capsys.readouterr().err
    assert (
        main(["stream", "--model", str(quick_demo), "--framework", "QTC-4", "--horizon", "9"]) == 1
    )
    assert "has no experiment for framework='QTC-4'" in capsys.readouterr().err
    scene = str(quick_demo / "scenes" / "all_0.npz")
    out = str(tmp_path / "r.mp4")
    if shutil.which("ffmpeg") is None:
        assert main(["replay", scene, "--model", str(quick_demo), "--out", out]) == 1
        assert "needs ffmpeg on the PATH" in capsys.readouterr().err


def test_replay_command_writes_a_gif(quick_demo, tmp_path, capsys):
    from PIL import Image

    scene = quick_demo / "scenes" / "all_0.npz"
    out = tmp_path / "r.gif"
    args = ["replay", str(scene), "--model", str(quick_demo), "--out", str(out)]
    assert main([*args, "--start", "30", "--duration", "2", "--every", "5", "--ego", "p003"]) == 0
    assert "6 frames, ego p003" in capsys.readouterr().err
    with Image.open(out) as gif:
        assert gif.n_frames == 6


def test_replay_of_a_checkpoint_draws_it_beside_constant_velocity(quick_demo, tmp_path, capsys):
    """A checkpoint has no 'cv' of its own: the partner is constant velocity with its window
    (inside a run, reloading it as 'cv' was refused; outside one it was the network again)."""
    import shutil as sh

    from masi_model.replay.animation import cv_beside
    from masi_model.stream import Predictor

    scene = str(quick_demo / "scenes" / "all_0.npz")
    ckpt = quick_demo / "train" / "ts_R3.7_T3.2" / "checkpoints" / "best.pt"
    out = str(tmp_path / "r.html")
    assert main(["replay", scene, "--model", str(ckpt), "--out", out, "--duration", "1"]) == 0
    assert "r.html" in capsys.readouterr().err
    loose = sh.copy(ckpt, tmp_path / "loose.pt")
    net = Predictor.load(loose, radius=3.7, fps=15.0)
    cv = cv_beside(net)
    assert (cv.framework, type(cv.model).__name__) == ("cv", "ConstantVelocity")
    window = ("fps", "radius", "history", "future", "n_members")
    assert [getattr(cv, k) for k in window] == [getattr(net, k) for k in window]


def test_report_before_evaluate_says_evaluate_first(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.toml").write_text("")
    assert main(["report", "--out", str(tmp_path / "run")]) == 1
    assert "run 'masi evaluate --out" in capsys.readouterr().err


def test_simulate_writes_the_cafe(tmp_path, capsys):
    import masi_fast

    out = tmp_path / "cafe.npz"
    args = ["simulate", str(out), "--seed", "2", "--duration", "8", "--people", "3"]
    assert main(args) == 0
    assert "cafe.npz" in capsys.readouterr().out
    want = masi_fast.simulate_cafe(seed=2, duration_s=8.0, people=3)
    got = masi_fast.Scene.load(out)
    np.testing.assert_array_equal(got.tracks, want.tracks)
    assert got.ids.tolist() == want.ids.tolist() and got.objects == want.objects
    assert got.fps == 15.0 and got.n_frames == 121  # 0 .. 8 s inclusive
    assert main(["simulate", str(tmp_path / "cafe.csv")]) == 1
    assert "must end in .npz" in capsys.readouterr().err


def test_encode_definition_and_threshold_on_real_data(tmp_path):
    """ETH/UCY (the excerpt in tests/data): the options reach the encoder."""
    import masi_fast

    scene_path = Path(__file__).resolve().parent / "data" / "ethucy" / "biwi_eth_excerpt.txt"
    tracks = masi_fast.load_ethucy(scene_path).tracks
    out = tmp_path / "q.npz"
    opts = ["--definition", "qsrlib", "--threshold", "0.05"]
    assert main(["encode", str(scene_path), str(out), "--variant", "c2", *opts]) == 0
    data = np.load(out)
    want = masi_fast.encode_qtc_indices(tracks, "c2", definition="qsrlib", threshold=0.05)
    np.testing.assert_array_equal(data["indices"], want)
    assert (want != masi_fast.encode_qtc_indices(tracks, "c2")).any()
    assert str(data["definition"]) == "qsrlib" and float(data["threshold"]) == 0.05
    out_csv = tmp_path / "q.csv"
    assert main(["encode", str(scene_path), str(out_csv), *opts]) == 0
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    sym = masi_fast.encode_qtc(tracks, "c1", definition="qsrlib", threshold=0.05)
    t, k, l = np.nonzero(sym[..., 0] != masi_fast.IMPOSSIBLE)
    assert len(rows) == len(t) > 1000
    ids = masi_fast.load_ethucy(scene_path).ids
    for i in (0, len(rows) // 2, len(rows) - 1):
        r = rows[i]
        assert (int(r["frame"]), r["k"], r["l"]) == (t[i], ids[k[i]], ids[l[i]])
        assert [int(r[f"q{q}"]) for q in range(1, 5)] == sym[t[i], k[i], l[i]].tolist()


def test_encode_reads_every_scene_format(tmp_path, capsys):
    import masi_fast

    txt = Path(__file__).resolve().parent / "data" / "ethucy" / "biwi_eth_excerpt.txt"
    scene = masi_fast.load_ethucy(txt)
    scene.save(tmp_path / "s.npz")
    rows, lines = ["# fps = 2.5", "frame,agent_id,x,y"], []
    for t, j in zip(*np.nonzero(scene.present), strict=True):
        x, y = (float(v) for v in scene.tracks[t, j])
        rows.append(f"{t},{scene.ids[j]},{x!r},{y!r}")
        lines.append(json.dumps({"track": {"f": int(t), "p": int(scene.ids[j]), "x": x, "y": y}}))
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "s.ndjson").write_text("\n".join(lines) + "\n")
    want = masi_fast.encode_qtc_indices(scene.tracks, "c1")
    for src in (txt, tmp_path / "s.npz", tmp_path / "s.csv", tmp_path / "s.ndjson"):
        out = tmp_path / f"q_{src.suffix[1:]}.npz"
        assert main(["encode", str(src), str(out)]) == 0, src
        np.testing.assert_array_equal(np.load(out)["indices"], want)
    (tmp_path / "s.json").write_text("{}")
    assert main(["encode", str(tmp_path / "s.json"), str(tmp_path / "q.npz")]) == 1
    assert "cannot tell the format" in capsys.readouterr().err
    assert main(["encode", str(tmp_path / "none.csv"), str(tmp_path / "q.npz")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["encode", str(txt), str(tmp_path / "q.txt")]) == 1
    assert "must end in .npz or .csv" in capsys.readouterr().err
