"""Config edge cases: empty tables, values of the wrong shape, keys the scene's source does not
read, bounds, and config files that do not round-trip or are not UTF-8."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from masi_model import config

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TABLES = ("scene", "samples", "split", "train", "report", "evaluate")


def _load(tmp_path: Path, text: str) -> config.RunConfig:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    return config.load(path)


@pytest.mark.parametrize("table", TABLES)
def test_an_empty_table_is_that_tables_defaults(tmp_path, table):
    cfg = _load(tmp_path, f"[{table}]\n# nothing set here\n").to_dict()
    assert cfg == config.resolve().to_dict()
    assert cfg[table] == config.DEFAULTS[table]


def test_an_empty_scene_is_a_typed_table_and_an_empty_test_scene_stays_off(tmp_path):
    cfg = _load(tmp_path, "[scene]\n[test_scene]\n")
    assert isinstance(cfg.scene, config.SceneTable) and cfg.scene.source == "simulate"
    assert cfg.test_scene is None
    assert config.from_table({"train": {}, "test_scene": {}}).test_scene is None


def test_an_empty_table_under_the_paper_preset_keeps_the_papers_training():
    cfg = config.from_table({"train": {"preset": "paper"}, "samples": {}}).to_dict()
    assert cfg["samples"] == config.DEFAULTS["samples"]
    assert cfg["train"]["hidden"] == config.PAPER_TRAIN["hidden"]


@pytest.mark.parametrize(
    "text, match",
    [
        ("[train]\nframeworks = [['ts']]\n", r"train\.frameworks .*valid frameworks: QTC-4"),
        ("[train]\nframeworks = [{a = 1}]\n", r"train\.frameworks .*valid frameworks: QTC-4"),
        ("[train]\nframeworks = [1]\n", r"train\.frameworks .*valid frameworks: QTC-4"),
        ("[train]\nshrink = [[0.5]]\n", r"train\.shrink must be a list of numbers"),
        ("[train]\nshrink = [{a = 0.5}]\n", r"train\.shrink must be a list of numbers"),
        ("[samples]\nradii = [[1.2]]\n", r"samples\.radii must be a list of numbers"),
        ("[samples]\nradii = [{a = 1}]\n", r"samples\.radii must be a list of numbers"),
        ("[samples]\nhorizons_s = [[3.2]]\n", r"samples\.horizons_s must be a list of numbers"),
        ("[split]\nfractions = [[0.8], 0.1, 0.1]\n", r"split\.fractions must be a list"),
    ],
)
def test_a_list_of_the_wrong_items_names_its_key(tmp_path, text, match):
    with pytest.raises(config.ConfigError, match=match):
        _load(tmp_path, text)


@pytest.mark.parametrize("seed", ["-1", "99999999999", "1.5", "true"])
def test_the_test_scenes_seed_is_checked_like_the_scenes(tmp_path, seed):
    text = f"[test_scene]\nsource = 'simulate'\nseed = {seed}\n"
    with pytest.raises(config.ConfigError, match=r"test_scene\.seed'? must be"):
        _load(tmp_path, text)


def test_a_valid_test_scene_seed_is_kept(tmp_path):
    cfg = _load(tmp_path, "[test_scene]\nsource = 'simulate'\nseed = 7\n")
    assert cfg.test_scene is not None and cfg.test_scene.seed == 7


@pytest.mark.parametrize("section", ["scene", "test_scene"])
@pytest.mark.parametrize(
    "lines, match",
    [
        ("path = 'x.csv'", r"{s}\.path .*source 'simulate' reads no file.*{s}\.source"),
        ("source = 'simulate'\npath = 'x.csv'", r"{s}\.path .*reads no file"),
        ("sequence = 'seq'", r"{s}\.sequence .*only for source 'jrdb'"),
        ("source = 'csv'\npath = 'x.csv'\nsequence = 'seq'", r"{s}\.sequence .*'jrdb'"),
        ("source = 'ethucy'\npath = 'x'\nmax_distance = 5.0", r"{s}\.max_distance .*'jrdb'"),
        ("source = 'npz'\npath = 'x.npz'\ninclude_robot = true", r"{s}\.include_robot .*'jrdb'"),
    ],
)
def test_a_key_the_scenes_source_does_not_read_is_refused(tmp_path, section, lines, match):
    with pytest.raises(config.ConfigError, match=match.format(s=section)):
        _load(tmp_path, f"[{section}]\n{lines}\n")


def test_the_keys_of_each_source_are_accepted(tmp_path):
    text = (
        "[scene]\nsource = 'jrdb'\npath = 'j'\nsequence = 's'\nmax_distance = 5.0\n"
        "include_robot = true\n[test_scene]\nsource = 'csv'\npath = 'x.csv'\nfps = 2.5\n"
    )
    cfg = _load(tmp_path, text)
    assert cfg.scene.sequence == "s" and cfg.test_scene.path == str(tmp_path / "x.csv")


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_config_loads(path):
    assert isinstance(config.load(path), config.RunConfig)


@pytest.mark.parametrize("text", ["100000000000000000000", "1001", "2**40"])
def test_max_members_has_an_upper_bound(tmp_path, text):
    value = str(2**40) if text == "2**40" else text
    with pytest.raises(config.ConfigError, match=r"samples\.max_members must be .*1,000"):
        _load(tmp_path, f"[samples]\nmax_members = {value}\n")


def test_max_members_float_is_refused_and_the_bound_itself_is_accepted(tmp_path):
    with pytest.raises(config.ConfigError, match="samples.max_members"):
        _load(tmp_path, "[samples]\nmax_members = 1e8\n")
    assert _load(tmp_path, "[samples]\nmax_members = 1000\n").samples.max_members == 1000


CONTROL = "".join(chr(c) for c in range(0x20)) + "\x7f"


@pytest.mark.parametrize(
    "name",
    [
        "caf\u007f run",
        CONTROL,
        f"a{CONTROL}b",
        'quotes " and \\ backslash \\u0041',
        "café 東京 🚀 \u2028 \u0085 \ufeff",
        "",
    ],
)
def test_every_string_round_trips_through_the_saved_config(tmp_path, name):
    cfg = config.from_table({"name": name, "scene": {"source": "csv", "path": f"/d/{name}"}})
    text = config.dumps_toml(cfg)
    assert config.from_table(tomllib.loads(text)) == cfg
    (tmp_path / "again.toml").write_text(text, encoding="utf-8")
    assert config.load(tmp_path / "again.toml").name == name


def test_every_control_character_round_trips_one_by_one():
    for code in [*range(0x20), 0x7F]:
        cfg = config.from_table({"name": f"x{chr(code)}y"})
        assert tomllib.loads(config.dumps_toml(cfg))["name"] == f"x{chr(code)}y", hex(code)


def test_the_saved_config_round_trips_every_value():
    cfg = config.from_table(
        {"train": {"lr": 1e-05, "shrink": [0.25, 0.5]}, "samples": {"radii": [1.0, 2.5]}}
    )
    assert config.from_table(tomllib.loads(config.dumps_toml(cfg))) == cfg


def test_a_config_file_that_is_not_utf8_names_the_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(config.ConfigError, match=r"latin1\.toml is not UTF-8 text"):
        config.load(path)
