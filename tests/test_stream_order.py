"""Agents' columns in the online predictor follow the natural order of their ids ("p2" before
"p10"), which decides the order of members at exactly equal distance from the ego: checked
with two members mirrored about the ego's path, so that their distances are equal bit for bit,
whatever order the tracker lists them in."""

from __future__ import annotations

import json

import numpy as np
import pytest

from masi_model.stream import Predictor, TrackHistory

FPS, H = 10.0, 3


def _frames(steps: int = 6):
    """The ego "a" walking along +x; "p10" and "p2" mirrored about its path (p2 above, p10
    below), walking with it; "q" farther away. Listed in an order that is neither natural nor
    text order."""
    for f in range(steps):
        x = 0.1 * f
        rows = {
            "p10": [x + 1.0, -0.75],
            "a": [x, 0.0],
            "q": [x - 2.5, 0.5],
            "p2": [x + 1.0, 0.75],
        }
        yield f / FPS, list(rows), np.array(list(rows.values()))


def test_track_history_columns_are_in_natural_id_order():
    hist = TrackHistory(FPS, H + 1)
    for t, ids, xy in _frames():
        hist.add(t, ids, xy, ["person"] * len(ids))
    _, ids, _ = hist.window()
    assert ids == ["a", "p2", "p10", "q"]  # text order would be a, p10, p2, q


@pytest.mark.parametrize("n_members", [2, 3])
def test_members_at_equal_distance_come_in_natural_id_order(n_members):
    p = Predictor.constant_velocity(
        fps=FPS, radius=3.0, history=H, horizon_s=0.3, n_members=n_members
    )
    for t, ids, xy in _frames():
        out = p.update(t, ids, xy)
    egos = out.egos.tolist()
    assert egos == ["a", "p2", "p10", "q"]
    a = egos.index("a")
    # p2 and p10 are exactly as far from a (mirror images); q is farther.
    want = ["p2", "p10", "q"][:n_members]
    assert out.members[a].tolist() == want
    # The batch follows the same order: slot 1 is p2 (above the ego), slot 2 p10 (below).
    x = out.inputs["x"][a].numpy()  # (T_h, 1 + n*, 2), relative to the ego's last position
    np.testing.assert_allclose(x[-1, 1], [1.0, 0.75], atol=1e-6)
    np.testing.assert_allclose(x[-1, 2], [1.0, -0.75], atol=1e-6)
    assert out.coords[a, 0, 1, 1] > 0 > out.coords[a, 0, 2, 1]
    # ... and so does the JSON record of ``masi stream``.
    record = json.loads(json.dumps(out.record()))
    assert [e["id"] for e in record["egos"]] == ["a", "p2", "p10", "q"]
    assert record["egos"][a]["members"] == want
    np.testing.assert_allclose(record["egos"][a]["coords"][0][1][1], 0.75, atol=1e-3)
    # p2's own cluster: a and p10 are not at equal distance, a comes first (nearer).
    assert out.members[egos.index("p2")].tolist()[:2] == ["a", "p10"]


def test_a_record_before_any_frame_is_json():
    """predict() before any frame: no egos, and both times null (they were NaN, which is not
    JSON: json.dumps wrote NaN and strict readers refuse it)."""
    p = Predictor.constant_velocity(fps=FPS, radius=3.0, history=H, horizon_s=0.3)
    record = p.predict().record()
    text = json.dumps(record, allow_nan=False)
    assert json.loads(text)["t"] is None and record["time"] is None and record["egos"] == []
    t, ids, xy = next(iter(_frames()))
    after = p.update(t, ids, xy).record()
    assert after["t"] == t and after["time"] == round(t, 6)
