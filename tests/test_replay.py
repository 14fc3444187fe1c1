"""Replays: every picture draws the scene's agents, the ego's cluster and the predictions it
claims, as a GIF (its frames counted), an HTML player (its drawing run in node when present)
and, without ffmpeg, a clear refusal of MP4."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import torch
from PIL import Image

import masi_fast
from masi_model.model import DARNN
from masi_model.replay import replay, write_replay
from masi_model.stream import Predictor

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FPS, H, F, R, NSTAR = 10.0, 4, 6, 2.0, 3


def _scene() -> masi_fast.Scene:
    """Six people crossing a 6 m room, a robot driving through it, one person leaving early
    and one arriving late, and a key object."""
    rng = np.random.default_rng(4)
    steps, n = 50, 6
    start = rng.uniform(0, 6, (n, 2))
    vel = rng.normal(0, 0.06, (n, 2))
    tracks = start + np.arange(steps)[:, None, None] * vel
    tracks[35:, 0] = np.nan
    tracks[:20, 1] = np.nan
    robot = np.stack([np.linspace(0, 6, steps), np.full(steps, 3.0)], axis=1)[:, None]
    ids = [f"p{i}" for i in range(n)] + ["robot"]
    kinds = ["person"] * n + ["robot"]
    scene = masi_fast.Scene(np.concatenate([tracks, robot], axis=1), ids, kinds, FPS, name="room")
    return scene.with_objects({"bar": (3.0, 1.0)})


def _predictors(scene):
    torch.manual_seed(0)
    common = {"radius": R, "history": H, "future": F, "n_members": NSTAR, "fps": FPS}
    ts = Predictor(DARNN(NSTAR + 1, H, F, hidden=8), framework="ts", **common)
    cv = Predictor.constant_velocity(
        fps=FPS, radius=R, history=H, horizon_s=F / FPS, n_members=NSTAR
    )
    return [ts, cv]


def _present(scene, frame: int) -> int:
    return int((~np.isnan(scene.tracks[frame, :, 0])).sum())


def test_gif_frames_show_the_scene_and_the_cluster(tmp_path):
    scene = _scene()
    out = replay(
        scene,
        _predictors(scene),
        tmp_path / "r.gif",
        start_s=1.0,
        duration_s=3.5,
        every=2,
        progress=False,
    )
    assert out.ego == "robot"  # the robot is followed when there is one
    assert [p.frame for p in out.pictures] == list(range(10, 45, 2))
    with Image.open(out.path) as gif:
        assert gif.n_frames == out.frames == 18
        assert gif.info["duration"] == 200  # every 2nd step at 10 fps
        size = gif.size
    assert size[0] == 990
    for pic, drawn in zip(out.pictures, out.drawn):
        assert drawn["agents"] == _present(scene, pic.frame)  # objects included
        assert pic.ego == "robot"
        members = [ln.member for ln in pic.links]
        assert drawn["links"] == sum(_present_id(scene, pic.frame, m) for m in members)
        # ego + members, for the truth, F^ts and constant velocity
        assert set(pic.paths) == {"truth", "ts", "cv"}
        assert all(len(v) == 1 + len(members) for v in pic.paths.values())
        assert drawn["paths"] >= 3
        # every path starts where its own series is now (the cv paths used to start at the
        # first predictor's links, and the player failed on a link that had left)
        now = scene.tracks[pic.frame]
        col = {i: j for j, i in enumerate(scene.ids.tolist())}
        for name, arr in pic.paths.items():
            np.testing.assert_array_equal(arr[0][0], pic.ego_xy)
            if name == "truth":
                for ln, path in zip(pic.links, arr[1:]):
                    np.testing.assert_array_equal(path[0], now[col[ln.member]])
        for ln in pic.links:  # the shown states are the predictor's / the scene's
            assert len(ln.predicted) == 4 or ln.predicted == "out"
    # The robot's members at a frame are the cluster rule's (R = 2 m over the history).
    pic = out.pictures[5]
    rob = list(scene.ids).index("robot")
    hist = scene.tracks[pic.frame - H + 1 : pic.frame + 1]
    d = np.sqrt(((hist - hist[:, rob : rob + 1]) ** 2).sum(-1))
    near = {scene.ids[j] for j in np.flatnonzero((d <= R).any(axis=0)) if j != rob}
    assert {ln.member for ln in pic.links} <= near
    assert len(pic.links) == min(len(near), NSTAR)


def _present_id(scene, frame, ident) -> int:
    j = list(scene.ids).index(ident)
    return int(not np.isnan(scene.tracks[frame, j, 0]))


HARNESS = r"""
const fs = require("fs");
const page = fs.readFileSync(process.argv[2], "utf8");
const script = page.split("<script>")[1].split("</script>")[0];
const calls = [];
function ctx() {
  let fill = null;
  return new Proxy({}, {
    get(t, k) {
      if (k === "fill") return () => calls.push(fill);
      if (k in t) return t[k];
      return () => {};
    },
    set(t, k, v) { if (k === "fillStyle") fill = v; t[k] = v; return true; },
  });
}
const els = {};
global.document = { getElementById(id) {
  return els[id] = els[id] || { id, width: 760, height: 520, style: {}, getContext: ctx };
} };
global.setInterval = () => 0; global.clearInterval = () => {};
eval(script + "; global.D = D; global.draw = draw;");
const out = [];
for (let i = 0; i < D.frames.length; i++) {
  calls.length = 0;
  draw(i);
  const count = c => calls.filter(x => x === c).length;
  out.push({agents: count(D.kinds.person) + count(D.kinds.robot),
            objects: count(D.kinds.object), panel: els.panel.textContent});
}
console.log(JSON.stringify(out));
"""


def test_html_player_draws_every_agent_of_every_frame(tmp_path):
    scene = _scene()
    out = replay(
        scene,
        _predictors(scene),
        tmp_path / "r.html",
        start_s=1.0,
        duration_s=3.0,
        every=3,
        progress=False,
    )
    page = out.path.read_text()
    data = json.loads(page.split("const D = ", 1)[1].split(";\n", 1)[0])
    assert len(data["frames"]) == out.frames == 10
    for frame, pic, drawn in zip(data["frames"], out.pictures, out.drawn):
        assert len(frame["agents"]) + len(data["objects"]) == _present(scene, pic.frame)
        assert drawn["agents"] == _present(scene, pic.frame)
        assert set(frame["paths"]) == {"truth", "ts", "cv"}
    assert data["objects"] == [["bar", 3.0, 1.0]]
    # The same pictures, the first second only, to a gif: no prediction runs again.
    short = write_replay(out, tmp_path / "short.gif", duration_s=1.0, progress=False)
    assert short.frames == 4 and [p.frame for p in short.pictures] == [10, 13, 16, 19]
    with Image.open(short.path) as gif:
        assert gif.n_frames == 4
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the player's drawing is not run")
    script = tmp_path / "harness.js"
    script.write_text(HARNESS)
    res = subprocess.run(
        [node, str(script), str(out.path)], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    counted = json.loads(res.stdout)
    for got, pic in zip(counted, out.pictures):
        movers = _present(scene, pic.frame) - 1
        assert got["agents"] == movers and got["objects"] == 1
        assert got["panel"].startswith("cluster of robot")


def test_bad_replays_are_refused(tmp_path, monkeypatch):
    scene = _scene()
    preds = _predictors(scene)
    with pytest.raises(ValueError, match="must end in .gif, .mp4, .html"):
        replay(scene, preds, tmp_path / "r.avi")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(FileNotFoundError, match="needs ffmpeg on the PATH"):
        replay(scene, preds, tmp_path / "r.mp4")
    with pytest.raises(ValueError, match="is not an id of the scene"):
        replay(scene, preds, tmp_path / "r.gif", ego="nobody")
    with pytest.raises(ValueError, match="has no frame in"):
        replay(scene, preds, tmp_path / "r.gif", start_s=100.0)
    with pytest.raises(ValueError, match="every must be an integer >= 1"):
        replay(scene, preds, tmp_path / "r.gif", every=0)
    empty = masi_fast.Scene(np.zeros((0, 1, 2)), ["a"], ["person"], FPS)
    with pytest.raises(ValueError, match="is empty"):  # was an IndexError
        replay(empty, preds, tmp_path / "r.gif")
    assert not list(tmp_path.iterdir())  # nothing half-written
    # an output that is a folder, or in none, refused before any work (was after the drawing)
    (tmp_path / "dir.gif").mkdir()
    with pytest.raises(IsADirectoryError, match="dir.gif is a directory"):
        replay(scene, preds, tmp_path / "dir.gif")
    with pytest.raises(FileNotFoundError, match="output folder .*nowhere does not exist"):
        replay(scene, preds, tmp_path / "nowhere" / "r.gif")


def test_predictors_with_other_key_objects_replay_a_scene_without_them(tmp_path):
    """A café model's predictors carry the café's objects; a scene without them used to raise
    KeyError (its members were looked up as scene columns). The replay uses the scene's own
    objects and gives the predictors theirs back."""
    scene = _scene()
    preds = _predictors(scene)
    for p in preds:
        p.objects = {"table_1": np.array([0.5, 3.2])}  # by the robot, the ego
    out = replay(scene, preds, tmp_path / "r.html", duration_s=1.0, progress=False)
    assert out.frames > 0 and out.path.is_file()
    assert all(list(p.objects) == ["table_1"] for p in preds)


def test_the_truth_is_unknown_where_the_ego_is_not_tracked_ahead():
    from masi_model.replay.pictures import _true_states

    scene = _scene()
    preds = _predictors(scene)
    got = _true_states(scene, 30, 0, [2, 3], 3, preds[0], "c1")  # p0 tracked until frame 34
    assert got is not None and got.shape == (2,)
    assert _true_states(scene, 32, 0, [2, 3], 3, preds[0], "c1") is None  # 34 -> 35: gone


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_mp4_is_written_with_ffmpeg(tmp_path):
    scene = _scene()
    out = replay(scene, _predictors(scene), tmp_path / "r.mp4", duration_s=1.0, progress=False)
    assert out.path.stat().st_size > 1000 and out.frames == 4
