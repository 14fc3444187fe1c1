"""The pipeline's less travelled paths, end to end with tiny budgets: a domain-shift test scene,
the random split, every scene source (JRDB with its options, ETH/UCY folders, TrajNet++, CSV,
npz), static objects, the paper's Table II layout and evaluation without baselines."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import masi_fast
from masi_model import config, pipeline

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SEQ = "zara02-robot-walk"
TINY = (
    "[train]\nepochs = 1\nhidden = 4\nembedding_dim = 4\nmax_batches_per_epoch = 1\n"
    "batch_size = 8\n"
)


def _walk(path: Path, steps: int, seed: int, agents: int = 6) -> Path:
    """A CSV scene at 10 fps: people walking slowly in a 4 m x 4 m room, some arriving late."""
    rng = np.random.default_rng(seed)
    vel = rng.normal(0, 0.08, (1, agents, 2)) + rng.normal(0, 0.02, (steps, agents, 2))
    xy = rng.uniform(0, 4, (1, agents, 2)) + np.cumsum(vel, axis=0)
    rows = ["# fps = 10", "frame,agent_id,x,y"]
    for t in range(steps):
        for a in range(agents):
            if a == agents - 1 and t < steps // 4:
                continue
            rows.append(f"{t},p{a},{float(xy[t, a, 0])!r},{float(xy[t, a, 1])!r}")
    path.write_text("\n".join(rows) + "\n")
    return path


def _config(tmp_path: Path, text: str) -> config.RunConfig:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return config.load(path)


def _results(out: Path) -> list[dict]:
    return json.loads((out / "metrics.json").read_text())["results"]


def _same_scene(a, b) -> None:
    np.testing.assert_array_equal(a.tracks, b.tracks)
    assert a.ids.tolist() == b.ids.tolist() and a.kinds.tolist() == b.kinds.tolist()
    assert a.fps == b.fps and a.objects == b.objects


def test_domain_shift_random_split_and_table2(tmp_path):
    """test_scene is scored whole (test_on = "shift") beside the random split of scene."""
    from masi_model.evaluation import scoring as ev
    from masi_model.training import load_model
    from masi_model.windows.dataset import ClusterDataset, split_rows

    _walk(tmp_path / "a.csv", 120, seed=1)
    _walk(tmp_path / "b.csv", 60, seed=2)
    cfg = _config(
        tmp_path,
        "[scene]\nsource = 'csv'\npath = 'a.csv'\n"
        "[test_scene]\nsource = 'csv'\npath = 'b.csv'\n"
        "[samples]\nradii = [1.2]\nhorizons_s = [3.2]\nstride = 3\nmax_members = 3\n"
        "[split]\nhow = 'random'\n[report]\npaper_table = 'table2'\n"
        "[evaluate]\nbatch_size = 16\n" + TINY + "frameworks = ['ts']\n",
    )
    out = tmp_path / "run"
    pipeline.run_all(cfg, out)
    pre = json.loads((out / "preprocess.json").read_text())
    assert set(pre["scenes"]) == {"all", "shift"}
    a, b = masi_fast.load_csv(tmp_path / "a.csv"), masi_fast.load_csv(tmp_path / "b.csv")
    _same_scene(masi_fast.Scene.load(out / "scenes" / "shift_0.npz"), b)
    _same_scene(masi_fast.Scene.load(out / "scenes" / "all_0.npz"), a)

    def samples(scene):
        return masi_fast.build_samples(scene.tracks, 1.2, 5, 32, stride=3, max_members=3)

    # The random split of the paper, with the config's seed.
    _, _, test_rows = split_rows(samples(a), "random", (0.8, 0.1, 0.1), seed=0)
    results = _results(out)
    by = {(e["framework"], e["test_on"]): e for e in results}
    assert set(by) == {(f, t) for f in ("ts,1", "ts,2", "cv,1", "cv,2") for t in ("split", "shift")}
    assert by["ts,1", "split"]["samples"] == len(test_rows)
    assert by["ts,1", "shift"]["samples"] == len(samples(b)) > 0
    trained = json.loads((out / "train" / "ts_R1.2_T3.2" / "config.json").read_text())
    assert trained["train_samples"] == len(split_rows(samples(a), "random", seed=0)[0])
    # The shift entries are the trained model scored on the whole of b.
    model = load_model(out / "train" / "ts_R1.2_T3.2" / "checkpoints" / "best.pt")
    direct = ev.evaluate(model, ClusterDataset(b.tracks, samples(b), "ts"), batch_size=16)
    assert direct[0]["d_qtc_mean"] == by["ts,1", "shift"]["d_qtc_mean"]
    assert direct[1]["d_qtc_std"] == by["ts,2", "shift"]["d_qtc_std"]
    # Table II layout: a domain-shift column, the paper's numbers in brackets.
    report = (out / "report.md").read_text()
    assert "R = 1.2 m, domain shift (100%)" in report and "Table II" in report
    row = next(ln for ln in report.splitlines() if ln.startswith("| F^ts,1 (3.2 s)"))
    assert "[0.49]" in row and "[0.43]" in row  # PS-2 10 % and PS-1 100 %


def test_jrdb_source_with_robot_distance_and_objects(tmp_path, excerpts):
    root = excerpts / "jrdb_format_sample"
    (tmp_path / "objects.toml").write_text(
        '[[object]]\nname = "door"\nx = 7.0\ny = 6.0\n[[object]]\nname = "till"\nx = 9.5\ny = 8.0\n'
    )
    cfg = _config(
        tmp_path,
        f"[scene]\nsource = 'jrdb'\npath = '{root}'\nsequence = '{SEQ}'\ninclude_robot = true\n"
        "max_distance = 6.0\nobjects = 'objects.toml'\n"
        "[samples]\nradii = [3.7]\nhorizons_s = [1.0]\nstride = 2\n[split]\nhow = 'random'\n"
        "[evaluate]\nmax_samples = 32\n" + TINY + "frameworks = ['QTC-4', 'ts']\n",
    )
    out = tmp_path / "run"
    pipeline.run_all(cfg, out)
    want = masi_fast.load_jrdb(root, SEQ, max_distance=6.0, include_robot=True).with_objects(
        masi_fast.load_objects(tmp_path / "objects.toml")
    )
    saved = masi_fast.Scene.load(out / "scenes" / "all_0.npz")
    _same_scene(saved, want)
    assert "robot" in saved.ids and saved.meta["filtered_max_distance"] > 0
    assert saved.objects == {"door": (7.0, 6.0), "till": (9.5, 8.0)}
    pre = json.loads((out / "preprocess.json").read_text())
    assert pre["scenes"]["all"][0]["objects"] == 2 and pre["fps"] == 15.0
    count = {c["experiment"]: c for c in pre["experiments"]}["ts_R3.7_T1"]
    smp = masi_fast.build_samples(
        want.tracks, 3.7, 5, 15, stride=2, max_members=16, static=want.static
    )
    assert count["samples"] == len(smp) and count["future"] == 15
    # The objects are members of the clusters, never egos.
    objects = np.flatnonzero(want.static)
    assert np.isin(smp.members, objects).any() and not np.isin(smp.ego, objects).any()
    names = {e["framework"] for e in _results(out)}
    assert names == {"QTC-4", "ts,1", "ts,2", "cv,1", "cv,2", "persist,1"}


def test_ethucy_folders_on_the_excerpts(tmp_path, excerpts):
    """The shipped leave-one-out config on a split folder made of the ETH/UCY excerpts."""
    root = tmp_path / "eth"
    for part, name in (("train", "crowds_zara01"), ("val", "crowds_zara01"), ("test", "biwi_eth")):
        (root / part).mkdir(parents=True)
        text = (excerpts / "ethucy" / f"{name}_excerpt.txt").read_text()
        (root / part / f"{name}.txt").write_text(text)
    cfg = config.load(Path(__file__).resolve().parents[1] / "configs" / "ethucy_zara1.toml")
    cfg = cfg.updated(
        {
            "scene": {"path": str(root)},
            "samples": {"radii": [3.7], "horizons_s": [2.0], "stride": 2},
            "train": {"epochs": 1, "hidden": 4, "embedding_dim": 4, "max_batches_per_epoch": 1},
            "evaluate": {"max_samples": 32},
            "report": {"replay": False},  # nothing here looks at the replay
        }
    ).updated({"train": {"frameworks": ["QTC-6"]}})
    out = tmp_path / "run"
    pipeline.run_all(cfg, out)
    pre = json.loads((out / "preprocess.json").read_text())
    assert {r: len(v) for r, v in pre["scenes"].items()} == {"train": 1, "val": 1, "test": 1}
    assert pre["fps"] == 2.5
    assert [s["name"] for s in pre["scenes"]["test"]] == ["biwi_eth"]
    results = _results(out)
    assert {e["framework"] for e in results} == {"QTC-6", "persist,2"}
    assert all(math.isfinite(e["d_qtc_mean"]) and e["samples"] == 32 for e in results)
    # report.replay = false: the report without the test split's replay.
    assert (out / "report.md").is_file() and not (out / "replay").exists()
    assert "replay" not in (out / "report.md").read_text().lower()


def test_trajnet_and_npz_sources_and_no_baselines(tmp_path, excerpts):
    scene = masi_fast.load_ethucy(excerpts / "ethucy" / "crowds_zara01_excerpt.txt")
    scene.save(tmp_path / "zara.npz")
    first, step = scene.meta["first_frame"], scene.meta["frame_step"]
    lines = [json.dumps({"scene": {"id": 0, "p": 1, "s": 0, "e": 10, "fps": 2.5}})]
    for t, j in zip(*np.nonzero(scene.present), strict=True):
        x, y = scene.tracks[t, j]
        rec = {"f": int(first + step * t), "p": int(scene.ids[j]), "x": float(x), "y": float(y)}
        lines.append(json.dumps({"track": rec}))
    (tmp_path / "zara.ndjson").write_text("\n".join(lines) + "\n")
    body = (
        "[samples]\nradii = [1.2]\nhorizons_s = [2.0]\nstride = 4\nmax_members = 4\n"
        "[evaluate]\nmax_samples = 16\nbaselines = false\n[report]\nreplay = false\n"
        + TINY
        + "frameworks = ['ts']\n"
    )
    runs = {}
    for source, name in (("npz", "zara.npz"), ("trajnet", "zara.ndjson")):
        cfg = _config(tmp_path, f"[scene]\nsource = '{source}'\npath = '{name}'\n" + body)
        runs[source] = out = tmp_path / source
        pipeline.run_all(cfg, out)
        saved = masi_fast.Scene.load(out / "scenes" / "all_0.npz")
        np.testing.assert_array_equal(saved.tracks, scene.tracks)
        assert saved.ids.tolist() == scene.ids.tolist() and saved.fps == 2.5
        # evaluate.baselines = false: the models only.
        assert {e["framework"] for e in _results(out)} == {"ts,1", "ts,2"}
    # The same data, seed and budget through two loaders: the same scores.
    a, b = (_results(runs[s]) for s in ("npz", "trajnet"))
    assert [e["d_qtc_mean"] for e in a] == [e["d_qtc_mean"] for e in b]


def test_experiments_are_planned_once_and_read_back(tmp_path, monkeypatch):
    """With n* = the largest cluster (samples.max_members = 0), preprocess works T_h, T_f and
    n* out and saves them; train, evaluate and report read them back."""
    from masi_model.pipeline import samples as smp
    from masi_model.pipeline.experiments import Experiment

    _walk(tmp_path / "a.csv", 250, seed=3)
    cfg = _config(
        tmp_path,
        "[scene]\nsource = 'csv'\npath = 'a.csv'\n"
        "[samples]\nradii = [1.5]\nhorizons_s = [1.0]\nstride = 3\nmax_members = 0\n"
        "[evaluate]\nmax_samples = 16\n" + TINY + "frameworks = ['ts']\n",
    )
    out = tmp_path / "run"
    pipeline.preprocess(cfg, out)
    pre = json.loads((out / "preprocess.json").read_text())
    scene = masi_fast.load_csv(tmp_path / "a.csv")
    (entry,) = pre["experiments"]
    train_part = scene.tracks[: math.floor(0.8 * scene.tracks.shape[0])]  # split_rows' cut
    largest = masi_fast.build_samples(train_part, 1.5, 5, 10, stride=3).n_members
    assert (entry["history"], entry["future"], entry["n_members"]) == (5, 10, largest)
    exp = Experiment.from_record(entry)
    assert exp.planned and dict(exp.record(), samples=entry["samples"]) == entry
    assert largest > 1  # the real largest cluster, not the floor of 1

    def recomputed(*args, **kwargs):
        raise AssertionError("n* worked out again after preprocess")

    monkeypatch.setattr(smp, "n_members", recomputed)
    pipeline.train(cfg, out)
    pipeline.evaluate(cfg, out)
    pipeline.report(cfg, out)
    trained = json.loads((out / "train" / "ts_R1.5_T1" / "config.json").read_text())
    assert trained["model"]["n_series"] == 1 + largest
    # Other samples settings than preprocess's: worked out afresh, not read back.
    changed = cfg.updated({"samples": {"stride": 4}})
    with pytest.raises(AssertionError, match="worked out again"):
        pipeline.train(changed, out)


def test_the_largest_cluster_is_the_training_datas(tmp_path):
    """n* with max_members = 0 comes from the training part (a scene split in time: up to its
    training cut) and never from the test tenth or a shift scene: a crowd of 9 in those gave
    n* = 8 to every experiment, the network's input width."""
    from masi_model.pipeline import samples as smp
    from masi_model.pipeline.scenes import scene_roles

    rows = ["# fps = 10", "frame,agent_id,x,y"]
    for t in range(100):  # two walkers side by side; from step 92 (the test tenth) a crowd of 9
        rows += [f"{t},a,{0.05 * t},0.0", f"{t},b,{0.05 * t},0.5"]
        rows += [f"{t},c{k},{0.05 * t + 0.1 * k},1.0" for k in range(7) if t >= 92]
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "crowd.csv").write_text(
        "\n".join(
            ["# fps = 10", "frame,agent_id,x,y"]
            + [f"{t},q{k},{0.05 * t + 0.1 * k},0.0" for t in range(30) for k in range(9)]
        )
        + "\n"
    )
    text = "[scene]\nsource = 'csv'\npath = 's.csv'\n[samples]\nmax_members = 0\n"
    for extra, want in (("", 1), ("[test_scene]\nsource = 'csv'\npath = 'crowd.csv'\n", 1)):
        cfg = _config(tmp_path, text + extra)
        roles = scene_roles(cfg)
        assert smp.n_members(cfg, roles, 3.7, 3, 2) == want
        everything = masi_fast.build_samples(roles["all"][0].tracks, 3.7, 3, 2).n_members
        assert everything == 8  # the whole scene's largest: the test tenth's crowd
    random = _config(tmp_path, text + "[split]\nhow = 'random'\n")
    assert smp.n_members(random, scene_roles(random), 3.7, 3, 2) == 8  # every window trains


def test_closing_hint_names_the_other_preset_and_the_run_config(tmp_path):
    from masi_model.pipeline.running import next_steps

    cfg = config.load(Path(__file__).resolve().parents[1] / "configs" / "ethucy_zara1.toml")
    hint = next_steps(cfg, tmp_path)
    assert str(tmp_path / "config.toml") in hint and "cafe_demo_full" not in hint
    assert 'train.preset = "paper"' in hint
    paper = cfg.updated({"train": {"preset": "paper"}})
    assert 'train.preset = "masi"' in next_steps(paper, tmp_path)
    assert "cafe_demo_full" in next_steps(pipeline.demo_config(), tmp_path)


def test_preprocess_keeps_a_users_files_and_a_refused_config_changes_nothing(tmp_path):
    """OUT/scenes/ may hold the user's own scene (the config's scene.path even): preprocess
    replaces only the scenes it wrote (it deleted every .npz there). A config that fails its
    checks leaves the run's saved config.toml as it was (it was replaced before the checks)."""
    out = tmp_path / "run"
    (out / "scenes").mkdir(parents=True)
    masi_fast.load_csv(_walk(tmp_path / "a.csv", 120, seed=1)).save(out / "scenes" / "mine.npz")
    (out / "scenes" / "notes_1.npz").write_bytes(b"not masi's")
    body = "[samples]\nradii = [1.5]\nhorizons_s = [1.0]\nstride = 3\nmax_members = 2\n"
    cfg = _config(tmp_path, f"[scene]\nsource = 'npz'\npath = '{out}/scenes/mine.npz'\n" + body)
    for _ in range(2):  # the second run replaces its own all_0.npz, still not the others
        pipeline.preprocess(cfg, out)
        cfg = cfg.updated({"samples": {"stride": 4}})
    names = sorted(p.name for p in (out / "scenes").iterdir())
    assert names == ["all_0.npz", "mine.npz", "notes_1.npz"]
    from masi_model.rundir import RunDir

    assert list(RunDir(out).load_scenes(cfg)) == ["all"]  # the user's files are not scenes
    saved = (out / "config.toml").read_text()
    bad = _config(tmp_path, "[scene]\nsource = 'csv'\npath = 'missing.csv'\n" + body)
    with pytest.raises(FileNotFoundError):
        pipeline.preprocess(bad, out)
    assert (out / "config.toml").read_text() == saved
    assert sorted(p.name for p in (out / "scenes").iterdir()) == names


def test_a_refused_train_leaves_the_saved_config(tmp_path):
    """masi train with a config whose settings differ from a trained experiment's is refused
    before anything is written: the saved config.toml stays the run's (it was replaced first,
    and evaluate then blamed the user for the refused one's values)."""
    _walk(tmp_path / "a.csv", 250, seed=2)
    cfg = _config(
        tmp_path,
        "[scene]\nsource = 'csv'\npath = 'a.csv'\n"
        "[samples]\nradii = [1.5]\nhorizons_s = [1.0]\nstride = 3\nmax_members = 2\n"
        + TINY
        + "frameworks = ['ts']\n",
    )
    out = tmp_path / "run"
    pipeline.preprocess(cfg, out)
    pipeline.train(cfg, out)
    saved = (out / "config.toml").read_text()
    with pytest.raises(config.ConfigError, match=r"other train settings \(hidden differ\)"):
        pipeline.train(cfg.updated({"train": {"hidden": 8}}), out)
    assert (out / "config.toml").read_text() == saved


def test_preprocess_refuses_to_orphan_trained_models(tmp_path):
    """A trained run preprocessed again with other data settings (here the horizon) would lose
    the config and scenes its models were trained with: refused before any work, nothing
    changed; the same data settings (another framework list) are fine."""
    _walk(tmp_path / "a.csv", 250, seed=2)
    body = "[scene]\nsource = 'csv'\npath = 'a.csv'\n[samples]\nradii = [1.5]\nstride = 3\n"
    cfg = _config(tmp_path, body + "horizons_s = [1.0]\nmax_members = 2\n" + TINY)
    out = tmp_path / "run"
    pipeline.preprocess(cfg, out)
    pipeline.train(cfg.updated({"train": {"frameworks": ["ts"]}}), out)
    saved = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    other = cfg.updated({"samples": {"horizons_s": [2.0]}})
    with pytest.raises(config.ConfigError, match="trained on other data"):
        pipeline.preprocess(other, out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == saved
    pipeline.preprocess(cfg.updated({"train": {"frameworks": ["ts", "QTC-4"]}}), out)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(config.ConfigError, match="is a file"):
        pipeline.preprocess(cfg, tmp_path / "notes.txt")
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    "horizons,match",
    [([0.09], "less than one step"), ([1.0, 1.04], "both 10 steps")],
)
def test_horizons_shorter_than_a_step_or_of_the_same_steps_are_refused(tmp_path, horizons, match):
    """At 10 fps a step is 0.1 s: 0.09 s is refused (it was rounded up to a step), and 1.0 s
    and 1.04 s are both 10 steps: the same windows trained twice."""
    _walk(tmp_path / "a.csv", 120, seed=3)
    cfg = _config(
        tmp_path,
        f"[scene]\nsource = 'csv'\npath = 'a.csv'\n[samples]\nradii = [1.5]\nhorizons_s = "
        f"{horizons}\n" + TINY,
    )
    with pytest.raises(config.ConfigError, match=match):
        pipeline.preprocess(cfg, tmp_path / "run")
    assert not (tmp_path / "run" / "config.toml").exists()
