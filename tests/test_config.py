"""Config files: defaults, validation that names the bad key, TOML round trip."""

from __future__ import annotations

from pathlib import Path

import pytest

from masi_model import config


def test_defaults_are_the_papers_samples_and_masis_training():
    cfg = config.resolve().to_dict()
    assert cfg["samples"]["radii"] == [1.2, 3.7]
    assert cfg["samples"]["horizons_s"] == [3.2, 4.8]
    assert cfg["samples"]["history_qtc"] == 10 and cfg["samples"]["history_ts"] == 5
    assert cfg["split"]["how"] == "chronological"
    t = cfg["train"]
    assert t["preset"] == "masi" and t["hidden"] == 64 and t["lr"] == 2e-3
    assert t["residual"] == "velocity" and t["decode"] == "min_distance" and t["mask_fake"]


def test_paper_preset_fills_the_keys_a_config_leaves_out():
    cfg = config.resolve({"train": {"preset": "paper", "hidden": 128}}).to_dict()
    t = cfg["train"]
    assert t["hidden"] == 128  # set by the config
    for key, value in config.PAPER_TRAIN.items():
        if key != "hidden":
            assert t[key] == value, key
    assert t["epochs"] == 0 and t["batch_size"] == 0  # the paper's per framework
    with pytest.raises(config.ConfigError, match="train.preset must be one of masi, paper"):
        config.resolve({"train": {"preset": "fast"}})


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("residual", "cv", "train.residual must be one of none, position, velocity"),
        ("decode", "greedy", "train.decode must be one of argmax, min_distance"),
        ("membership_tau", 0.0, "train.membership_tau must be > 0"),
        ("grad_clip", -1.0, "train.grad_clip must be >= 0"),
    ],
)
def test_new_train_keys_are_checked(key, value, match):
    with pytest.raises(config.ConfigError, match=match):
        config.resolve({"train": {key: value}})


def test_unknown_key_names_key_and_valid_ones(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[train]\nepochz = 3\n")
    with pytest.raises(config.ConfigError) as err:
        config.load(path)
    msg = str(err.value)
    assert "'train.epochz'" in msg
    assert "epochs" in msg and "hidden" in msg


def test_unknown_section(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[trian]\nepochs = 3\n")
    with pytest.raises(config.ConfigError, match="'trian'.*valid keys.*train"):
        config.load(path)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[train]\nepochs = 'many'\n", "'train.epochs' must be int"),
        ("[train]\nepochs = -1\n", "train.epochs must be >= 0"),
        ("seed = -1\n", r"seed must be a whole number in \[0, 2\*\*32\)"),
        ("seed = 10000000000000\n", r"seed must be a whole number"),  # overflowed mid-training
        ("[scene]\nseed = -3\n", r"scene.seed must be a whole number"),
        ("[samples]\nradii = [1.2, '3.7']\n", r"samples.radii must be a list of numbers"),
        ("[split]\nfractions = [0.8, 0.1, true]\n", "split.fractions must be a list of numbers"),
        ("[train]\nframeworks = []\n", "train.frameworks is empty; valid frameworks: QTC-4"),
        ("[scene]\nfps = 'fast'\n", "scene.fps must be a positive number, got 'fast'"),
        ("[scene]\nfps = 0\n", "scene.fps must be a positive number"),
        ("[test_scene]\nsource = 'csv'\npath = 3\n", "test_scene.path must be a string"),
        ("[scene]\nmax_distance = -1.0\n", "scene.max_distance must be a positive number"),
        ("[train]\nhidden = 0\n", "train.hidden must be >= 1"),
        ("[train]\nlr = 0.0\n", "train.lr must be > 0"),
        ("[train]\nteacher_forcing = 1.5\n", r"train.teacher_forcing must be in \[0, 1\]"),
        (
            "[train]\ndevice = 'gpu'\n",
            "train.device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got 'gpu'",
        ),
        ("[evaluate]\nbatch_size = 0\n", "evaluate.batch_size must be >= 1"),
        ("[samples]\nmax_members = -2\n", "samples.max_members must be >= 0"),
        ("[samples]\nmembership = 'all'\n", "membership must be 'history' or 'window'; got 'all'"),
        (
            "[split]\nhow = 'time'\n",
            "split.how must be one of chronological, random, folders; got 'time'",
        ),
        ("[split]\nfractions = [0.9, 0.1, 0.0]\n", "no train or no test samples"),
        ("[train]\nframeworks = ['QTC-5']\n", "QTC-5"),
        ("[samples]\nradii = [-1.0]\n", "radii"),
        ("[split]\nfractions = [0.5, 0.1]\n", "fractions"),
        ("[scene]\nsource = 'kinect'\n", "scene.source"),
        ("[report]\npaper_table = 'table3'\n", "paper_table"),
        ("[train]\nweight_decay = nan\n", "train.weight_decay must be finite, got nan"),
        ("[train]\nmax_time_s = inf\n", "train.max_time_s must be finite, got inf"),
        ("[split]\nfractions = [0.8, 0.1, nan]\n", "split.fractions must be finite"),
        ("[samples]\nradii = [1.2, 1.2]\n", r"samples.radii holds a value twice: \[1.2, 1.2\]"),
        ("[samples]\nhorizons_s = [3.2, 3.2]\n", "samples.horizons_s holds a value twice"),
        ("[train]\nframeworks = ['ts', 'ts']\n", "train.frameworks holds a value twice"),
        ("not toml = = 1", "not valid TOML"),
    ],
)
def test_bad_values(tmp_path, text, match):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(config.ConfigError, match=match):
        config.load(path)


@pytest.mark.parametrize("device", ["auto", "cpu", "cuda", "cuda:1"])
def test_device_values_accepted(device):
    assert config.resolve({"train": {"device": device}}).to_dict()["train"]["device"] == device


def test_folders_split_ignores_fractions():
    cfg = config.resolve({"split": {"how": "folders", "fractions": [1.0, 0.0, 0.0]}}).to_dict()
    assert cfg["split"]["how"] == "folders"


def test_missing_file(tmp_path):
    with pytest.raises(config.ConfigError, match="does not exist"):
        config.load(tmp_path / "nope.toml")


def test_round_trip_and_relative_paths(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        "name = 'x'\n[scene]\nsource = 'csv'\npath = 'data/scene.csv'\n[train]\nepochs = 4\n"
    )
    cfg = config.load(path)
    assert cfg.scene.path == str((tmp_path / "data/scene.csv").resolve())
    assert cfg.train.epochs == 4 and cfg.train.hidden == 64
    again = tmp_path / "again.toml"
    again.write_text(config.dumps_toml(cfg))
    assert config.load(again) == cfg


def test_run_config_is_typed_frozen_and_gives_back_its_table():
    """The typed config: one dataclass per table, lists as tuples, the unset test scene None;
    to_dict gives exactly the merged table (the run directory's hashes are made from it)."""
    import dataclasses

    cfg = config.resolve({"samples": {"radii": [2.0]}, "train": {"epochs": 3}})
    assert isinstance(cfg.samples, config.SamplesTable) and cfg.samples.radii == (2.0,)
    assert cfg.train.epochs == 3 and cfg.train.frameworks == ("QTC-4", "QTC-6", "ts")
    assert cfg.test_scene is None and cfg.report.replay is True
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.train.epochs = 5  # type: ignore[misc]
    table = cfg.to_dict()
    assert table["samples"]["radii"] == [2.0] and table["test_scene"] == {}
    assert list(table) == list(config.DEFAULTS) and list(table["train"]) == list(
        config.DEFAULTS["train"]
    )
    assert config.RunConfig.from_dict(table) == cfg
    shift = config.resolve({"test_scene": {"source": "csv", "path": "/x.csv"}})
    assert isinstance(shift.test_scene, config.SceneTable) and shift.test_scene.path == "/x.csv"


def test_updated_merges_and_checks_like_a_file():
    cfg = config.resolve()
    new = cfg.updated({"train": {"epochs": 2}, "samples": {"stride": 3}})
    assert (new.train.epochs, new.samples.stride) == (2, 3)
    assert (cfg.train.epochs, cfg.samples.stride) == (0, 1)  # the original is unchanged
    assert new.updated({}) == new
    with pytest.raises(config.ConfigError, match="unknown config key 'train.epoch'"):
        cfg.updated({"train": {"epoch": 2}})
    with pytest.raises(config.ConfigError, match="train.epochs must be >= 0"):
        cfg.updated({"train": {"epochs": -1}})


CONFIGS = Path(__file__).resolve().parents[1] / "configs"
JRDB_ROOT = str((CONFIGS / "../data/jrdb").resolve())


def test_every_shipped_config_is_checked():
    names = {p.stem for p in CONFIGS.glob("*.toml")}
    assert names == {"cafe_table1", "poster_domain_shift", "cafe_demo_full"} | {
        f"ethucy_{s}" for s in ETHUCY_SPLITS
    } | {
        "ethucy_zara1_paper",
        "single_scene",
        "single_scene_pretrain",
        "pretrain_ethucy",
        "shift_cafe_to_ethucy",
    } | {f"shift_ethucy_{s}" for s in ETHUCY_SPLITS}


def test_cafe_table1():
    cfg = config.load(CONFIGS / "cafe_table1.toml").to_dict()
    assert cfg["name"] == "JRDB café: Table I" and cfg["seed"] == 0
    assert cfg["scene"] == dict(
        config.DEFAULTS["scene"],
        source="jrdb",
        path=JRDB_ROOT,
        sequence="bytes-cafe-2019-02-07_0",
    )
    assert cfg["test_scene"] == {}
    assert cfg["samples"] == dict(config.DEFAULTS["samples"], max_members=0)
    assert cfg["split"] == {"how": "random", "fractions": [0.8, 0.1, 0.1]}
    assert cfg["train"] == dict(config.DEFAULTS["train"], **config.PAPER_TRAIN, preset="paper")
    assert cfg["report"] == {"paper_table": "table1", "replay": True}
    assert cfg["evaluate"] == config.DEFAULTS["evaluate"]


def test_poster_domain_shift():
    cfg = config.load(CONFIGS / "poster_domain_shift.toml").to_dict()
    assert cfg["name"] == "JRDB poster sessions: domain shift (Table II)"
    assert cfg["scene"]["source"] == "jrdb" and cfg["scene"]["path"] == JRDB_ROOT
    assert cfg["scene"]["sequence"] == "packard-poster-session-2019-03-20_2"
    assert cfg["test_scene"] == dict(
        config.DEFAULTS["scene"],
        source="jrdb",
        path=JRDB_ROOT,
        sequence="packard-poster-session-2019-03-20_1",
    )
    assert cfg["samples"] == dict(
        config.DEFAULTS["samples"], radii=[1.2], horizons_s=[3.2, 4.8], max_members=0
    )
    assert cfg["split"]["how"] == "random" and cfg["report"]["paper_table"] == "table2"
    assert cfg["train"] == dict(config.DEFAULTS["train"], **config.PAPER_TRAIN, preset="paper")


ETHUCY_SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")


@pytest.mark.parametrize("split", ETHUCY_SPLITS)
def test_ethucy_leave_one_out(split):
    cfg = config.load(CONFIGS / f"ethucy_{split}.toml").to_dict()
    assert cfg["name"] == f"ETH/UCY leave-one-out: {split}"
    # The checkout's sibling ../shared/data, wherever the checkout is.
    want = (CONFIGS.parent.parent / "shared" / "data" / "ethucy" / split).resolve()
    assert cfg["scene"] == dict(config.DEFAULTS["scene"], source="ethucy", path=str(want))
    assert cfg["samples"] == dict(
        config.DEFAULTS["samples"], horizons_s=[4.8], history_qtc=8, history_ts=8, max_members=8
    )
    assert cfg["split"]["how"] == "folders"
    assert cfg["train"] == dict(config.DEFAULTS["train"], max_val_samples=2000)
    assert cfg["report"]["paper_table"] == "" and cfg["evaluate"] == config.DEFAULTS["evaluate"]


def test_single_scene_is_one_ethucy_file_split_in_time():
    cfg = config.load(CONFIGS / "single_scene.toml").to_dict()
    want = CONFIGS.parent.parent / "shared" / "data" / "ethucy" / "all_data" / "biwi_eth.txt"
    assert cfg["scene"] == dict(config.DEFAULTS["scene"], source="ethucy", path=str(want.resolve()))
    assert cfg["samples"] == dict(
        config.DEFAULTS["samples"], history_qtc=8, history_ts=8, max_members=8
    )
    assert cfg["samples"]["radii"] == [1.2, 3.7] and cfg["samples"]["horizons_s"] == [3.2, 4.8]
    assert cfg["split"] == {"how": "chronological", "fractions": [0.8, 0.1, 0.1]}
    budget = dict(batch_size=64, epochs=20, max_batches_per_epoch=30, patience=8)
    assert cfg["train"] == dict(config.DEFAULTS["train"], max_val_samples=2000, **budget)
    assert cfg["train"]["select"] == "metric" and cfg["report"]["replay"] is False


def test_pretrain_ethucy_is_the_shipped_sets_config():
    """The config that makes pretrained:ethucy says what its card and the README say: all
    eight files split in time, R 1.2 / 3.7 m, T_f 4.8 s, T_h 8, n* 8, masi's settings; the
    shipped set's own config is this one (but for the scene's folder, cut to its last two
    parts, and the budget-free fields)."""
    from masi_model import pretrained

    cfg = config.load(CONFIGS / "pretrain_ethucy.toml").to_dict()
    want = CONFIGS.parent.parent / "shared" / "data" / "ethucy" / "all_data"
    assert cfg["scene"]["path"] == str(want.resolve())
    assert cfg["samples"]["radii"] == [1.2, 3.7] and cfg["samples"]["horizons_s"] == [4.8]
    assert (cfg["samples"]["history_ts"], cfg["samples"]["history_qtc"]) == (8, 8)
    assert cfg["split"] == {"how": "chronological", "fractions": [0.8, 0.1, 0.1]}
    assert cfg["train"]["preset"] == "masi" and cfg["train"]["velocity_skip"] is True
    shipped = pretrained.made_with(pretrained.resolve("pretrained:ethucy") / "config.toml")
    assert cfg["train"]["shrink"] == [] == shipped["train"]["shrink"]  # made before it
    assert cfg["train"]["own_frame"] is False is shipped["train"]["own_frame"]  # and this
    for key in ("samples", "split", "train", "seed"):
        assert shipped[key] == cfg[key], key


def test_shift_cafe_to_ethucy_trains_on_the_cafe_and_tests_on_all_of_ethucy():
    cfg = config.load(CONFIGS / "shift_cafe_to_ethucy.toml").to_dict()
    assert cfg["scene"] == dict(
        config.DEFAULTS["scene"],
        source="simulate",
        duration_s=600.0,
        people=160,
        warmup_s=120.0,  # a café in use throughout (the README says why)
        arrivals_until=1.0,
        fps=2.5,
    )
    want = CONFIGS.parent.parent / "shared" / "data" / "ethucy" / "all_data"
    assert cfg["test_scene"] == dict(
        config.DEFAULTS["scene"], source="ethucy", path=str(want.resolve())
    )
    # the windows of the shipped ETH/UCY set, so the two directions compare
    shipped = config.load(CONFIGS / "pretrain_ethucy.toml").to_dict()
    assert cfg["samples"] == shipped["samples"] and cfg["split"] == shipped["split"]


@pytest.mark.parametrize("split", ETHUCY_SPLITS)
def test_shift_ethucy_trains_without_the_held_out_scene_and_tests_on_all_of_it(split):
    """Table II's layout for a leave-one-out split: the other scenes' train parts split in
    time (their last 10 % the in-domain test), the held-out scene whole as the shift; R
    1.2 m and both horizons as in Table II, the LOO runs' windows otherwise."""
    cfg = config.load(CONFIGS / f"shift_ethucy_{split}.toml").to_dict()
    assert cfg["name"] == f"domain shift: ETH/UCY without {split} -> {split}"
    root = (CONFIGS.parent.parent / "shared" / "data" / "ethucy" / split).resolve()
    assert cfg["scene"] == dict(config.DEFAULTS["scene"], source="ethucy", path=str(root / "train"))
    assert cfg["test_scene"] == dict(
        config.DEFAULTS["scene"], source="ethucy", path=str(root / "test")
    )
    loo = config.load(CONFIGS / f"ethucy_{split}.toml").to_dict()
    assert cfg["samples"] == dict(loo["samples"], radii=[1.2], horizons_s=[3.2, 4.8])
    assert cfg["split"] == {"how": "chronological", "fractions": [0.8, 0.1, 0.1]}
    assert cfg["train"] == dict(
        config.DEFAULTS["train"], epochs=4, max_val_samples=2000, num_threads=2
    )
    assert cfg["train"]["velocity_skip"] is True and cfg["report"]["replay"] is False


def test_ethucy_zara1_paper_differs_from_masis_only_in_training():
    masi = config.load(CONFIGS / "ethucy_zara1.toml").to_dict()
    paper = config.load(CONFIGS / "ethucy_zara1_paper.toml").to_dict()
    assert paper["name"] == "ETH/UCY leave-one-out: zara1, the paper's training settings"
    for key in ("scene", "samples", "split", "evaluate", "seed"):
        assert paper[key] == masi[key], key
    budget = dict(epochs=1, max_batches_per_epoch=1200, max_val_samples=2000)
    assert paper["train"] == dict(
        config.DEFAULTS["train"], **config.PAPER_TRAIN, preset="paper", **budget
    )


def test_cafe_demo_full_scales_the_demo_up():
    from masi_model import pipeline

    cfg = pipeline.demo_config(overrides=str(CONFIGS / "cafe_demo_full.toml")).to_dict()
    demo = pipeline.demo_config().to_dict()
    assert cfg["scene"] == dict(demo["scene"], duration_s=600.0, people=80)
    assert cfg["train"] == dict(demo["train"], epochs=0, hidden=256, max_batches_per_epoch=0)
    for key in ("name", "samples", "split", "evaluate", "report", "test_scene"):
        assert cfg[key] == demo[key], key


def test_demo_config_values():
    from masi_model import pipeline

    demo = pipeline.demo_config(seed=3).to_dict()
    assert demo["name"] == "masi demo: simulated café" and demo["seed"] == 3
    assert demo["scene"] == dict(
        config.DEFAULTS["scene"],
        source="simulate",
        duration_s=180.0,
        people=67,
        warmup_s=120.0,
        arrivals_until=1.0,
        seed=3,
    )  # a café in use from its first frame to its last (the README says why)
    assert demo["samples"] == dict(
        config.DEFAULTS["samples"], radii=[1.2, 3.7], horizons_s=[3.2, 4.8], max_members=8, stride=5
    )
    assert demo["train"] == dict(
        config.DEFAULTS["train"], epochs=2, max_batches_per_epoch=16, max_val_samples=500
    )
    assert demo["evaluate"] == dict(config.DEFAULTS["evaluate"], batch_size=128, max_samples=2000)
    quick = pipeline.demo_config(quick=True).to_dict()
    assert (quick["scene"]["duration_s"], quick["scene"]["people"]) == (60.0, 12)
    assert (quick["scene"]["warmup_s"], quick["scene"]["arrivals_until"]) == (0.0, 0.6)
    assert quick["samples"]["horizons_s"] == [3.2] and quick["samples"]["max_members"] == 4
    assert quick["samples"]["stride"] == 10
    assert quick["train"] == dict(
        demo["train"],
        epochs=1,
        batch_size=16,
        hidden=16,
        embedding_dim=8,
        max_batches_per_epoch=3,
        max_val_samples=64,
    )
    assert quick["evaluate"] == dict(demo["evaluate"], batch_size=64, max_samples=128)


def test_demo_overrides_bad_file_and_bad_toml(tmp_path):
    from masi_model import pipeline

    with pytest.raises(config.ConfigError, match="does not exist"):
        pipeline.demo_config(overrides=str(tmp_path / "nope.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("[train\n")
    with pytest.raises(config.ConfigError, match=r"bad\.toml is not valid TOML"):
        pipeline.demo_config(overrides=str(bad))
    typo = tmp_path / "typo.toml"
    typo.write_text("[train]\nepochz = 2\n")
    with pytest.raises(config.ConfigError, match="'train.epochz'"):
        pipeline.demo_config(overrides=str(typo))


def test_demo_overrides_relative_paths_and_values(tmp_path):
    from masi_model import pipeline

    over = tmp_path / "sub" / "o.toml"
    over.parent.mkdir()
    over.write_text("[scene]\nsource = 'csv'\npath = 'scene.csv'\n[train]\nepochs = 7\n")
    cfg = pipeline.demo_config(quick=True, overrides=str(over)).to_dict()
    assert cfg["scene"]["path"] == str((tmp_path / "sub" / "scene.csv").resolve())
    assert cfg["train"]["epochs"] == 7
    # The quick settings the file does not touch are kept.
    base = pipeline.demo_config(quick=True).to_dict()
    for key in ("hidden", "batch_size", "max_batches_per_epoch"):
        assert cfg["train"][key] == base["train"][key]
    assert base["train"]["epochs"] != 7


def test_demo_overrides_with_the_paper_preset_keep_the_demo_budgets(tmp_path):
    from masi_model import pipeline

    over = tmp_path / "paper.toml"
    over.write_text('[train]\npreset = "paper"\n')
    cfg = pipeline.demo_config(overrides=str(over)).to_dict()
    t = cfg["train"]
    assert t["preset"] == "paper" and t["hidden"] == 256 and t["residual"] == "none"
    assert (t["epochs"], t["max_batches_per_epoch"]) == (2, 16)  # the demo's budget stays


@pytest.mark.parametrize(
    "table, match",
    [
        ({"samples": {"radii": [float("nan")]}}, "samples.radii"),
        ({"samples": {"radii": [float("inf")]}}, "samples.radii"),
        ({"samples": {"horizons_s": [float("inf")]}}, "samples.horizons_s"),
        ({"scene": {"duration_s": -5}}, "scene.duration_s"),
        ({"scene": {"duration_s": float("nan")}}, "scene.duration_s"),
        ({"scene": {"people": 100_000_000}}, "scene.people"),
        ({"scene": {"people": 0}}, "scene.people"),
    ],
)
def test_non_finite_and_out_of_range_values_are_refused_by_key(table, match):
    with pytest.raises(config.ConfigError, match=match.replace(".", "\\.")):
        config.resolve(table)


def test_a_directory_as_config_path_is_named_a_directory(tmp_path):
    with pytest.raises(config.ConfigError, match="is a directory"):
        config.load(tmp_path)


def test_a_horizon_shorter_than_one_step_is_refused():
    from types import SimpleNamespace

    from masi_model.pipeline.experiments import experiments, plan

    cfg = config.resolve({"samples": {"horizons_s": [0.01]}, "train": {"frameworks": ["ts"]}})
    scene = SimpleNamespace(fps=2.5)
    with pytest.raises(config.ConfigError, match="samples.horizons_s holds 0.01 s"):
        plan(cfg, {"all": [scene]}, experiments(cfg)[0])


def test_a_name_beyond_the_bmp_round_trips_through_the_saved_config(tmp_path):
    """json.dumps escaped it as a surrogate pair, which TOML refuses: the run could not read
    its own config.toml back."""
    (tmp_path / "c.toml").write_text('name = "café run 🚀"\n', encoding="utf-8")
    cfg = config.load(tmp_path / "c.toml")
    (tmp_path / "again.toml").write_text(config.dumps_toml(cfg), encoding="utf-8")
    assert config.load(tmp_path / "again.toml").name == "café run 🚀"


def test_the_simulated_cafes_warm_up_and_arrivals():
    """scene.warmup_s and scene.arrivals_until reach the simulator, checked in the config."""
    from masi_model import config as cfgmod

    cfg = cfgmod.resolve({"scene": {"warmup_s": 120.0, "arrivals_until": 1.0}})
    assert (cfg.scene.warmup_s, cfg.scene.arrivals_until) == (120.0, 1.0)
    assert (cfgmod.resolve().scene.warmup_s, cfgmod.resolve().scene.arrivals_until) == (0.0, 0.6)
    for bad, told in (
        ({"warmup_s": -1.0}, "scene.warmup_s must be a finite number >= 0"),
        ({"arrivals_until": 0.0}, r"scene.arrivals_until must be in \(0, 1\]"),
        ({"arrivals_until": 1.01}, r"scene.arrivals_until must be in \(0, 1\]"),
        # more than a day simulated: refused here, not as numpy's "maximum dimension" later
        ({"warmup_s": 1e20}, r"scene.warmup_s \+ scene.duration_s must be at most 86,400"),
        ({"warmup_s": 86_300.0, "duration_s": 101.0}, "at most 86,400 seconds"),
    ):
        with pytest.raises(cfgmod.ConfigError, match=told):
            cfgmod.resolve({"scene": bad})
    day = cfgmod.resolve({"scene": {"warmup_s": 86_300.0, "duration_s": 100.0}}).scene
    assert day.warmup_s + day.duration_s == 86_400.0


def test_demo_seed_flag_is_over_the_files_seeds(tmp_path):
    """``masi demo --seed 3 --config FILE`` with ``seed = 0`` in the file trained with the
    file's seed and simulated with the flag's; now the flag is both, and without it the file's
    seed stands."""
    from masi_model import pipeline

    f = tmp_path / "o.toml"
    f.write_text("seed = 5\n[scene]\nseed = 7\n")
    cfg = pipeline.demo_config(quick=True, seed=3, overrides=str(f))
    assert (cfg.seed, cfg.scene.seed) == (3, 3)
    cfg = pipeline.demo_config(quick=True, overrides=str(f))
    assert (cfg.seed, cfg.scene.seed) == (5, 7)
    assert pipeline.demo_config(quick=True).seed == 0
