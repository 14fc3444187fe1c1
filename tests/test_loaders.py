"""Loaders: the JRDB sample against its truth, ETH/UCY counts against the files, TrajNet++,
CSV and object files, and bad input of every kind.

The JRDB and ETH/UCY tests run on the excerpts shipped in ``tests/data``; the ``*_full`` ones
repeat the checks on the whole files of ``../shared/data`` when they are there."""

from __future__ import annotations

import json
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import masi_fast
from masi_fast import Scene

SEQ = "zara02-robot-walk"


# --- JRDB ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def jrdb_root(excerpts) -> Path:
    return excerpts / "jrdb_format_sample"


@pytest.fixture(scope="module")
def n_frames(jrdb_root) -> int:
    return int(np.load(jrdb_root / f"{SEQ}_world_truth.npz")["xy"].shape[0])


@pytest.fixture
def jrdb_copy(jrdb_root, tmp_path) -> Path:
    """A writable copy of the sample (in tmp, never in the repo) to break in tests."""
    root = tmp_path / "jrdb"
    shutil.copytree(jrdb_root, root)
    for p in root.rglob("*"):
        p.chmod(0o755 if p.is_dir() else 0o644)
    return root


def _labels(root: Path) -> Path:
    return root / "labels" / "labels_3d" / f"{SEQ}.json"


def _edit(path: Path, fn) -> None:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))


def test_jrdb_sample_reproduces_truth(jrdb_root, n_frames):
    assert n_frames == 90
    _check_truth(jrdb_root)


def test_jrdb_full_sample_reproduces_truth(shared_data):
    _check_truth(shared_data / "jrdb_format_sample")


def _check_truth(jrdb_root: Path) -> None:
    truth = np.load(jrdb_root / f"{SEQ}_world_truth.npz")
    s = masi_fast.load_jrdb(jrdb_root, SEQ)
    assert isinstance(s, Scene)
    assert s.fps == float(truth["fps"])
    # Columns: the file's label ids; match them to the truth's numeric ids.
    assert all(i.startswith("pedestrian:") for i in s.ids)
    assert [int(i.split(":")[1]) for i in s.ids] == truth["ids"].tolist()
    assert s.tracks.shape == truth["xy"].shape
    assert np.array_equal(np.isnan(s.tracks), np.isnan(truth["xy"]))
    np.testing.assert_allclose(s.tracks, truth["xy"], rtol=0, atol=1e-9)
    assert (s.kinds == "person").all()
    assert s.meta["skipped_frames_without_odometry"] == 0


def test_jrdb_timestamps_and_odometry_argument(jrdb_root):
    ts = json.loads((jrdb_root / "timestamps" / SEQ / "frames_pc.json").read_text())["data"]
    s = masi_fast.load_jrdb(jrdb_root, SEQ, odometry=jrdb_root / "odometry" / f"{SEQ}.json")
    np.testing.assert_array_equal(s.timestamps, [d["pointclouds"][0]["timestamp"] for d in ts])
    odo = json.loads((jrdb_root / "odometry" / f"{SEQ}.json").read_text())
    s2 = masi_fast.load_jrdb(jrdb_root, SEQ, odometry=odo)
    np.testing.assert_array_equal(s2.tracks, s.tracks)


def test_jrdb_max_distance_and_robot(jrdb_root):
    labels = json.loads(_labels(jrdb_root).read_text())["labels"]
    boxes = [b for v in labels.values() for b in v]
    far = sum(b["attributes"]["distance"] > 6.0 for b in boxes)
    assert 0 < far < len(boxes)
    full = masi_fast.load_jrdb(jrdb_root, SEQ)
    s = masi_fast.load_jrdb(jrdb_root, SEQ, max_distance=6.0, include_robot=True)
    assert s.meta["filtered_max_distance"] == far
    people = s.select(s.kinds == "person")
    assert int(people.present.sum()) == len(boxes) - far
    # Kept points are the same as without the filter.
    col = {k: j for j, k in enumerate(full.ids)}
    sel = full.tracks[:, [col[i] for i in people.ids]]
    keep = people.present
    np.testing.assert_array_equal(people.tracks[keep], sel[keep])
    # The robot column is the odometry position.
    odo = json.loads((jrdb_root / "odometry" / f"{SEQ}.json").read_text())["odometry"]
    robot = s.tracks[:, list(s.ids).index("robot")]
    assert s.kinds[list(s.ids).index("robot")] == "robot"
    first = odo["000000.pcd"]["position"]
    np.testing.assert_array_equal(robot[0], [first["x"], first["y"]])


def test_jrdb_anchor_first(jrdb_root):
    odo = json.loads((jrdb_root / "odometry" / f"{SEQ}.json").read_text())["odometry"]
    p0, q0 = odo["000000.pcd"]["position"], odo["000000.pcd"]["orientation"]
    yaw0 = math.atan2(
        2 * (q0["w"] * q0["z"] + q0["x"] * q0["y"]), 1 - 2 * (q0["y"] ** 2 + q0["z"] ** 2)
    )
    base = masi_fast.load_jrdb(jrdb_root, SEQ, include_robot=True)
    s = masi_fast.load_jrdb(jrdb_root, SEQ, include_robot=True, anchor="first")
    np.testing.assert_allclose(s.tracks[0, -1], [0.0, 0.0], atol=1e-12)
    c, si = math.cos(yaw0), math.sin(yaw0)
    d = base.tracks - [p0["x"], p0["y"]]
    want = np.stack([c * d[..., 0] + si * d[..., 1], -si * d[..., 0] + c * d[..., 1]], axis=-1)
    np.testing.assert_allclose(s.tracks, want, atol=1e-9)
    with pytest.raises(ValueError, match="anchor must be"):
        masi_fast.load_jrdb(jrdb_root, SEQ, anchor="last")


def test_jrdb_frames_without_odometry_are_counted(jrdb_copy, n_frames):
    odo_path = jrdb_copy / "odometry" / f"{SEQ}.json"
    labels = json.loads(_labels(jrdb_copy).read_text())["labels"]
    drop = ["000010.pcd", "000011.pcd", "000050.pcd"]
    _edit(odo_path, lambda d: [d["odometry"].pop(k) for k in drop])
    with pytest.warns(UserWarning, match=r"skipped \d+ boxes in 3 frames"):
        s = masi_fast.load_jrdb(jrdb_copy, SEQ)
    assert s.meta["skipped_frames_without_odometry"] == 3
    assert s.meta["skipped_boxes_without_odometry"] == sum(len(labels[k]) for k in drop)
    assert np.isnan(s.tracks[[10, 11, 50]]).all()
    assert s.n_frames == n_frames


def test_jrdb_tolerates_extra_fields_and_other_categories(jrdb_copy):
    def change(d):
        first = d["labels"]["000000.pcd"]
        first[0]["extra_field"] = {"anything": 1}
        first.append(dict(first[0], label_id="car:1"))
        d["extra_top"] = 3

    _edit(_labels(jrdb_copy), change)
    s = masi_fast.load_jrdb(jrdb_copy, SEQ)
    assert s.meta["filtered_other_categories"] == 1
    assert "car:1" not in s.ids
    s2 = masi_fast.load_jrdb(jrdb_copy, SEQ, categories=("pedestrian", "car"))
    assert "car:1" in s2.ids


@pytest.mark.parametrize(
    ("breaker", "match"),
    [
        (lambda p: p.write_text('{"labels": {"000000.pcd": [}'), r"malformed JSON \(labels\)"),
        (lambda p: p.write_text(""), "malformed JSON"),
        (lambda p: p.write_text('{"nolabels": {}}'), "expected"),
        (lambda p: p.write_text('{"labels": {}}'), "no labelled frames"),
        (
            lambda p: _edit(
                p, lambda d: d["labels"]["000003.pcd"].append(d["labels"]["000003.pcd"][0])
            ),
            r"frame '000003.pcd' box #\d+: label_id 'pedestrian:\d+' appears twice",
        ),
        (
            lambda p: _edit(
                p, lambda d: d["labels"]["000004.pcd"][1]["box"].update(cx=float("nan"))
            ),
            r"frame '000004.pcd' box #1 \(pedestrian:\d+\) box: field 'cx' must be a finite",
        ),
        (
            lambda p: _edit(p, lambda d: d["labels"]["000005.pcd"][0]["box"].pop("cy")),
            r"frame '000005.pcd' box #0 .*missing field 'cy'",
        ),
        (
            lambda p: _edit(p, lambda d: d["labels"].update({"frame_x.pcd": []})),
            "frame key 'frame_x.pcd'",
        ),
        (  # a digit to str.isdigit, no number to int (was int()'s message, naming no file)
            lambda p: _edit(p, lambda d: d["labels"].update({"².pcd": []})),
            "frame key '².pcd' is not of the form",
        ),
    ],
)
def test_jrdb_bad_labels(jrdb_copy, breaker, match):
    breaker(_labels(jrdb_copy))
    with pytest.raises(ValueError, match=match) as err:
        masi_fast.load_jrdb(jrdb_copy, SEQ)
    assert SEQ in str(err.value)


def test_jrdb_bad_odometry_and_paths(jrdb_copy, tmp_path):
    odo = jrdb_copy / "odometry" / f"{SEQ}.json"
    _edit(odo, lambda d: d["odometry"]["000007.pcd"]["orientation"].update(w="x"))
    with pytest.raises(ValueError, match=r"frame '000007.pcd' orientation: field 'w'"):
        masi_fast.load_jrdb(jrdb_copy, SEQ)
    with pytest.raises(ValueError, match="odometry file not found"):
        masi_fast.load_jrdb(jrdb_copy, SEQ, odometry=tmp_path / "none.json")
    with pytest.raises(ValueError, match="labels file not found"):
        masi_fast.load_jrdb(jrdb_copy, "no-such-seq")
    with pytest.raises(ValueError, match="max_distance must be"):
        masi_fast.load_jrdb(jrdb_copy, SEQ, max_distance=-1)
    with pytest.raises(ValueError, match="fps must be"):
        masi_fast.load_jrdb(jrdb_copy, SEQ, fps=0)


def test_jrdb_bad_timestamps(jrdb_copy, n_frames):
    ts = jrdb_copy / "timestamps" / SEQ / "frames_pc.json"
    _edit(ts, lambda d: d["data"][5]["pointclouds"][0].update(timestamp=0.0))
    with pytest.raises(ValueError, match="frames_pc.json: timestamps must increase: frame 5"):
        masi_fast.load_jrdb(jrdb_copy, SEQ)
    _edit(ts, lambda d: d["data"].pop())
    with pytest.raises(ValueError, match=f"no timestamp for frame {n_frames - 1}"):
        masi_fast.load_jrdb(jrdb_copy, SEQ)


def test_jrdb_without_timestamps_file(jrdb_copy, n_frames):
    shutil.rmtree(jrdb_copy / "timestamps")
    s = masi_fast.load_jrdb(jrdb_copy, SEQ)
    np.testing.assert_allclose(s.timestamps, np.arange(n_frames) / 15.0)
    assert s.meta["timestamps_from_file"] is False


# --- ETH / UCY --------------------------------------------------------------------------------
def _file_counts(path: Path):
    """Independent reading of a `frame id x y` file: agents, frames, grid length."""
    frames, ids = set(), set()
    for line in path.read_text().splitlines():
        if line.strip():
            f, i, _x, _y = line.split()
            frames.add(int(float(f)))
            ids.add(float(i))
    grid = (max(frames) - min(frames)) // 10 + 1
    return len(ids), len(frames), grid


def test_ethucy_counts_match_files(excerpts):
    files = sorted((excerpts / "ethucy").glob("*.txt"))
    assert len(files) == 2
    _check_counts(files)


def test_ethucy_counts_match_files_full(shared_data):
    files = sorted((shared_data / "ethucy" / "all_data").glob("*.txt"))
    assert len(files) == 8
    _check_counts(files)


def _check_counts(files: list[Path]) -> None:
    for f in files:
        s = masi_fast.load_ethucy(f)
        agents, frames, grid = _file_counts(f)
        assert s.n_agents == agents, f.name
        assert s.n_frames == grid, f.name
        assert int(s.present.any(axis=1).sum()) == frames, f.name
        assert s.fps == 2.5 and s.meta["frame_step"] == 10
        assert np.allclose(np.diff(s.timestamps), 0.4)


def test_ethucy_values_match_file(excerpts):
    _check_values(excerpts / "ethucy" / "biwi_eth_excerpt.txt")


def test_ethucy_values_match_file_full(shared_data):
    _check_values(shared_data / "ethucy" / "all_data" / "biwi_eth.txt")


def _check_values(f: Path) -> None:
    s = masi_fast.load_ethucy(f)
    col = {k: j for j, k in enumerate(s.ids)}
    f0 = s.meta["first_frame"]
    lines = f.read_text().splitlines()
    for line in lines[:: max(1, len(lines) // 300)]:
        fr, pid, x, y = (float(v) for v in line.split())
        np.testing.assert_array_equal(s.tracks[(int(fr) - f0) // 10, col[str(int(pid))]], [x, y])
    assert int(s.present.sum()) == len([ln for ln in lines if ln.strip()])


def test_ethucy_split_folder(excerpts, tmp_path):
    root = tmp_path / "split"
    names = {"train": ["biwi_eth", "crowds_zara01"], "val": ["crowds_zara01"], "test": ["biwi_eth"]}
    for part, stems in names.items():
        (root / part).mkdir(parents=True)
        for stem in stems:
            text = (excerpts / "ethucy" / f"{stem}_excerpt.txt").read_text()
            (root / part / f"{stem}.txt").write_text(text)
    split = masi_fast.load_ethucy(root)
    assert {k: sorted(v) for k, v in split.items()} == names
    _check_split(root)


def test_ethucy_split_folder_full(shared_data):
    root = shared_data / "ethucy" / "univ"
    _check_split(root)
    flat = masi_fast.load_ethucy(root / "test")
    assert sorted(flat) == ["students001", "students003"]


def _check_split(root: Path) -> None:
    split = masi_fast.load_ethucy(root)
    assert set(split) == {"train", "val", "test"}
    for part, scenes in split.items():
        stems = sorted(p.stem for p in (root / part).glob("*.txt"))
        assert sorted(scenes) == stems
        for stem, s in scenes.items():
            assert s.n_agents == _file_counts(root / part / f"{stem}.txt")[0]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "no track records"),
        ("0\t1\t1.0\n", r":1: expected 4 fields"),
        ("0\t1\t1.0\t2.0\n10\t1\tnan\t2.0\n", r":2: field 'x' is nan"),
        ("0\t1\t1.0\t2.0\n10\t1\t1.0\tinf\n", r":2: field 'y' is inf"),
        (
            "0\t1\t1.0\t2.0\n0\t1\t1.5\t2.0\n",
            r"agent id '1' appears twice in frame 0 \(lines 1 and 2\)",
        ),
        ("0\t1\tabc\t2.0\n", r":1: field 'x' is not a number"),
        ("0.5\t1\t1.0\t2.0\n", r":1: field 'frame' must be a whole number"),
        ("0\t1\t1.0\t2.0\n15\t1\t1.0\t2.0\n", r":2: frame 15 is not on the grid of frame_step 10"),
    ],
)
def test_ethucy_bad_input(tmp_path, text, match):
    p = tmp_path / "seq.txt"
    p.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        masi_fast.load_ethucy(p)
    assert "seq.txt" in str(err.value)


def test_ethucy_options(tmp_path):
    p = tmp_path / "seq.txt"
    p.write_text("0 1.0 1.0 2.0\n6 1.0 2.0 2.0\n12 2.0 0.0 0.0\n")
    s = masi_fast.load_ethucy(p, frame_step=None, fps=5.0)
    assert s.meta["frame_step"] == 6 and s.n_frames == 3 and s.ids.tolist() == ["1", "2"]
    with pytest.raises(ValueError, match="fps must be"):
        masi_fast.load_ethucy(p, fps=-2.5)
    with pytest.raises(ValueError, match="no such ETH/UCY"):
        masi_fast.load_ethucy(tmp_path / "missing.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no .txt"):
        masi_fast.load_ethucy(tmp_path / "empty")


# --- TrajNet++ ----------------------------------------------------------------------------------
def _trajnet_lines():
    yield {"scene": {"id": 0, "p": 1, "s": 0, "e": 8, "fps": 2.5, "tag": [1, []]}}
    for f in range(0, 12, 2):
        yield {"track": {"f": f, "p": 1, "x": 0.1 * f, "y": 1.0}}
        if f >= 4:
            yield {"track": {"f": f, "p": 7, "x": -1.0, "y": 0.2 * f, "prediction_number": 0}}


def test_trajnet_frame_step_when_every_frame_is_two_steps_apart(tmp_path):
    p = tmp_path / "t.ndjson"
    p.write_text(
        "".join(
            json.dumps({"track": {"f": f, "p": 1, "x": 0.1 * f, "y": 0.0}}) + "\n" for f in (0, 20)
        )
    )
    guessed = masi_fast.load_trajnet(p)  # frames 0 and 20 read as consecutive steps
    assert guessed.timestamps.tolist() == [0.0, 0.4]
    given = masi_fast.load_trajnet(p, frame_step=10)  # 2.5 fps at a 10-frame step
    assert given.timestamps.tolist() == [0.0, 0.4, 0.8] and given.n_frames == 3
    assert np.isnan(given.tracks[1, 0]).all()


@pytest.mark.parametrize("odd", ["", "0 2.5 0.0 0.0\n"])
def test_ethucy_number_ids_are_one_agent_whichever_parse_reads_the_file(tmp_path, odd):
    """ "1e0" and "1" are one pedestrian in the vectorised parse (numpy reads numbers); a
    non-integral id elsewhere ("2.5") sends the file line by line, which kept "1e0" apart."""
    p = tmp_path / "ids.txt"
    p.write_text("0 1e0 0.0 0.0\n10 1 0.4 0.0\n20 1.0 0.8 0.0\n" + odd)
    s = masi_fast.load_ethucy(p)
    assert s.ids.tolist()[:1] == ["1"] and len(s.ids) == 1 + bool(odd)
    np.testing.assert_allclose(s.tracks[:, 0, 0], [0.0, 0.4, 0.8])


def test_trajnet(tmp_path):
    p = tmp_path / "a.ndjson"
    p.write_text("\n".join(json.dumps(r) for r in _trajnet_lines()) + "\n")
    s = masi_fast.load_trajnet(p)
    assert s.ids.tolist() == ["1", "7"] and s.fps == 2.5 and s.n_frames == 6
    np.testing.assert_allclose(s.tracks[:, 0, 0], 0.1 * np.arange(0, 12, 2))
    assert np.isnan(s.tracks[:2, 1]).all() and not np.isnan(s.tracks[2:, 1]).any()
    assert s.meta["trajnet_scenes"] == [{"id": 0, "p": 1, "s": 0, "e": 8}]
    with pytest.raises(ValueError, match="fps=5.0 given but the file's scenes say fps=2.5"):
        masi_fast.load_trajnet(p, fps=5)
    with p.open("a") as fh:
        fh.write(json.dumps({"comment": "hi"}) + "\n")
    with pytest.warns(UserWarning, match="skipped 1 lines"):
        s2 = masi_fast.load_trajnet(p)
    assert s2.meta["skipped_records"] == 1


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        (['{"track": {"f": 0, "p": 1, "x": 0.0}}'], r":1: track lacks the field 'y'"),
        (['{"track": {"f": 0, "p": 1, "x": 0.0, "y": 0.0}}', "{not json"], r":2: malformed JSON"),
        (['{"track": {"f": 0, "p": 1, "x": "a", "y": 0.0}}'], r":1: track field 'x' must be"),
        (['{"track": {"f": 0, "p": 1, "x": NaN, "y": 0.0}}'], r":1: field 'x' is nan"),
        (['{"scene": {"id": 0, "p": 1}}'], r":1: scene lacks the fields \['s', 'e'\]"),
        (['{"scene": {"id": 0, "p": 1, "s": 0, "e": 1}}'], "no track records"),
        (["[1, 2]"], r":1: expected a JSON object"),
        # null was the agent "None", merged with a "None" string id
        (['{"track": {"f": 0, "p": null, "x": 0.0, "y": 0.0}}'], r":1: track field 'p' must be"),
        (['{"track": {"f": 0, "p": [1], "x": 0.0, "y": 0.0}}'], r":1: track field 'p' must be"),
        (['{"track": {"f": 0, "p": true, "x": 0.0, "y": 0.0}}'], r":1: track field 'p' must be"),
        (['{"track": {"f": 0, "p": NaN, "x": 0.0, "y": 0.0}}'], r":1: track field 'p' must be"),
    ],
)
def test_trajnet_bad_input(tmp_path, lines, match):
    p = tmp_path / "b.ndjson"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=match):
        masi_fast.load_trajnet(p)


# --- CSV ----------------------------------------------------------------------------------------
def test_csv_with_kinds_and_fps_comment(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text(
        "# fps = 10\n"
        "frame,agent_id,x,y,kind\n"
        "0,alice,0.0,0.0,person\n0,r1,1.0,1.0,robot\n0,till,5.0,5.0,object\n"
        "1,alice,0.1,0.0,person\n1,till,5.0,5.0,object\n"
        "2,alice,0.2,0.0,person\n2,r1,1.2,1.0,robot\n2,till,5.0,5.0,object\n"
    )
    s = masi_fast.load_csv(p)
    assert s.fps == 10.0 and s.n_frames == 3
    assert dict(zip(s.ids, s.kinds, strict=True)) == {
        "alice": "person",
        "r1": "robot",
        "till": "object",
    }
    assert s.objects == {"till": (5.0, 5.0)} and s.static.tolist() == [
        s.ids[j] == "till" for j in range(3)
    ]
    r1 = list(s.ids).index("r1")
    assert np.isnan(s.tracks[1, r1]).all()
    np.testing.assert_allclose(s.timestamps, [0.0, 0.1, 0.2])


def test_csv_units_unknown_columns_and_default_fps(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("agent_id,frame,x,y,speed\n1,0,100,250,3\n1,1,200,250,3\n")
    with pytest.warns(UserWarning) as rec:
        s = masi_fast.load_csv(p, units="cm")
    msgs = " ".join(str(w.message) for w in rec)
    assert "ignored unknown columns ['speed']" in msgs and "assuming 15 fps" in msgs
    np.testing.assert_allclose(s.tracks[:, 0], [[1.0, 2.5], [2.0, 2.5]])
    assert s.meta["ignored_columns"] == ["speed"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        p.write_text("frame,agent_id,x,y\n0,1,1,2\n")
        assert masi_fast.load_csv(p, fps=2.5).fps == 2.5
    with pytest.raises(ValueError, match="units must be one of"):
        masi_fast.load_csv(p, units="feet")
    with pytest.raises(ValueError, match="fps must be"):
        masi_fast.load_csv(p, fps=float("nan"))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty CSV"),
        ("frame,id,x,y\n0,1,0,0\n", r":1: header lacks the columns \['agent_id'\]"),
        ("frame,agent_id,x,y\n0,1,0\n", r":2: expected 4 fields, got 3"),
        (
            "frame,agent_id,x,y\n0,1,0,0\n0,1,1,1\n",
            r"agent id '1' appears twice in frame 0 \(lines 2 and 3\)",
        ),
        ("frame,agent_id,x,y\n0,1,nan,0\n", r":2: field 'x' is nan"),
        ("frame,agent_id,x,y\n0,1,0,inf\n", r":2: field 'y' is inf"),
        ("frame,agent_id,x,y,kind\n0,1,0,0,cat\n", r":2: field 'kind' must be one of"),
        ("frame,agent_id,x,y,kind\n0,1,0,0,person\n1,1,0,0,robot\n", r":3: agent '1' has kind"),
        ("frame,agent_id,x,y,kind\n0,o,0,0,object\n1,o,1,0,object\n", "object 'o' must be present"),
        ("# fps = 10\nframe,agent_id,x,y\n0,1,0,0\n", None),
        ("frame,agent_id,x,y,x\n0,1,0,0,0\n", "duplicate column names"),
        # a quoted field over two lines (was zip()'s 'argument 2 is shorter than argument 1')
        ('frame,agent_id,x,y\n0,"a\nb",1,2\n1,a,1,2\n', r":2: a quoted field runs on to line 3"),
        ('frame,"agent\n_id",x,y\n0,a,1,2\n', r":1: a quoted field runs on to line 2"),
        ('frame,agent_id,x,y\n0,a,1,2\n\n# c\n1,"b,1,2\n2,a,1,2\n', r":5: .* to line 6"),
    ],
)
def test_csv_bad_input(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    if match is None:  # the fps comment disagrees with the argument
        with pytest.raises(ValueError, match=r"fps=2.5 given but the file says"):
            masi_fast.load_csv(p, fps=2.5)
        return
    with pytest.raises(ValueError, match=match) as err:
        masi_fast.load_csv(p, fps=1.0)
    assert "bad.csv" in str(err.value)


def test_csv_fps_comments(tmp_path):
    p = tmp_path / "c.csv"
    rows = "frame,agent_id,x,y\n0,1,0,0\n1,1,0.1,0\n"
    for comment, fps in (("# fps = 2.5", 2.5), ("# FPS: 10", 10.0), ("# fps 15", 15.0)):
        p.write_text(f"{comment}\n{rows}")
        assert masi_fast.load_csv(p).fps == fps, comment
    p.write_text("# fps of the camera was 25, resampled\n# fps = 2.5\n" + rows)
    assert masi_fast.load_csv(p).fps == 2.5  # a sentence about fps is a comment (it raised)
    p.write_text("# fps = 2.5\n# fps = 15\n" + rows)
    with pytest.raises(ValueError, match=r"c.csv:2: a second '# fps' comment, 15, after 2.5"):
        masi_fast.load_csv(p)  # the last one won silently
    p.write_text("# fps = 2.5\n# fps: 2.5\n" + rows)
    assert masi_fast.load_csv(p).fps == 2.5  # the same rate twice is fine


def test_csv_round_trip_of_a_scene(tmp_path):
    rng = np.random.default_rng(5)
    tracks = rng.normal(size=(6, 3, 2))
    tracks[1:3, 2] = np.nan
    rows = ["frame,agent_id,x,y"]
    for f in range(6):
        for j in range(3):
            if not np.isnan(tracks[f, j, 0]):
                rows.append(f"{f},a{j},{float(tracks[f, j, 0])!r},{float(tracks[f, j, 1])!r}")
    p = tmp_path / "s.csv"
    p.write_text("\n".join(rows) + "\n")
    s = masi_fast.load_csv(p, fps=4.0)
    assert s.ids.tolist() == ["a0", "a1", "a2"]
    np.testing.assert_array_equal(s.tracks, tracks)


# --- objects ------------------------------------------------------------------------------------
def test_load_objects_toml_and_json(tmp_path):
    t = tmp_path / "o.toml"
    t.write_text(
        '[[object]]\nname = "order_point"\nx = 1.5\ny = -2\n\n'
        '[[object]]\nname = "door"\nx = 0\ny = 0\n'
    )
    objs = masi_fast.load_objects(t)
    assert objs == {"order_point": (1.5, -2.0), "door": (0.0, 0.0)}
    assert list(objs) == ["order_point", "door"]
    j = tmp_path / "o.json"
    j.write_text(json.dumps({"objects": [{"name": "till", "x": 3, "y": 4, "note": "by the wall"}]}))
    with pytest.warns(UserWarning, match=r"ignored object fields \['note'\]"):
        assert masi_fast.load_objects(j) == {"till": (3.0, 4.0)}
    packaged = Path(masi_fast.__file__).parent / "data" / "cafe_objects.toml"
    cafe = masi_fast.load_objects(packaged)
    assert {"entrance_door", "order_point", "checkout", "water_station"} <= set(cafe)


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("a.toml", "[[object]]\nname = 'a'\nx = 1\n", r"object #0 lacks the field 'y'"),
        ("a.toml", "[[object]\n", "malformed TOML"),
        ("a.json", "{", "malformed JSON"),
        (
            "a.json",
            '[{"name": "a", "x": 1, "y": "2"}]',
            r"object #0 \('a'\): field 'y' must be a finite",
        ),
        (
            "a.json",
            '[{"name": "a", "x": 1, "y": 2}, {"name": "a", "x": 0, "y": 0}]',
            "duplicate object name 'a'",
        ),
        ("a.json", '{"things": []}', "expected one top-level"),
        ("a.json", '[{"name": "", "x": 1, "y": 2}]', "'name' must be a non-empty"),
        ("a.yaml", "x: 1", r"must end in .toml or .json"),
    ],
)
def test_load_objects_bad(tmp_path, name, text, match):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        masi_fast.load_objects(p)
    assert name in str(err.value)


def test_ethucy_fast_and_checked_parsers_agree(excerpts, monkeypatch):
    _check_parsers(sorted((excerpts / "ethucy").glob("*.txt")), monkeypatch)


def test_ethucy_fast_and_checked_parsers_agree_full(shared_data, monkeypatch):
    names = ("biwi_eth.txt", "uni_examples.txt")
    _check_parsers([shared_data / "ethucy" / "all_data" / n for n in names], monkeypatch)


def _check_parsers(files: list[Path], monkeypatch) -> None:
    from masi_fast.loaders import ethucy as loaders

    for f in files:
        fast = masi_fast.load_ethucy(f)
        assert loaders._fast_ethucy(f, f.read_text(), 2.5, 10) is not None
        with monkeypatch.context() as m:
            m.setattr(loaders, "_fast_ethucy", lambda *a: None)
            slow = masi_fast.load_ethucy(f)
        assert fast.tracks.tobytes() == slow.tracks.tobytes()
        assert fast.ids.tolist() == slow.ids.tolist()
        assert fast.timestamps.tobytes() == slow.timestamps.tobytes()


@st.composite
def sparse_tracks(draw):
    t = draw(st.integers(1, 6))
    n = draw(st.integers(1, 4))
    xy = draw(
        hnp.arrays(np.float64, (t, n, 2), elements=st.floats(-1e4, 1e4, allow_subnormal=False))
    )
    present = draw(hnp.arrays(np.bool_, (t, n)))
    present[0, 0] = present[-1, 0] = True  # the grid spans every frame
    present[:, 0] |= draw(st.booleans())  # sometimes one stationary-or-not full track
    xy[~present] = np.nan
    return xy


@settings(max_examples=40, deadline=None)
@given(sparse_tracks(), st.sampled_from([1, 10]), st.integers(0, 500))
def test_text_loaders_round_trip(tmp_path_factory, tracks, step, first):
    """Random scenes written as ETH/UCY, CSV and TrajNet++ load back exactly."""
    tmp = tmp_path_factory.mktemp("rt")
    t, n, _ = tracks.shape
    recs = [
        (first + step * f, j, float(tracks[f, j, 0]), float(tracks[f, j, 1]))
        for f in range(t)
        for j in range(n)
        if not np.isnan(tracks[f, j, 0])
    ]
    (tmp / "e.txt").write_text("".join(f"{f}\t{j}.0\t{x!r}\t{y!r}\n" for f, j, x, y in recs))
    (tmp / "c.csv").write_text(
        "frame,agent_id,x,y\n" + "".join(f"{f},{j},{x!r},{y!r}\n" for f, j, x, y in recs)
    )
    (tmp / "t.ndjson").write_text(
        "".join(
            json.dumps({"track": {"f": f, "p": j, "x": x, "y": y}}) + "\n" for f, j, x, y in recs
        )
    )
    seen = sorted({j for _, j, _, _ in recs})
    want = tracks[:, seen]
    scenes = [
        masi_fast.load_ethucy(tmp / "e.txt", frame_step=step),
        masi_fast.load_csv(tmp / "c.csv", fps=2.5, frame_step=step),
        masi_fast.load_trajnet(tmp / "t.ndjson"),
    ]
    for s in scenes:
        assert s.ids.tolist() == [str(j) for j in seen]
        # TrajNet infers the step (the gcd of the frame differences): a multiple of ours.
        k = 1
        if t > 1:
            assert s.meta["frame_step"] % step == 0
            k = s.meta["frame_step"] // step
        np.testing.assert_array_equal(s.tracks, want[::k])
        assert np.isnan(np.delete(want, np.s_[::k], axis=0)).all()
        assert s.meta["first_frame"] == first


def test_a_byte_order_mark_is_not_data_and_long_integer_ids_stay_distinct(tmp_path):
    """Excel's "CSV UTF-8" and Notepad start files with a BOM: it was read as part of the first
    header name / frame number. Integer ids went through a float, which merged ids that
    differ beyond 2**53 into one track."""
    csv = tmp_path / "b.csv"
    csv.write_text("frame,agent_id,x,y\n0,a,1,2\n1,a,1.5,2\n", encoding="utf-8-sig")
    assert masi_fast.load_csv(csv, fps=2.5).ids.tolist() == ["a"]
    eth = tmp_path / "e.txt"
    eth.write_text("0 1 1.0 2.0\n10 1 1.5 2.0\n", encoding="utf-8-sig")
    assert masi_fast.load_ethucy(eth).ids.tolist() == ["1"]
    objects = tmp_path / "o.toml"
    objects.write_text('[[object]]\nname = "bar"\nx = 1.0\ny = 2.0\n', encoding="utf-8-sig")
    assert masi_fast.load_objects(objects) == {"bar": (1.0, 2.0)}
    big = tmp_path / "i.txt"
    big.write_text("0 10000000000000001 1.0 2.0\n10 10000000000000000 5.0 5.0\n")
    scene = masi_fast.load_ethucy(big)
    assert sorted(scene.ids.tolist()) == ["10000000000000000", "10000000000000001"]
    assert scene.present.sum() == 2 and scene.present.sum(axis=0).tolist() == [1, 1]


def test_jrdb_two_keys_naming_one_frame_are_refused(tmp_path):
    """'000001.pcd' and '1.pcd' are both frame 1: one replaced the other's boxes (or pose)
    without a word."""
    (tmp_path / "labels" / "labels_3d").mkdir(parents=True)
    (tmp_path / "odometry").mkdir()

    def box(cx):
        return {"label_id": "pedestrian:1", "box": {"cx": cx, "cy": 0.0}}

    pose = {"position": {"x": 0.0, "y": 0.0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    labels = tmp_path / "labels" / "labels_3d" / "s.json"
    odometry = tmp_path / "odometry" / "s.json"
    frames = {"000000.pcd": [box(1.0)], "000001.pcd": [box(2.0)]}
    labels.write_text(json.dumps({"labels": {**frames, "1.pcd": [box(9.0)]}}))
    odometry.write_text(json.dumps({"odometry": {"000000.pcd": pose, "000001.pcd": pose}}))
    with pytest.raises(ValueError, match="keys '000001.pcd' and '1.pcd' both name frame 1"):
        masi_fast.load_jrdb(tmp_path, "s")
    labels.write_text(json.dumps({"labels": frames}))
    assert masi_fast.load_jrdb(tmp_path, "s").tracks[:, 0, 0].tolist() == [1.0, 2.0]
    odometry.write_text(json.dumps({"odometry": {"0.pcd": pose, "000000.pcd": pose}}))
    with pytest.raises(ValueError, match="both name frame 0"):
        masi_fast.load_jrdb(tmp_path, "s")


def test_ethucy_trailing_comments_read_alike_whatever_the_ids():
    """The vectorised parse (numeric ids) dropped a trailing '# ...' and the line-by-line one
    (text ids) refused it: one text id elsewhere changed how the whole file read."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "c.txt"
        path.write_text("0 1 1.0 2.0  # first\n10 1 1.5 2.0\n10 ped_2 3.0 3.0\n")
        scene = masi_fast.load_ethucy(path)
    assert scene.ids.tolist() == ["1", "ped_2"]
    np.testing.assert_array_equal(scene.tracks[:, 0], [[1.0, 2.0], [1.5, 2.0]])


def test_a_wrong_frame_number_does_not_ask_for_gigabytes(tmp_path):
    """The frame grid runs from the first frame to the last: one frame of 10**9 in a 25-byte
    file made 100 million frames (6 GB); more than 2**24 steps is refused, naming the frames."""
    p = tmp_path / "gap.txt"
    p.write_text("0 1 1 1\n1000000000 1 2 2\n")
    with pytest.raises(ValueError, match=r"gap.txt: frames 0 to 1000000000 make a grid of "):
        masi_fast.load_ethucy(p)
    p.write_text("0 1 1 1\n10 1 2 2\n")
    assert masi_fast.load_ethucy(p).n_frames == 2


def test_resampling_a_scene_of_absurd_times_is_refused_not_a_hang(tmp_path):
    """'# fps = 1e-29' puts frame 1 at 1e29 s: the grid search's loop no longer advanced (a
    step does not change 1e29) and never ended; now a bounded search and a refused grid."""
    from masi_fast.scene import last_step

    assert abs(last_step(0.0, 1e29, 2.5) - 2.5e29) < 1e-9 * 2.5e29  # returns, near the end
    p = tmp_path / "slow.csv"
    p.write_text("# fps = 1e-29\nframe,agent_id,x,y\n0,a,0,0\n1,a,1,1\n")
    scene = masi_fast.load_csv(p)
    with pytest.raises(ValueError, match="resample: 1e.29 s at 2.5 fps is .* steps, more than"):
        scene.resample(2.5)


def test_an_id_of_digit_like_characters_is_text():
    """'²' is a digit to str.isdigit but no number int() reads: the sort key raised, and a
    stream frame naming it was refused half-applied."""
    from masi_fast.loaders.records import natural_key, sorted_columns

    assert natural_key("²") == ((1, 0, "²"),)
    assert list(sorted_columns(["p10", "²", "p9"])) == ["p9", "p10", "²"]


def test_jrdb_timestamps_are_matched_by_their_urls_frame(jrdb_copy):
    """Each timestamp entry names its point cloud (".../000123.pcd"): a file that lists other
    frames, or in another order, gives each frame its own time (it was read by position)."""
    path = jrdb_copy / "timestamps" / SEQ / "frames_pc.json"
    data = json.loads(path.read_text())
    want = masi_fast.load_jrdb(jrdb_copy, SEQ).timestamps
    _edit(path, lambda d: d.update(data=d["data"][::-1]))  # the same entries, reversed
    np.testing.assert_array_equal(masi_fast.load_jrdb(jrdb_copy, SEQ).timestamps, want)
    _edit(path, lambda d: d.update(data=d["data"][:-1] + d["data"][-2:-1]))  # a frame twice
    with pytest.raises(ValueError, match=r"two timestamps for frame \d+ \(their urls\)"):
        masi_fast.load_jrdb(jrdb_copy, SEQ)
    without = [
        {"pointclouds": [{"timestamp": e["pointclouds"][0]["timestamp"]}]} for e in data["data"]
    ]
    _edit(path, lambda d: d.update(data=without))  # no urls: by position, as before
    np.testing.assert_array_equal(masi_fast.load_jrdb(jrdb_copy, SEQ).timestamps, want)


def test_deep_nesting_and_huge_integers_are_value_errors_naming_the_file(tmp_path):
    """200,000 '[' was a RecursionError and a 400-digit coordinate an OverflowError (objects,
    TrajNet); each is now the loader's ValueError naming the file (and line)."""
    big = "1" + "0" * 400
    cases = [
        (
            "o.json",
            '{"objects": [{"name": "bar", "x": BIG, "y": 1}]}'.replace("BIG", big),
            masi_fast.load_objects,
            r"o.json: object #0 \('bar'\): field 'x' must be a finite",
        ),
        ("deep.json", "[" * 200_000, masi_fast.load_objects, "deep.json: malformed JSON: nested"),
        (
            "t.ndjson",
            '{"track": {"f": 0, "p": 1, "x": BIG, "y": 1}}\n'.replace("BIG", big),
            masi_fast.load_trajnet,
            "t.ndjson:1: track field 'x' is too large for a number",
        ),
        (
            "f.ndjson",
            '{"track": {"f": BIG, "p": 1, "x": 1, "y": 1}}\n'.replace("BIG", big),
            masi_fast.load_trajnet,
            "f.ndjson:1: track field 'f' must be a whole frame number",
        ),
        (
            "d.ndjson",
            "[" * 200_000 + "\n",
            masi_fast.load_trajnet,
            "d.ndjson:1: malformed JSON: nested too deeply",
        ),
    ]
    for name, text, load, told in cases:
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=told):
            load(tmp_path / name)
