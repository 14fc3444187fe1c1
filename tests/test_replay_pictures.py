"""The replay's pictures show the right things: for every member link of every picture, the
predicted state is the online predictor's at that frame and look-ahead, the true state is the
QTC_C1 state of the scene's own tracks at that step (encoded here with ``masi_fast.encode_qtc``,
not the replay's rule), and the link's grade (its colour) is the conceptual distance between
the two. A replay showing the neighbouring step, or grading every link "good", fails."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import masi_fast
from masi_model.model import DARNN
from masi_model.replay import replay
from masi_model.replay.style import COLORS
from masi_model.stream import Predictor, replay_frames

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FPS, H, F, R, NSTAR = 10.0, 4, 6, 2.5, 3
LOOKAHEAD = 3  # steps: lookahead_s = 0.3 s at 10 fps (below T_f, so both neighbours exist)
_SIGN = {-1: "-", 0: "0", 1: "+"}


def _scene() -> masi_fast.Scene:
    """Five people walking briskly in different directions through a 6 m room and a robot
    crossing it: their QTC_C1 states with the robot change from step to step."""
    rng = np.random.default_rng(11)
    steps, n = 45, 5
    start = rng.uniform(1.5, 4.5, (n, 2))
    vel = rng.normal(0, 0.08, (n, 2)) + rng.normal(0, 0.03, (steps, n, 2))
    tracks = start + np.cumsum(vel, axis=0)
    tracks[38:, 1] = np.nan  # one leaves before the end
    robot = np.stack([np.linspace(0.5, 5.5, steps), np.full(steps, 3.0)], axis=1)[:, None]
    ids = [f"p{i}" for i in range(n)] + ["robot"]
    kinds = ["person"] * n + ["robot"]
    return masi_fast.Scene(np.concatenate([tracks, robot], axis=1), ids, kinds, FPS, name="room")


def _model(framework: str) -> DARNN:
    torch.manual_seed(3)
    if framework == "ts":
        return DARNN(NSTAR + 1, H, F, hidden=8).eval()
    return DARNN(NSTAR, H, F, n_classes=82, hidden=8, embedding_dim=4).eval()


def _predictor(framework: str, model, **kw) -> Predictor:
    return Predictor(
        model,
        framework=framework,
        radius=R,
        history=H,
        future=F,
        n_members=NSTAR,
        fps=FPS,
        **kw,
    )


def _state(symbols: np.ndarray) -> str:
    return "".join(_SIGN[int(q)] for q in symbols)


def _true_state(scene, f: int, ego: int, member: int, k: int) -> tuple[str, int]:
    """The QTC_C1 state (string, dictionary index) of (ego, member) for the motion
    f+k-1 -> f+k, straight from the tracks: "out" (impossible) when either is absent or the
    member is beyond R at f+k."""
    seg = scene.tracks[f + k - 1 : f + k + 1][:, [ego, member]]
    if np.isnan(seg).any() or np.linalg.norm(seg[1, 0] - seg[1, 1]) > R:
        return "out", masi_fast.impossible_index("c1")
    sym = masi_fast.encode_qtc(seg, "c1", pairs=np.array([[0, 1]]))[1, 0]
    return _state(sym), int(masi_fast.qtc_index(sym[None].astype(np.int8), variant="c1")[0])


def _pred_state(index: int) -> str:
    if index == masi_fast.impossible_index("c1"):
        return "out"
    return _state(masi_fast.qtc_symbols(np.array([index]), "c1")[0])


def _grade(d: int | None) -> str:
    if d is None:
        return "none"
    return "good" if d == 0 else "close" if d <= 2 else "far"


@pytest.mark.parametrize("framework, result", [("ts", "ts,1"), ("QTC-4", "QTC-4")])
def test_shown_states_and_grades_are_those_of_the_frame(tmp_path, framework, result):
    scene = _scene()
    model = _model(framework)
    main = _predictor(framework, model)
    cv = Predictor.constant_velocity(
        fps=FPS, radius=R, history=H, horizon_s=F / FPS, n_members=NSTAR
    )
    out = replay(
        scene,
        [main, cv],
        tmp_path / "r.html",
        start_s=1.0,
        duration_s=3.0,
        every=1,
        lookahead_s=LOOKAHEAD / FPS,
        progress=False,
    )
    assert out.ego == "robot"
    col = {i: j for j, i in enumerate(scene.ids.tolist())}
    ego = col["robot"]
    # An independent predictor following the robot with the scene's own resampling rule,
    # fed every frame of the scene from the start.
    online = _predictor(framework, model, egos=["robot"], max_gap_s=1.5 / FPS)
    preds = {}
    for f, (t, ids, xy, kinds) in enumerate(replay_frames(scene)):
        o = online.update(t, ids, xy, kinds=kinds)
        if "robot" in o.egos.tolist():
            e = o.egos.tolist().index("robot")
            preds[f] = (o.members[e].tolist(), o.labels[result][e])
    links = grades = changed = 0
    for pic in out.pictures:
        if not pic.links:
            continue
        f = pic.frame
        members, labels = preds[f]
        assert [ln.member for ln in pic.links] == [m for m in members if m]
        for j, ln in enumerate(pic.links):
            assert ln.index == j + 1
            np.testing.assert_array_equal(ln.xy, scene.tracks[f, col[ln.member]])
            pred = int(labels[LOOKAHEAD - 1, j])
            assert ln.predicted == _pred_state(pred), (f, ln.member)
            if f + LOOKAHEAD >= scene.n_frames:
                assert ln.true == "?" and ln.distance is None and ln.color == COLORS["none"]
                continue
            true, true_index = _true_state(scene, f, ego, col[ln.member], LOOKAHEAD)
            assert ln.true == true, (f, ln.member)
            before = _true_state(scene, f, ego, col[ln.member], LOOKAHEAD - 1)[0]
            after = _true_state(scene, f, ego, col[ln.member], LOOKAHEAD + 1)[0]
            changed += before != true or after != true
            d = int(
                masi_fast.conceptual_distance(np.array([true_index]), np.array([pred]), "c1")[0]
            )
            if true != "out" and ln.predicted != "out":  # by hand: |differences| of symbols
                assert d == sum(
                    abs("-0+".index(a) - "-0+".index(b)) for a, b in zip(true, ln.predicted)
                )
            assert ln.distance == d and ln.color == COLORS[_grade(d)], (f, ln.member)
            links += 1
            grades += _grade(d) != "good"
    # The scene is busy enough for the checks to bite: many links, the true state changes
    # with the step for many of them, and not every prediction is right.
    assert links >= 40 and changed >= links // 4 and grades >= 5, (links, changed, grades)
