"""The online predictor: a recorded scene replayed frame by frame gives the offline pipeline's
batches and predictions; resampling is Scene.resample of the frames so far; every bad frame is
a clear error that changes nothing; poses, ego selection, empty frames and the summary."""

from __future__ import annotations

import io
import json
from dataclasses import replace

import numpy as np
import pytest
import torch

import masi_fast
from masi_fast.scene import GRID_TOL
from masi_model.evaluation import predict_batch
from masi_model.evaluation.baselines import ConstantVelocity, Persistence
from masi_model.evaluation.labels import DEFAULT_OPTIONS
from masi_model.evaluation.own_frame import Windows, with_own_tracks
from masi_model.model import DARNN
from masi_model.stream import (
    Predictor,
    TrackHistory,
    frame_from_json,
    replay_frames,
    stream_lines,
)
from masi_model.windows.dataset import ClusterDataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")

H, F, R, NSTAR, FPS = 4, 3, 1.5, 3, 10.0


def _scene(seed: int = 0, steps: int = 60, people: int = 9) -> masi_fast.Scene:
    """People drifting in a 4 m room, arriving and leaving at random, one with a gap of three
    steps, ids whose natural order is not their text order, and a key object."""
    rng = np.random.default_rng(seed)
    vel = rng.normal(0, 0.05, (1, people, 2)) + rng.normal(0, 0.01, (steps, people, 2))
    tracks = rng.uniform(0, 4, (1, people, 2)) + np.cumsum(vel, axis=0)
    for a in range(people):
        s = int(rng.integers(0, steps // 2))
        e = int(rng.integers(s + 12, steps + 10))
        tracks[:s, a], tracks[e:, a] = np.nan, np.nan
    tracks[30:33, 3] = np.nan
    ids = [f"p{i * 5}" for i in range(people)]  # p0 p5 p10 ...: "p10" < "p5" as text
    return masi_fast.Scene(tracks, ids, ["person"] * people, fps=FPS).with_objects(
        {"door": (2.0, 2.0)}
    )


def _model(framework: str, **options) -> DARNN:
    torch.manual_seed(0)
    if framework == "ts":
        return DARNN(NSTAR + 1, H, F, hidden=8, **options).eval()
    classes = 82 if framework == "QTC-4" else 730
    return DARNN(NSTAR, H, F, n_classes=classes, hidden=8, embedding_dim=4, **options).eval()


# The model options that read more of the batch than x (the mask, the last state).
OPTIONS = {
    "ts": {
        "residual": "velocity",
        "coord_features": "motion",
        "heading_frame": True,
        "own_frame": True,  # strangers' tracks from their own windows (of the same frame)
    },
    "QTC-6": {"output": "factored", "persistence_skip": True, "decode": "min_distance"},
    # the velocity skip reads the constant-velocity states of the history's coordinates
    "QTC-4": {"persistence_skip": True, "velocity_skip": True},
}


def _predictor(model, framework: str, scene, **kw) -> Predictor:
    return Predictor(
        model,
        framework=framework,
        radius=R,
        history=H,
        future=F,
        n_members=NSTAR,
        fps=FPS,
        objects=dict(scene.objects),
        **kw,
    )


def _movers(frame):
    t, ids, pos, kinds = frame
    keep = [k != "object" for k in kinds]
    return t, [i for i, k in zip(ids, keep) if k], pos[keep]


@pytest.mark.parametrize(
    "framework, options",
    [
        ("ts", False),
        ("ts", True),
        ("QTC-4", False),
        ("QTC-4", True),
        ("QTC-6", True),
        ("cv", False),
        ("persist", False),
    ],
)
def test_replayed_scene_gives_the_offline_predictions(framework, options):
    """Frame by frame, every offline sample of the window ending at the frame is an online
    ego with the same members and the same batch row; where the batches hold the same egos the
    predictions are identical (F^ts's strangers taken from their own windows among them, as
    the evaluation takes them), elsewhere they differ only by float rounding (F^ts: the egos'
    tracks; a stranger's own window may be online only). With the model options that read the
    mask and the last states too."""
    scene = _scene()
    key = {"QTC-4": "qtc4", "QTC-6": "qtc6"}.get(framework, "ts")
    model = {"cv": ConstantVelocity(), "persist": Persistence()}.get(framework)
    model = model or _model(framework, **(OPTIONS[framework] if options else {}))
    samples = masi_fast.build_samples(scene.tracks, R, H, F, max_members=NSTAR, static=scene.static)
    velocity = bool(getattr(model, "velocity_skip", False))
    offline = ClusterDataset(scene.tracks, samples, key, velocity_prior=velocity)
    # Gaps in a recorded scene stay gaps with the scene's own resampling rule (consecutive
    # frames only); the default 0.5 s would bridge the three missing steps of agent 3.
    online = _predictor(model, framework, scene, max_gap_s=1.5 / FPS, full_probs=True)
    compared = same = moved = 0
    for f, frame in enumerate(replay_frames(scene)):
        out = online.update(*_movers(frame))
        assert out.step == f and out.time == pytest.approx(f / FPS)
        rows = np.flatnonzero(samples.start == f - H + 1)
        if not len(rows):
            continue
        where = {e: i for i, e in enumerate(out.egos.tolist())}
        at = np.array([where[e] for e in scene.ids[samples.ego[rows]]])
        truth = offline.get_batch(rows)
        assert set(out.inputs) == set(truth) - {"y", "y_mask", "y_qtc1", "y_qtc2"}
        for name, value in out.inputs.items():
            assert torch.equal(value[at], truth[name]), (f, name)
        want_members = np.where(
            samples.members[rows] >= 0, scene.ids[np.maximum(samples.members[rows], 0)], ""
        )
        np.testing.assert_array_equal(out.members[at], want_members)
        ref = predict_batch(model, truth, framework=key, radius=R, future=F, with_probs=True)
        own = isinstance(model, DARNN) and ref.coords is not None
        if own:  # F^ts's strangers from their own rows, by predict_batch and as evaluate does
            zero = np.zeros(len(rows), dtype=np.int64)
            win = Windows(zero, samples.ego[rows], zero, samples.members[rows])
            joint = ref.coords
            ref = predict_batch(model, truth, framework=key, radius=R, future=F, windows=win)
            again = with_own_tracks(replace(ref, coords=joint), truth, win, R, DEFAULT_OPTIONS)
            np.testing.assert_array_equal(again.coords if model.own_frame else joint, ref.coords)
            moved += not np.array_equal(ref.coords, joint, equal_nan=True)
        compared += 1
        exact = len(at) == len(out.egos)
        same += exact
        for name, labels in ref.labels.items():
            if exact or framework in ("cv", "persist"):  # numpy baselines: row by row
                np.testing.assert_array_equal(out.labels[name][at], labels)
        if ref.coords is not None:
            world = ref.coords + scene.tracks[f, samples.ego[rows]][:, None, None]
            if exact or framework == "cv":
                np.testing.assert_array_equal(out.coords[at], world)
            else:
                slots = slice(0, 1) if own else slice(None)
                np.testing.assert_allclose(
                    out.coords[at][:, :, slots], world[:, :, slots], rtol=0, atol=1e-5
                )
        if ref.probs is not None:
            picked = np.take_along_axis(ref.probs, ref.labels[framework][..., None], -1)
            np.testing.assert_allclose(ref.state_probs, picked[..., 0], rtol=0, atol=1e-6)
            if exact:
                np.testing.assert_array_equal(out.probs[at], ref.probs)
                np.testing.assert_array_equal(out.state_probs[at], ref.state_probs)
            else:
                np.testing.assert_allclose(out.probs[at], ref.probs, rtol=0, atol=1e-5)
    assert compared >= 40 and same >= 20
    assert (moved >= 5) == bool(getattr(model, "own_frame", False)), moved


def test_the_evaluation_predicts_what_the_stream_predicts_with_own_frame():
    """F^ts with own_frame: the offline evaluation of every window (its strangers' own tracks
    from their history-only windows) gives the coordinates the stream gave for that ego at that
    frame, bit for bit: both predict every agent present over the history (the evaluation took
    a stranger's track from its scored window before, which exists only where it stays)."""
    from masi_model.evaluation.scoring import _collect

    scene = _scene()
    model = _model("ts", **OPTIONS["ts"])
    samples = masi_fast.build_samples(scene.tracks, R, H, F, max_members=NSTAR, static=scene.static)
    offline = ClusterDataset(scene.tracks, samples, "ts")
    col = _collect(model, offline, 16, "cpu", 0, False)[0]
    coords = np.concatenate(col.coords[0])  # relative to each ego's last history position
    online = _predictor(model, "ts", scene, max_gap_s=1.5 / FPS)
    checked = 0
    for f, frame in enumerate(replay_frames(scene)):
        out = online.update(*_movers(frame))
        rows = np.flatnonzero(samples.start == f - H + 1)
        where = {e: i for i, e in enumerate(out.egos.tolist())}
        for r in rows:
            world = coords[r] + scene.tracks[f, samples.ego[r]]
            np.testing.assert_array_equal(out.coords[where[scene.ids[samples.ego[r]]]], world)
            checked += 1
    assert checked >= 100


def _irregular(seed: int):
    """Frames at irregular times (jitter, dropped frames, one long pause), agents missing from
    some frames and one leaving for 1.2 s: (timestamps, tracks (F, N, 2) NaN = not seen)."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.03, 0.16, 60))
    times[40:] += 0.9  # the tracker stalls
    n = 5
    tracks = rng.uniform(0, 3, (1, n, 2)) + np.cumsum(rng.normal(0, 0.05, (60, n, 2)), axis=0)
    tracks[rng.random((60, n)) < 0.15] = np.nan
    tracks[20:30, 2] = np.nan
    tracks[0, 1] = [7.0, 7.0]  # exactly on the grid (t0) and far away
    return times, tracks


@pytest.mark.parametrize("seed, clock", [(0, 0.0), (1, 0.0), (2, 0.0), (0, 1.7e9 + 0.123)])
def test_resampling_is_scene_resample_of_the_frames_so_far(seed, clock):
    times, tracks = _irregular(seed)
    times = times + clock  # epoch seconds too: (t - t0) * fps is then a millionth of a step off
    ids = [f"a{j}" for j in range(tracks.shape[1])]
    hist = TrackHistory(FPS, 6, max_gap_s=0.5)
    for f in range(len(times)):
        here = ~np.isnan(tracks[f, :, 0])
        seen = [i for i, h in zip(ids, here) if h]
        hist.add(float(times[f]), seen, tracks[f, here], ["person"] * len(seen))
        window, got_ids, _ = hist.window()
        past = masi_fast.Scene(tracks[: f + 1], ids, ["person"] * len(ids), 1.0, times[: f + 1])
        grid = past.resample(FPS, max_gap_s=0.5).tracks
        assert hist.step == len(grid) - 1
        want = np.full((6, len(ids), 2), np.nan)
        k = min(6, len(grid))
        want[6 - k :] = grid[len(grid) - k :]
        for j, i in enumerate(ids):
            has = ~np.isnan(want[:, j, 0])
            if i in got_ids:
                np.testing.assert_array_equal(window[:, got_ids.index(i)], want[:, j])
            else:
                assert not has.any(), (f, i)


@pytest.mark.parametrize("clock", [0.0, 1.7e9 + 0.123])
def test_two_observations_at_one_grid_time_keep_the_later_as_the_resample_does(clock):
    """Two frames within GRID_TOL of one step (6 us either side at 15 Hz): Scene.resample
    keeps the later observation there; the stream kept the first."""
    eps = 0.4 * GRID_TOL / FPS
    times = clock + np.array([0.0, 1 / FPS, 2 / FPS - eps, 2 / FPS + eps, 3 / FPS])
    x = np.array([0.0, 0.1, 0.2, 0.7, 0.3])
    tracks = np.stack([x, np.zeros(5)], axis=-1)[:, None]
    hist = TrackHistory(FPS, 4, max_gap_s=0.5)
    for f, t in enumerate(times):
        hist.add(float(t), ["a"], tracks[f], ["person"])
        past = masi_fast.Scene(tracks[: f + 1], ["a"], ["person"], 1.0, times[: f + 1])
        grid = past.resample(FPS, max_gap_s=0.5).tracks
        window, _, _ = hist.window()
        k = min(4, len(grid))
        np.testing.assert_array_equal(window[4 - k :, 0], grid[len(grid) - k :, 0])
    assert hist.window()[0][2, 0, 0] == 0.7  # step 2: the later of the two


@pytest.mark.parametrize("fps", [2.5, 10.0, 15.0])
@pytest.mark.parametrize("t0", [0.0, 1.7e9 + 0.123, 1_718_000_000.0])
def test_frames_on_the_grid_of_an_epoch_clock_fill_every_step(fps, t0):
    """A tracker at the model's rate stamping frames in epoch seconds (ROS): every frame is
    at its own step, so every agent is an ego once the history is full."""
    p = Predictor.constant_velocity(fps=fps, radius=5.0, history=5, horizon_s=1.0, n_members=4)
    for k in range(40):
        out = p.update(t0 + k / fps, ["a", "b"], [[0.1 * k, 0.0], [2.0, 1.0]])
        assert out.step == k
        assert len(out.egos) == (2 if k >= 4 else 0), (k, out.egos)  # 5 steps of history
        window, _, _ = p.tracks.window()
        assert not np.isnan(window[max(0, len(window) - 1 - k) :]).any(), k


def test_nothing_is_extrapolated_and_long_gaps_are_not_bridged():
    hist = TrackHistory(10.0, 4, max_gap_s=0.5)
    hist.add(0.0, ["a", "b"], np.array([[0.0, 0.0], [5.0, 5.0]]), ["person"] * 2)
    hist.add(0.25, ["a"], np.array([[1.0, 0.0]]), ["person"])  # steps 1, 2: interpolated
    w, ids, _ = hist.window()
    assert ids == ["a", "b"] and hist.step == 2
    np.testing.assert_allclose(w[1:, 0, 0], [0.0, 0.4, 0.8])
    assert np.isnan(w[2:, 1]).all()  # b unseen since 0.0: not carried forward
    hist.add(1.0, ["a", "b"], np.array([[2.0, 0.0], [6.0, 6.0]]), ["person"] * 2)
    w, ids, _ = hist.window()  # steps 7..10; a's gap 0.25 -> 1.0 is longer than 0.5 s
    assert hist.step == 10 and np.isnan(w[:3, 0]).all() and (w[3, 0] == [2.0, 0.0]).all()
    hist.add(1.3, [], np.zeros((0, 2)), [])  # an empty frame: nobody at steps 11..13
    w, ids, _ = hist.window()
    assert hist.step == 13 and ids == ["a", "b"] and np.isnan(w[1:]).all()
    hist.add(2.0, [], np.zeros((0, 2)), [])
    assert hist.window()[1] == [] and len(hist) == 0  # forgotten once out of the window


def test_bad_frames_are_clear_errors_that_change_nothing():
    scene = _scene(1)
    model = _model("ts")
    frames = [_movers(fr) for fr in replay_frames(scene, stop=30)]
    clean = _predictor(model, "ts", scene)
    hit = _predictor(model, "ts", scene)
    t5, ids5, pos5 = frames[5]
    bad = [
        ((t5, ids5, pos5), {}, ValueError, "repeats the previous frame"),
        ((t5 - 1.0, ids5, pos5), {}, ValueError, "comes before the previous frame"),
        ((float("nan"), ids5, pos5), {}, ValueError, "timestamp must be finite"),
        (("soon", ids5, pos5), {}, TypeError, "timestamp must be a number"),
        ((9.0, ["a", "a"], [[0, 0], [1, 1]]), {}, ValueError, "'a' appears twice"),
        ((9.0, [1.5], [[0, 0]]), {}, TypeError, "ids must be str or int"),
        ((9.0, [True], [[0, 0]]), {}, TypeError, "ids must be str or int"),
        ((9.0, "abc", [[0, 0]] * 3), {}, TypeError, "ids must be a sequence"),
        ((9.0, ["a"], [[0, np.nan]]), {}, ValueError, "positions must be finite"),
        ((9.0, ["a"], [[0, np.inf]]), {}, ValueError, "positions must be finite"),
        ((9.0, ["a"], [[0, 1, 2]]), {}, ValueError, r"shape \(N, 2\) = \(1, 2\)"),
        ((9.0, ["a", "b"], [[0, 1]]), {}, ValueError, r"shape \(N, 2\) = \(2, 2\)"),
        ((9.0, ["a"], [["x", "y"]]), {}, TypeError, "positions must be real numbers"),
        ((9.0, ["a"], [[0, 0]]), {"kinds": ["dog"]}, ValueError, "kinds must be one of"),
        ((9.0, ["a"], [[0, 0]]), {"kinds": ["person"] * 2}, ValueError, "one entry per id"),
        (
            (9.0, ["door"], [[0, 0]]),
            {},
            ValueError,
            "'door' is the name of a key object",
        ),
        ((9.0, ["a"], [[0, 0]]), {"pose": [0, 0]}, ValueError, "pose must be"),
    ]
    for f, (t, ids, pos) in enumerate(frames):
        a, b = clean.update(t, ids, pos), hit.update(t, ids, pos)
        if f == 5:
            for args, kw, err, msg in bad:
                with pytest.raises(err, match=msg):
                    hit.update(*args, **kw)
        np.testing.assert_array_equal(a.egos, b.egos)
        for name in a.labels:
            np.testing.assert_array_equal(a.labels[name], b.labels[name])
        np.testing.assert_array_equal(a.coords, b.coords)
    assert b.step == 29 and len(b.egos) > 0


def test_empty_frames_vanishing_agents_and_ids_that_come_back():
    p = Predictor.constant_velocity(fps=10.0, radius=2.0, history=3, horizon_s=0.5, n_members=2)
    out = p.update(0.0, [], [])
    assert out.egos.shape == (0,) and out.members.shape == (0, 2) and out.labels == {}
    for f in range(1, 4):  # 7 and "8" (int and str ids) walk side by side
        out = p.update(f / 10, [7, "8"], [[0.1 * f, 0.0], [0.1 * f, 1.0]])
    assert out.egos.tolist() == ["7", "8"] and out.members.tolist() == [["8", ""], ["7", ""]]
    np.testing.assert_allclose(out.coords[0, :, 0, 0], 0.3 + 0.1 * np.arange(1, 6))
    out = p.update(0.4, ["8"], [[0.4, 1.0]])  # 7 vanishes: not an ego, still 8's member
    assert out.egos.tolist() == ["8"] and out.members.tolist() == [["7", ""]]
    for f in range(5, 30):  # 8 alone for 2.5 s, then 7 comes back under the same id
        out = p.update(f / 10, ["8"], [[0.1 * f, 1.0]])
    assert out.members.tolist() == [["", ""]] and len(p.tracks) == 1
    for f in range(30, 33):
        out = p.update(f / 10, [7, 8], [[3.0, 0.0], [0.1 * f, 1.0]])
    assert out.egos.tolist() == ["7", "8"]
    assert out.inputs["x_mask"][0, :, 0].all()  # a fresh track, three steps of history


def test_robot_local_positions_with_a_pose_and_chosen_egos():
    setup = {"fps": 5.0, "radius": 3.0, "history": 2, "horizon_s": 1.0, "n_members": 2}
    world = Predictor.constant_velocity(**setup, objects={"bin": (1.0, 1.0)})
    local = Predictor.constant_velocity(**setup, objects={"bin": (1.0, 1.0)}, egos=["robot", "bin"])
    rng = np.random.default_rng(3)
    for f in range(4):
        pose = np.array([0.2 * f, 0.1 * f, 0.3 * f])  # x, y, yaw of the robot in the world
        people = rng.uniform(-1, 1, (2, 2)) + [1.0, 0.0]
        seen = masi_fast.to_local(people[None], pose[None])[0]
        a = world.update(
            f / 5,
            ["p1", "p2", "robot"],
            np.vstack([people, pose[:2]]),
            kinds=["person", "person", "robot"],
        )
        b = local.update(f / 5, ["p1", "p2"], seen, pose=pose)
    assert a.egos.tolist() == ["p1", "p2", "robot"] and b.egos.tolist() == ["robot", "bin"]
    for e, ego in enumerate(b.egos.tolist()):
        if ego == "robot":
            i = a.egos.tolist().index("robot")
            np.testing.assert_array_equal(a.members[i], b.members[e])
            np.testing.assert_allclose(a.coords[i], b.coords[e], atol=1e-12)
    bin_row = b.egos.tolist().index("bin")
    np.testing.assert_allclose(b.coords[bin_row, :, 0], 1.0)  # a key object does not move


def test_summary_says_who_approaches_and_when():
    """A person walking at 1 m/s straight at a standing robot, 3.85 m away after three frames:
    constant velocity at 10 fps predicts 3.85 - 0.1 k < 1.2 m first at k = 27 steps, 2.7 s."""
    p = Predictor.constant_velocity(fps=10.0, radius=5.0, history=3, horizon_s=4.0, n_members=2)
    for f in range(3):
        out = p.update(
            f / 10,
            ["pedestrian:12", "robot"],
            [[0.1 * f - 4.05, 0.0], [0.0, 0.0]],
            kinds=["person", "robot"],
        )
    robot = out.egos.tolist().index("robot")
    assert out.members[robot, 0] == "pedestrian:12"
    [event] = [e for e in out.events if e["ego"] == "robot"]
    assert event["member"] == "pedestrian:12" and event["distance_m"] == pytest.approx(3.85)
    assert event["eta_s"] == pytest.approx(2.7)
    assert "pedestrian:12 approaches robot, reaches < 1.2 m in about 2.7 s" in out.summary
    # In the person's own cluster the robot is the member, and it stands still: no event.
    assert not [e for e in out.events if e["ego"] == "pedestrian:12"]


def _persistence(**kw) -> Predictor:
    """QTC persistence at 10 fps, R 5 m, T_h 3, T_f 10 steps (1 s), n* 2."""
    settings = {"radius": 5.0, "history": 3, "future": 10, "n_members": 2, "fps": 10.0}
    return Predictor(Persistence(), framework="persist", **settings, **kw)


def test_summary_of_an_approach_to_a_key_object_and_of_persistence():
    """Walking to a key object: the person approaches it (objects never approach: the
    network's drift of a static series is no motion). QTC persistence has no coordinates: an
    approach is told with how long it lasts (all of T_f = 1 s here)."""
    cv = Predictor.constant_velocity(
        fps=10.0, radius=5.0, history=3, horizon_s=4.0, n_members=2, objects={"bin": (0.0, 0.0)}
    )
    persist = _persistence(objects={"bin": (0.0, 0.0)})
    for f in range(3):
        a = cv.update(f / 10, ["p1"], [[0.0, 0.1 * f - 4.05]])
        b = persist.update(f / 10, ["p1"], [[0.0, 0.1 * f - 4.05]])
    assert a.summary == ["p1 approaches bin, reaches < 1.2 m in about 2.7 s"]
    assert b.summary == ["p1 approaches bin (for the next 1.0 s; now 3.8 m away)"]
    assert b.coords is None and set(b.labels) == {"persist,1", "persist,2"}


def test_persistence_does_not_announce_a_member_already_within_near_m():
    """QTC frameworks (no coordinates) keep the rule F^ts has: a member already within
    ``near_m`` is not an approach. Persistence of a person walking at a standing one: told at
    3.8 m, not at 1.0 m (it used to be: the QTC branch had no distance check)."""
    persist = _persistence(near_m=1.2)
    for x0 in (-4.05, -1.2):
        persist.reset()
        for f in range(3):
            out = persist.update(f / 10, ["a", "b"], [[x0 + 0.1 * f, 0.0], [0.0, 0.0]])
        told = [e["distance_m"] for e in out.events]
        assert told == ([pytest.approx(3.85)] if x0 < -2 else []), (x0, out.summary)


@pytest.mark.parametrize(
    "bad, error, told",
    [
        ({"n_members": 0}, ValueError, "n_members must be >= 1, got 0"),
        ({"history": 0}, ValueError, "history must be >= 1, got 0"),
        ({"history": 2.0}, TypeError, "history must be an integer"),
        ({"radius": -1.0}, ValueError, "radius must be a finite number > 0"),
        ({"radius": float("nan")}, ValueError, "radius must be a finite number > 0"),
        ({"fps": "fast"}, TypeError, "fps must be a number"),
        ({"horizon_s": 0.0}, ValueError, "horizon_s must be a finite number > 0"),
    ],
)
def test_a_bad_window_is_refused_when_the_predictor_is_made(bad, error, told):
    """Not at the first frame (which was kept before the error: resending it was refused)."""
    args = {"fps": 10.0, "radius": 3.7, **bad}
    with pytest.raises(error, match=told):
        Predictor.constant_velocity(**args)


def test_an_id_that_is_a_key_objects_name_is_refused_and_changes_nothing():
    p = Predictor.constant_velocity(
        fps=10.0, radius=5.0, history=3, horizon_s=1.0, n_members=2, objects={"door": (0.0, 0.0)}
    )
    p.update(0.0, ["p1"], [[1.0, 0.0]])
    with pytest.raises(ValueError, match="'door' is the name of a key object"):
        p.update(0.1, ["p1", "door"], [[1.1, 0.0], [3.0, 3.0]])
    for f in range(1, 4):  # the stream goes on (it used to refuse every later frame)
        out = p.update(f / 10, ["p1"], [[1.0 + 0.1 * f, 0.0]])
    assert out.step == 3 and list(out.egos) == ["p1"] and list(out.members[0]) == ["door", ""]


@pytest.mark.parametrize("pose", [[1.0, 2.0, [3.0]], [2e6, 0.0, 0.0], [0.0, 0.0, float("nan")]])
def test_a_bad_pose_is_named(pose):
    p = Predictor.constant_velocity(fps=10.0, radius=5.0, history=3, horizon_s=1.0, n_members=2)
    with pytest.raises(ValueError, match="pose must be the robot's finite"):
        p.update(0.0, ["p1"], [[1.0, 0.0]], pose=pose)
    assert p.tracks.step is None  # nothing changed


def test_json_lines_round_trip():
    scene = _scene(2)
    lines = []
    for t, ids, pos, kinds in replay_frames(scene, stop=25):
        agents = [
            {"id": i, "x": float(x), "y": float(y), "kind": k}
            for i, (x, y), k in zip(ids, pos, kinds)
        ]
        lines.append(json.dumps({"t": t, "agents": agents}))
    lines.insert(10, json.dumps({"t": 0.0, "agents": []}))  # an earlier time: refused
    lines.insert(12, "not json")
    model = _model("ts")
    out = io.StringIO()
    assert stream_lines(_predictor(model, "ts", scene), lines, out) == 25
    records = [json.loads(line) for line in out.getvalue().splitlines()]
    errors = [r for r in records if "error" in r]
    assert [e["line"] for e in errors] == [11, 13]
    assert "comes before" in errors[0]["error"] and errors[0]["t"] == 0.0
    direct = _predictor(model, "ts", scene)
    good = [r for r in records if "error" not in r]
    for r, (t, ids, pos, kinds) in zip(good, replay_frames(scene, stop=25)):
        want = direct.update(t, ids, pos, kinds=kinds).record()
        assert r["egos"] == json.loads(json.dumps(want["egos"]))
        assert r["t"] == t and r["step"] == want["step"]
    assert any(len(r["egos"]) for r in good)
    with pytest.raises(ValueError, match="stdin line 11: timestamp 0.0 comes before"):
        stream_lines(_predictor(model, "ts", scene), lines, io.StringIO(), strict=True)
    with pytest.raises(ValueError, match='every agent needs "id", "x" and "y"'):
        frame_from_json('{"t": 1, "agents": [{"id": 3, "x": 1}]}')
    with pytest.raises(TypeError, match='"y" must be a number'):
        frame_from_json('{"t": 1, "agents": [{"id": 3, "x": 1, "y": "2"}]}')


def test_model_and_settings_must_agree():
    with pytest.raises(ValueError, match="the model takes T_h = 4"):
        Predictor(
            _model("ts"), framework="ts", radius=R, history=5, future=F, n_members=NSTAR, fps=FPS
        )
    with pytest.raises(TypeError, match="a 'cv' predictor needs a ConstantVelocity"):
        Predictor(
            _model("ts"), framework="cv", radius=R, history=H, future=F, n_members=NSTAR, fps=FPS
        )
    with pytest.raises(ValueError, match="framework must be one of"):
        Predictor(
            ConstantVelocity(),
            framework="qtc5",
            radius=R,
            history=H,
            future=F,
            n_members=NSTAR,
            fps=FPS,
        )


def test_max_gap_s_is_a_checked_option_of_the_predictor():
    """The replay follows a scene with the scene's own gap rule through this public option."""
    p = Predictor(
        ConstantVelocity(), framework="cv", radius=R, history=H, future=F, n_members=NSTAR, fps=FPS
    )
    assert p.max_gap_s == 0.5 and p.tracks.max_gap_s == 0.5
    p.max_gap_s = 0.1
    assert p.tracks.max_gap_s == 0.1
    for bad in (-1.0, float("inf"), float("nan"), "0.2"):
        with pytest.raises(ValueError, match="max_gap_s must be a finite number >= 0"):
            p.max_gap_s = bad
    assert p.max_gap_s == 0.1  # a refused value changes nothing
    with pytest.raises(ValueError, match="max_gap_s"):
        TrackHistory(FPS, 4, max_gap_s=-0.5)
