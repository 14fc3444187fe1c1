"""The pretrained set shipped in the package (``pretrained:ethucy``): its files are those of its
card, its settings those of its config and checkpoints, and the name works wherever a run
directory does -- with no ../shared beside the install."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from masi_model import pretrained  # noqa: E402
from masi_model.rundir import RunDir  # noqa: E402
from masi_model.stream import Predictor  # noqa: E402
from masi_model.training.checkpoints import load_model  # noqa: E402

NAME = "pretrained:ethucy"


def test_the_set_is_shipped_intact_and_as_its_card_says():
    assert "ethucy" in pretrained.available()
    assert pretrained.verify_set("ethucy") == []
    card = pretrained.card(NAME)
    root = pretrained.resolve(NAME)
    cfg = RunDir(root).saved_config()
    assert tuple(cfg.samples.radii) == (1.2, 3.7) and tuple(cfg.samples.horizons_s) == (4.8,)
    assert cfg.samples.history_ts == cfg.samples.history_qtc == 8
    got = {(e["framework"], e["radius_m"]) for e in card["experiments"]}
    assert got == {(f, r) for f in ("QTC-4", "QTC-6", "ts") for r in (1.2, 3.7)}
    for e in card["experiments"]:
        assert (e["history"], e["future"], e["n_members"], e["horizon_s"]) == (8, 12, 8, 4.8)
        model = load_model(root / "train" / e["experiment"] / "checkpoints" / "best.pt")
        # the card's arguments rebuild the same model (options added since at their default)
        from masi_model.model.darnn import DARNN

        assert model.init_args == DARNN(**e["model_args"]).init_args
        assert set(e["model_args"]) <= set(model.init_args)
        assert (model.history, model.future) == (8, 12)
        assert e["kept"] in ("baseline", "velocity", "trained")
        assert e["test"] and all(t["samples"] for t in e["test"])
    assert sum(f.stat().st_size for f in root.rglob("*") if f.is_file()) < 8e6
    for key in ("data", "licence", "command", "commit", "summary", "torch"):
        assert card[key], key


def test_a_changed_file_is_caught(tmp_path, monkeypatch):
    copy = tmp_path / "ethucy"
    shutil.copytree(pretrained.resolve(NAME), copy)
    monkeypatch.setattr(pretrained, "ROOT", tmp_path)
    assert pretrained.verify_set("ethucy") == []
    best = next(copy.rglob("best.pt"))
    data = best.read_bytes()
    best.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    (copy / "extra.txt").write_text("x")
    problems = pretrained.verify_set("ethucy")
    assert any("sha256 differs" in p for p in problems)
    assert any("extra.txt: not on the card" in p for p in problems)


def test_unknown_names_list_what_is_shipped():
    with pytest.raises(FileNotFoundError, match="pretrained:ethucy"):
        pretrained.resolve("pretrained:nope")
    with pytest.raises(FileNotFoundError, match="masi ships"):
        Predictor.load("pretrained:")


@pytest.mark.parametrize("framework", ["ts", "QTC-4", "QTC-6"])
def test_the_name_loads_a_predictor(framework, one_torch_thread):
    p = Predictor.load(NAME, framework=framework, radius=3.7)
    assert (p.history, p.future, p.fps, p.radius) == (8, 12, 2.5, 3.7)
    rng = np.random.default_rng(0)
    start = rng.uniform(0, 3, (4, 2))
    for k in range(10):
        out = p.update(k / 2.5, ["a", "b", "c", "d"], start + 0.4 * k * np.array([1.0, 0.2]))
    assert len(out.egos) == 4
    for labels in out.labels.values():
        assert labels.shape == (4, 12, 8)
    if out.coords is not None:
        assert np.isfinite(out.coords[:, :, 0]).all()


def test_fine_tuning_starts_from_the_name():
    from masi_model import config
    from masi_model.pipeline.experiments import Experiment
    from masi_model.pipeline.training import init_checkpoint

    cfg = config.load(pretrained.resolve(NAME) / "config.toml").updated({"train": {"init": NAME}})
    exp = Experiment("ts", 3.7, 4.8)
    path = init_checkpoint(cfg, exp)
    assert path == pretrained.resolve(NAME) / "train" / "ts_R3.7_T4.8" / "checkpoints" / "best.pt"
    from masi_model.model.darnn import DARNN
    from masi_model.training import TrainConfig
    from masi_model.training.checkpoints import load_init

    shipped = load_model(path)
    assert shipped.own_frame is False  # made before it: its checkpoints say so
    # own_frame only decides how predictions are scored: a run with it starts from the set
    fresh = DARNN(**{**shipped.init_args, "own_frame": True})
    record = load_init(TrainConfig.recommended("ts", init=str(path)), fresh, torch.device("cpu"))
    assert len(record["sha256"]) == 64 and fresh.own_frame is True
    for a, b in zip(fresh.state_dict().values(), shipped.state_dict().values()):
        assert torch.equal(a, b)
    other = DARNN(**{**shipped.init_args, "heading_frame": False})
    with pytest.raises(ValueError, match="differs from this run's in heading_frame"):
        load_init(TrainConfig.recommended("ts", init=str(path)), other, torch.device("cpu"))
    # the run records the set by name, not by where the package lies (a resume after the
    # package moved, editable checkout <-> site-packages, used to be refused)
    from masi_model.pipeline.training import init_name

    name = init_name(cfg, exp)
    assert name == f"{NAME}/train/ts_R3.7_T4.8/checkpoints/best.pt"
    assert pretrained.resolve(name) == path
    again = DARNN(**{**shipped.init_args, "own_frame": True})
    by_name = load_init(TrainConfig.recommended("ts", init=name), again, torch.device("cpu"))
    assert by_name["sha256"] == record["sha256"]


def test_masi_stream_answers_with_the_shipped_model(tmp_path):
    """A fresh process, run outside the repository: the set comes from the installed package."""
    frames = [
        {
            "t": k / 15.0,
            "agents": [{"id": "a", "x": 0.1 * k, "y": 0.0}, {"id": "b", "x": 1.0, "y": 0.5}],
        }
        for k in range(80)  # 5.3 s: more than the 3.2 s of history
    ]
    lines = "\n".join(json.dumps(f) for f in frames) + "\n"
    proc = subprocess.run(
        [sys.executable, "-m", "masi_model.cli", "stream", "--model", NAME, "--radius", "1.2"],
        input=lines,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(out) == len(frames)
    assert "error" not in out[-1] and out[-1]["egos"]


def test_masi_pretrained_lists_and_verifies(capsys):
    from masi_model.cli import main

    assert main(["pretrained", "--verify"]) == 0
    said = capsys.readouterr().out
    assert NAME in said and "intact" in said and "QTC-6 R 3.7 m T_f 4.8 s" in said
    assert "at commit 0b46e33 with torch 2.15.0" in said


EXCERPT = Path(__file__).parent / "data" / "ethucy" / "crowds_zara01_excerpt.txt"


def test_zero_shot_names_a_model_that_is_neither_a_run_nor_a_set(tmp_path, capsys):
    from masi_model.cli import main

    scene = tmp_path / "s.txt"
    scene.write_text("0 1 0.0 0.0\n10 1 0.4 0.0\n")
    assert main(["evaluate", "--model", str(tmp_path / "nothing"), "--scene", str(scene)]) == 1
    err = capsys.readouterr().err
    assert "not a trained run directory" in err and "masi ships: pretrained:ethucy" in err


def test_zero_shot_scores_a_scene_file_beside_the_baselines(tmp_path, capsys):
    """Every window of a scene none of the set's training saw, with the baselines on the same
    windows (checked against a dataset built by hand); ``masi evaluate --model --scene``."""
    import masi_fast
    from masi_model.cli import main
    from masi_model.evaluation import evaluate
    from masi_model.evaluation.baselines import ConstantVelocity
    from masi_model.pipeline.zero_shot import zero_shot
    from masi_model.windows.build import cluster_dataset

    got = zero_shot(NAME, EXCERPT, out=tmp_path)
    names = {(e["framework"], e["radius_m"]) for e in got}
    for r in (1.2, 3.7):
        for name in ("QTC-4", "QTC-6", "ts,1", "ts,2", "persist,1", "persist,2", "cv,1", "cv,2"):
            assert (name, r) in names
    scene = masi_fast.load_ethucy(EXCERPT)
    samples = masi_fast.build_samples(scene.tracks, 1.2, 8, 12, max_members=8)
    cv = evaluate(ConstantVelocity(), cluster_dataset("ts", scene.tracks, samples))
    mine = {e["framework"]: e for e in got if e["radius_m"] == 1.2}
    assert mine["cv,1"]["d_qtc_mean"] == cv[0]["d_qtc_mean"]
    assert mine["cv,1"]["samples"] == len(samples) > 50
    assert json.loads((tmp_path / "zero_shot.json").read_text())["results"] == json.loads(
        json.dumps(got)
    )
    assert main(["evaluate", "--model", NAME, "--scene", str(EXCERPT)]) == 0
    assert "| QTC-6 | 3.7 m | 4.8 s |" in capsys.readouterr().out
    assert main(["evaluate", "--model", NAME]) == 1
    # the same model and scene again replace their own scores; another scene's are kept
    assert zero_shot(NAME, EXCERPT, out=tmp_path, baselines=False)
    other = tmp_path / "other.txt"
    other.write_bytes(EXCERPT.read_bytes())
    before = (tmp_path / "zero_shot.json").read_bytes()
    with pytest.raises(FileExistsError, match="holds other zero-shot scores"):
        zero_shot(NAME, other, out=tmp_path)
    assert (tmp_path / "zero_shot.json").read_bytes() == before
    (tmp_path / "zero_shot.json").write_text("keep")  # the user's own file
    with pytest.raises(FileExistsError, match="not masi's"):
        zero_shot(NAME, EXCERPT, out=tmp_path)
    assert (tmp_path / "zero_shot.json").read_text() == "keep"


def test_review_findings_on_names(tmp_path, capsys):
    """Found by a review. (1) Framework aliases: "qtc4" (which the first check suggested) was
    then refused by the Predictor, "CV" was told only the three frameworks; (2) the
    ``pretrained:<set>/<file>`` form a fine-tuned run records was refused as a name; (3) a
    bad train.init was found only after preprocessing, not naming the key; (4) an --out that
    is a file was reported as a clash of zero_shot.json after all the scoring."""
    from masi_model import config
    from masi_model.cli import main
    from masi_model.pipeline.running import run_all

    assert Predictor.load(NAME, framework="qtc4", radius=1.2).framework == "QTC-4"
    assert Predictor.load(NAME, framework="CV").framework == "cv"
    with pytest.raises(ValueError, match="'ts', 'QTC-4', 'QTC-6', 'cv', 'persist'"):
        Predictor.load(NAME, framework="qtc5")
    inside = f"{NAME}/train/ts_R3.7_T4.8/checkpoints/best.pt"
    assert pretrained.resolve(inside) == pretrained.resolve(NAME) / inside.split("/", 1)[1]
    assert Predictor.load(inside).radius == 3.7
    bad_names = (
        (f"{NAME}/nope.pt", "has no file 'nope.pt'"),
        (f"{NAME}/../x", "no file"),
        (f"{NAME}//etc/hostname", "no file '/etc/hostname'"),  # Path / "/x" left the set
        (f"{NAME}/", "no file ''"),  # recorded as pretrained:ethucy//train/... then refused
    )
    for bad, told in bad_names:
        with pytest.raises(FileNotFoundError, match=told):
            pretrained.resolve(bad)
    scene = tmp_path / "s.txt"
    scene.write_text("".join(f"{10 * t} 1 {0.4 * t} 0.0\n" for t in range(30)))
    cfg = config.resolve(
        {"scene": {"source": "ethucy", "path": str(scene)}, "train": {"init": "pretrained:nope"}}
    )
    with pytest.raises(config.ConfigError, match="train.init = 'pretrained:nope': no pretrained"):
        run_all(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()  # refused before any work
    lines = json.dumps({"t": 0.0, "agents": [{"id": "a", "x": 0.0, "y": 0.0}]}) + "\n"
    ran = subprocess.run(
        [sys.executable, "-m", "masi_model.cli", "stream", "--model", NAME, "--framework", "qtc4"],
        input=lines, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert ran.returncode == 0 and "qtc4_R1.2_T4.8" in ran.stderr, ran.stderr
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert main(["evaluate", "--model", NAME, "--scene", str(scene), "--out", str(afile)]) == 1
    assert "--out" in capsys.readouterr().err and afile.read_text() == "mine"


def test_a_set_of_other_windows_is_refused_before_any_training(tmp_path):
    """A train.init set whose windows differ from the run's (here the scene resampled to 5 fps:
    T_f 4.8 s is 24 steps, the set's 12) was refused only when that experiment's training
    started, after the experiments before it had trained in full (a review's finding)."""
    from masi_model import config
    from masi_model.pipeline.running import run_all

    excerpt = Path(__file__).parent / "data" / "ethucy" / "crowds_zara01_excerpt.txt"
    cfg = config.resolve(
        {
            "scene": {"source": "ethucy", "path": str(excerpt), "fps": 5.0},
            "samples": {
                "radii": [1.2],
                "horizons_s": [4.8],
                "history_qtc": 8,
                "history_ts": 8,
                "max_members": 8,
            },
            "train": {"init": NAME, "frameworks": ["QTC-4", "ts"], "epochs": 1},
        }
    )
    told = r"differs from experiment qtc4_R1.2_T4.8 in future 12 \(this run: 24\):"
    with pytest.raises(config.ConfigError, match=told):
        run_all(cfg, tmp_path / "run")
    trained = list((tmp_path / "run").glob("train/*/checkpoints/*.pt"))
    assert trained == []  # refused before the first experiment trained
