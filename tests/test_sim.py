"""simulate_cafe: a short café (20 s, 8 people) — determinism, structure and plausibility."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import masi_fast

pytest.importorskip("jupedsim")


@pytest.fixture(scope="module")
def cafe():
    return masi_fast.simulate_cafe(seed=3, duration_s=20.0, people=8)


def test_structure(cafe):
    assert cafe.fps == 15.0 and cafe.n_frames == 301
    np.testing.assert_allclose(cafe.timestamps, np.arange(301) / 15.0)
    people = cafe.kinds == "person"
    assert people.sum() == 8
    objects = masi_fast.load_objects(
        masi_fast.__file__.replace("__init__.py", "data/cafe_objects.toml")
    )
    assert cafe.objects == objects
    assert {"entrance_door", "order_point", "checkout", "water_station"} <= set(cafe.objects)
    # Static objects: present at every step, never moving, flagged static.
    st = cafe.static
    assert st.sum() == len(objects) and (cafe.kinds[st] == "object").all()
    assert not np.isnan(cafe.tracks[:, st]).any()
    assert (cafe.tracks[:, st] == cafe.tracks[0, st]).all()
    assert sum(len(g) for g in cafe.meta["groups"]) == 8


def test_people_move_plausibly(cafe):
    p = cafe.tracks[:, cafe.kinds == "person"]
    assert (~np.isnan(p[..., 0])).any(axis=0).all()  # everyone arrived within 20 s
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1) * cafe.fps
    assert np.nanmax(speed) < 2.5  # m/s: walking, no teleports
    assert np.nanmean(speed) > 0.1  # and they do walk
    # Inside the café (with its entrance vestibule, x from -1.5 m).
    assert np.nanmin(p[..., 0]) > -1.5 and np.nanmax(p[..., 0]) < 16.0
    assert np.nanmin(p[..., 1]) > 0.0 and np.nanmax(p[..., 1]) < 10.0
    # No two people overlap (radius 0.2 m each; allow the model's small overshoots).
    for f in range(0, cafe.n_frames, 5):
        q = p[f][~np.isnan(p[f, :, 0])]
        if len(q) > 1:
            d = np.linalg.norm(q[:, None] - q[None], axis=-1)
            assert d[np.triu_indices(len(q), 1)].min() > 0.25
    # Someone queues near the order point.
    order = np.array(cafe.objects["order_point"])
    assert np.nanmin(np.linalg.norm(p - order, axis=-1)) < 0.5


def test_deterministic_for_a_seed(cafe):
    again = masi_fast.simulate_cafe(seed=3, duration_s=20.0, people=8)
    assert again.tracks.tobytes() == cafe.tracks.tobytes()
    other = masi_fast.simulate_cafe(seed=4, duration_s=20.0, people=8)
    assert other.tracks.tobytes() != cafe.tracks.tobytes()


def test_arguments():
    empty = masi_fast.simulate_cafe(duration_s=1.0, people=0)
    assert empty.n_frames == 16 and (empty.kinds == "object").all()
    with pytest.raises(ValueError, match="duration_s must be"):
        masi_fast.simulate_cafe(duration_s=0)
    with pytest.raises(ValueError, match="people must be a whole number from 0 to 10,000"):
        masi_fast.simulate_cafe(people=-1)
    with pytest.raises(ValueError, match="people must be a whole number from 0 to 10,000"):
        masi_fast.simulate_cafe(people=10_001)  # the config's bound (it ran, or hung)
    with pytest.raises(TypeError, match="seed must be an int"):
        masi_fast.simulate_cafe(seed=1.5)
    with pytest.raises(ValueError, match=r"seed must be a whole number in \[0, 2\*\*32\)"):
        masi_fast.simulate_cafe(seed=-1)  # numpy's message named no argument


def test_missing_extra_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "jupedsim", None)
    with pytest.raises(ImportError, match=r"pip install 'masi\[sim\]'"):
        masi_fast.simulate_cafe(duration_s=1.0, people=1)


def test_visitors_go_through_the_cafe():
    s = masi_fast.simulate_cafe(seed=0, duration_s=60.0, people=10)
    states = s.meta["final_states"]
    assert "gone" in states  # someone left through the door (removed at the exit)
    assert any(st in ("seated", "gone", "leaving") for st in states)
    p = s.tracks[:, s.kinds == "person"]
    for key in ("checkout", "order_point"):
        d = np.linalg.norm(p - np.array(s.objects[key]), axis=-1)
        assert np.nanmin(d) < 0.6, key
    # People who left are absent afterwards (NaN), not frozen in place.
    gone = [i for i, st in enumerate(states) if st == "gone"]
    assert all(np.isnan(p[-1, i]).all() for i in gone)
    # Groups share a table.
    for g in s.meta["groups"]:
        used = {s.meta["tables"][i] for i in g} - {None}
        assert len(used) <= 1
    assert any(t is not None for t in s.meta["tables"])
    # Seated people sit still next to a table.
    tables = np.array([xy for k, xy in s.objects.items() if k.startswith("table")])
    for i, st in enumerate(states):
        if st == "seated":
            last = p[-1, i]
            assert np.min(np.linalg.norm(tables - last, axis=1)) < 1.2


def test_a_steady_cafe_after_a_warm_up():
    """``warmup_s`` simulates before the scene and ``arrivals_until = 1`` keeps people arriving
    to its end: the café is in use at the first frame and the last, the scene is as long as
    asked, and visitors gone during the warm-up are left out (their meta with them)."""
    warm = masi_fast.simulate_cafe(
        seed=3, duration_s=20.0, people=20, warmup_s=60.0, arrivals_until=1.0
    )
    assert warm.n_frames == 301 and warm.timestamps[0] == 0.0
    people = warm.tracks[:, warm.kinds == "person"]
    n = people.shape[1]
    assert 0 < n < 20 and np.isfinite(people[..., 0]).any(axis=0).all()  # some left before
    assert np.isfinite(people[0, :, 0]).sum() >= 3  # already in use when the scene starts
    assert np.isfinite(people[-1, :, 0]).sum() >= 3
    late = [int(i[1:]) for i in warm.ids[:n]]
    assert late == sorted(late) and max(late) < 20 and late[0] > 0  # their own numbers kept
    meta = warm.meta
    assert len(meta["final_states"]) == len(meta["takeaway"]) == len(meta["tables"]) == n
    assert sorted(m for g in meta["groups"] for m in g) == list(range(n))
    assert (meta["warmup_s"], meta["arrivals_until"]) == (60.0, 1.0)
    assert "warmup_s=60.0, arrivals_until=1.0" in warm.source
    # Only those who left during the warm-up go: visitors yet to enter stay, as without one.
    waiting = masi_fast.simulate_cafe(
        seed=2, duration_s=20.0, people=20, warmup_s=5.0, arrivals_until=1.0
    )
    assert (waiting.kinds == "person").sum() == 20 and "waiting" in waiting.meta["final_states"]
    # The defaults are the front-loaded café of before: every visitor in the scene, no key.
    front = masi_fast.simulate_cafe(seed=3, duration_s=20.0, people=8, warmup_s=0.0)
    assert "warmup_s" not in front.meta and "warmup_s" not in front.source
    for bad, told in (
        ({"warmup_s": -1.0}, "warmup_s must be a finite number >= 0"),
        ({"warmup_s": float("nan")}, "warmup_s must be a finite number >= 0"),
        ({"arrivals_until": 0.0}, "arrivals_until must be"),
        ({"arrivals_until": 1.5}, r"arrivals_until must be in \(0, 1\]"),
        ({"warmup_s": 1e20}, r"warmup_s \+ duration_s must be at most 86,400 seconds"),
        ({"duration_s": 86_400.5}, r"warmup_s \+ duration_s must be at most 86,400 seconds"),
    ):
        with pytest.raises(ValueError, match=told):
            masi_fast.simulate_cafe(**{"duration_s": 1.0, "people": 1, **bad})
    for bad in ({"arrivals_until": "0.5"}, {"duration_s": "5"}, {"warmup_s": "5"}):
        with pytest.raises(TypeError, match=f"{next(iter(bad))} must be a"):
            masi_fast.simulate_cafe(**{"duration_s": 1.0, "people": 1, **bad})


def test_the_warm_up_is_whole_frames_and_recorded_as_simulated():
    """A warm-up is simulated in whole frames (1/15 s); meta and source say what was
    simulated, not the value asked for: under half a frame is no warm-up at all."""
    plain = masi_fast.simulate_cafe(seed=1, duration_s=2.0, people=3)
    tiny = masi_fast.simulate_cafe(seed=1, duration_s=2.0, people=3, warmup_s=0.03)
    assert np.array_equal(plain.tracks, tiny.tracks, equal_nan=True)
    assert "warmup_s" not in tiny.meta and "warmup_s" not in tiny.source
    asked = masi_fast.simulate_cafe(seed=1, duration_s=2.0, people=3, warmup_s=0.05)
    frame = masi_fast.simulate_cafe(seed=1, duration_s=2.0, people=3, warmup_s=1 / 15)
    assert np.array_equal(asked.tracks, frame.tracks, equal_nan=True)
    assert asked.meta["warmup_s"] == frame.meta["warmup_s"] == 1 / 15
    assert asked.source == frame.source and f"warmup_s={1 / 15!r}" in asked.source
