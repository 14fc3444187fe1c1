"""``masi stream`` from a run directory: the ``"prob"`` of its records for F^QTC-4 / F^QTC-6 is
the model's softmax probability of the state it predicts (read back from the JSON lines and
recomputed from the network), the warning for a run trained with another membership rule,
and a run directory without its ``config.toml``.

The run directories here are written by hand (config.toml, preprocess.json and one tiny
checkpoint), not trained: each test takes about a second."""

from __future__ import annotations

import io
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from masi_model.cli import main
from masi_model.model import DARNN
from masi_model.pipeline import saved_config
from masi_model.rundir import RunDir
from masi_model.stream import Predictor

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FPS, H, F, R, NSTAR = 5.0, 3, 2, 2.0, 3
SETUP = {"QTC-4": (82, "argmax", "qtc4"), "QTC-6": (730, "min_distance", "qtc6")}


def _run_dir(root: Path, framework: str = "QTC-4", membership: str = "history") -> Path:
    """A run directory holding one trained-looking experiment of ``framework`` (random
    weights), saved the way ``masi train`` saves it."""
    classes, decode, key = SETUP[framework]
    run = RunDir(root / "run")
    run.path.mkdir(parents=True)
    # A config.toml as a user would write it: the rest is the defaults.
    # (the network's size must be the checkpoint's: an edited size is refused)
    run.config_file.write_text(
        f'[samples]\nmembership = "{membership}"\n[train]\nhidden = 8\nembedding_dim = 4\n'
    )
    name = f"{key}_R{R:g}_T{F / FPS:g}"
    exp = {
        "experiment": name,
        "framework": framework,
        "radius_m": R,
        "horizon_s": F / FPS,
        "history": H,
        "future": F,
        "n_members": NSTAR,
        "samples": 100,
    }
    run.write_preprocess_record({"fps": FPS, "experiments": [exp]})
    torch.manual_seed(1)
    model = DARNN(NSTAR, H, F, n_classes=classes, hidden=8, embedding_dim=4, decode=decode).eval()
    ckpt = run.train_dir(name) / "checkpoints" / "best.pt"
    ckpt.parent.mkdir(parents=True)
    torch.save({"model_args": model.init_args, "model": model.state_dict()}, ckpt)
    return run.path


def _lines(steps: int = 6) -> list[str]:
    """Three people around an ego "e" (one of them leaves the 2 m cluster), as JSON frames."""
    out = []
    for f in range(steps):
        agents = [
            {"id": "e", "x": 0.1 * f, "y": 0.0},
            {"id": "a", "x": 1.0 - 0.15 * f, "y": 0.4},
            {"id": "b", "x": -0.8, "y": 0.3 * f},
            {"id": "c", "x": 0.5 + 0.05 * f, "y": -1.0 + 0.1 * f},
        ]
        out.append(json.dumps({"t": f / FPS, "agents": agents}))
    return out


def _stream(monkeypatch, capsys, run: Path, framework: str) -> list[dict]:
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(_lines()) + "\n"))
    assert main(["stream", "--model", str(run), "--framework", framework, "--threads", "1"]) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


@pytest.mark.parametrize("framework", ["QTC-4", "QTC-6"])
def test_stream_prob_is_the_models_probability_of_the_predicted_state(
    tmp_path, monkeypatch, capsys, framework
):
    run = _run_dir(tmp_path, framework)
    records = _stream(monkeypatch, capsys, run, framework)
    assert len(records) == 6
    # The same frames through a predictor of the same run, for the batches the model saw.
    p = Predictor.load(run, framework=framework)
    ckpt = torch.load(run / "train" / p.name / "checkpoints" / "best.pt", weights_only=True)
    model = DARNN(**ckpt["model_args"])
    model.load_state_dict(ckpt["model"])
    model.eval()
    checked = below_top = 0
    for line, rec in zip(_lines(), records):
        frame = json.loads(line)
        ids = [a["id"] for a in frame["agents"]]
        out = p.update(frame["t"], ids, [[a["x"], a["y"]] for a in frame["agents"]])
        assert [e["id"] for e in rec["egos"]] == out.egos.tolist()
        if not rec["egos"]:
            continue
        with torch.no_grad():
            probs = torch.softmax(model(out.inputs["x"]), dim=-1).numpy()  # (E, T_f, n*, C)
            decoded = model.decode(model(out.inputs["x"])).numpy()
        for e, item in enumerate(rec["egos"]):
            real = out.members[e] != ""
            assert item["members"] == out.members[e][real].tolist()
            labels = np.array(item["labels"][framework])  # (T_f, members)
            prob = np.array(item["prob"], dtype=float)
            assert labels.shape == prob.shape == (F, real.sum())
            np.testing.assert_array_equal(labels, decoded[e][:, real])
            assert ((prob >= 0) & (prob <= 1)).all()
            want = np.take_along_axis(probs[e][:, real], labels[..., None], -1)[..., 0]
            np.testing.assert_allclose(prob, want, rtol=0, atol=6e-4)  # rounded to 3 digits
            top = probs[e][:, real].max(-1)
            assert (prob <= top + 6e-4).all()
            below_top += int((want < top - 1e-6).sum())
            checked += prob.size
    assert checked >= 20
    if framework == "QTC-6":
        # min_distance decoding: "prob" is the chosen state's probability, not the largest.
        assert below_top > 0
    # Frameworks without class probabilities write no "prob".
    rec = p.__class__.constant_velocity(fps=FPS, radius=R, history=H, horizon_s=0.4).update(
        0.0, ["x", "y"], [[0, 0], [1, 0]]
    )
    assert all("prob" not in e for e in rec.record()["egos"])


def test_a_run_trained_with_another_membership_rule_is_warned_about(tmp_path):
    other = _run_dir(tmp_path / "window", membership="window")
    with pytest.warns(UserWarning, match=r"samples\.membership = 'window'.*membership = 'history'"):
        Predictor.load(other, framework="QTC-4")
    with pytest.warns(UserWarning, match=r"samples\.membership = 'window'"):
        Predictor.load(other, framework="cv")  # the baselines read the run's windows too
    same = _run_dir(tmp_path / "history", membership="history")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Predictor.load(same, framework="QTC-4")
        Predictor.load(same, framework="cv")


def test_a_checkpoint_inside_a_run_takes_fps_and_refuses_another_framework(tmp_path):
    run = _run_dir(tmp_path)
    ckpt = run / "train" / f"qtc4_R{R:g}_T{F / FPS:g}" / "checkpoints" / "best.pt"
    qtc4 = Predictor.load(run, framework="QTC-4").key
    assert Predictor.load(ckpt).fps == FPS and Predictor.load(ckpt).key == qtc4
    with pytest.warns(UserWarning, match="every prediction is re-timed"):
        assert Predictor.load(ckpt, fps=2 * FPS).fps == 2 * FPS  # was silently the run's
    with pytest.warns(UserWarning, match=f"trained at {FPS:g} fps"):  # the run itself too
        assert Predictor.load(run, framework="QTC-4", fps=2 * FPS).fps == 2 * FPS
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Predictor.load(run, framework="QTC-4", fps=FPS).fps == FPS  # its own: quiet
    assert Predictor.load(ckpt, framework="QTC-4").key == qtc4
    with pytest.raises(ValueError, match="is a QTC-4 model, not 'cv'"):
        Predictor.load(ckpt, framework="cv")
    # one checkpoint is one experiment: another R or T_f asked for is refused, not ignored
    with pytest.raises(ValueError, match=f"is the model of radius = {R:g}, not 9"):
        Predictor.load(ckpt, radius=9.0)
    with pytest.raises(ValueError, match=f"is the model of horizon_s = {F / FPS:g}, not 9"):
        Predictor.load(ckpt, horizon_s=9.0)
    assert Predictor.load(ckpt, radius=R, horizon_s=F / FPS).key == qtc4
    loose = tmp_path / "loose.pt"
    loose.write_bytes(ckpt.read_bytes())  # outside a run: the same for framework and T_f
    with pytest.raises(ValueError, match="is a QTC-4 model, not 'QTC-6'"):
        Predictor.load(loose, radius=R, fps=FPS, framework="QTC-6")
    with pytest.raises(ValueError, match="is the model of horizon_s"):
        Predictor.load(loose, radius=R, fps=FPS, horizon_s=9.0)


def test_saved_config_without_config_toml_says_how_to_make_one(tmp_path, capsys):
    run = tmp_path / "empty"
    run.mkdir()
    with pytest.raises(FileNotFoundError, match="has no config.toml") as err:
        RunDir(run).saved_config()
    assert f"masi preprocess --config FILE --out {run}" in str(err.value)
    assert "or pass --config" in str(err.value)
    with pytest.raises(FileNotFoundError, match="has no config.toml"):
        saved_config(run)
    # The steps that read it say the same and stop, writing nothing.
    assert main(["train", "--out", str(run)]) == 1
    assert "has no config.toml" in capsys.readouterr().err
    assert list(run.iterdir()) == []
    # A run directory with a preprocess record but no config.toml is refused by the
    # predictor too (no default config is made up for it).
    full = _run_dir(tmp_path)
    (full / "config.toml").unlink()
    with pytest.raises(FileNotFoundError, match="has no config.toml"):
        Predictor.load(full, framework="QTC-4")
    # With the file, the config is read (the defaults filled in) and saved back unchanged.
    (run / "config.toml").write_text('seed = 7\n[samples]\nmembership = "window"\n')
    cfg = RunDir(run).saved_config()
    again = RunDir(tmp_path / "again")
    again.save_config(cfg)
    assert again.saved_config() == cfg
    text = again.config_file.read_text()
    assert "seed = 7" in text and 'membership = "window"' in text


def test_a_bad_fps_is_refused_before_any_warning_about_it():
    import warnings

    from masi_model.stream import Predictor

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the re-timing warning came first, then the refusal
        with pytest.raises(ValueError, match="fps must be a finite number > 0"):
            Predictor.load("pretrained:ethucy", framework="ts", radius=3.7, fps=-2.5)
