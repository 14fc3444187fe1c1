"""F^ts's strangers predicted in their own frame (masi_model.evaluation.own_frame)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import masi_fast
from masi_fast.reference import cluster as reference
from masi_model.evaluation import evaluate, predict_batch
from masi_model.evaluation.labels import QtcOptions
from masi_model.evaluation.own_frame import (
    COMPANION_M,
    Windows,
    strangers_own_tracks,
    window_ids,
)
from masi_model.model import DARNN
from masi_model.windows.build import limit
from masi_model.windows.dataset import ClusterConcat, ClusterDataset


def _reference(coords, x, x_mask, anchor, win, near_m=COMPANION_M):
    """Straight from the definition, window by window and member by member."""
    out = np.array(coords, dtype=np.float64)
    rows = {}
    for i in range(len(win.ego)):
        rows.setdefault((win.part[i], win.ego[i], win.start[i]), i)
    for i in range(len(win.ego)):
        for j, m in enumerate(win.members[i]):
            own = rows.get((win.part[i], m, win.start[i]))
            if m < 0 or own is None:
                continue
            gaps = [
                np.hypot(*(x[i, t, 1 + j] - x[i, t, 0]))
                for t in range(x.shape[1])
                if x_mask[i, t, 0] and x_mask[i, t, 1 + j]
            ]
            if min(gaps, default=np.inf) > near_m:  # a stranger
                out[i, :, 1 + j] = coords[own, :, 0] + anchor[i, 1 + j]
    return out


def test_a_strangers_track_is_its_own_windows_ego_track_moved_into_the_egos_frame():
    # window 0: ego 5 with members 7 (a stranger, 2 m away), 8 (a companion, 1 m), 9 (no
    # window of its own) and a fake series; windows 1 and 2 are 7 and 8 as egos, window 3 is
    # 7 at another start, window 4 is 7 in another scene
    b, th, tf, n = 5, 3, 4, 4
    rng = np.random.default_rng(0)
    coords = rng.normal(size=(b, tf, 1 + n, 2))
    x = np.zeros((b, th, 1 + n, 2))
    x[0, :, 1] = [2.0, 0.0]
    x[0, :, 2] = [1.0, 0.0]
    x[0, :, 3] = [3.0, 0.0]
    mask = np.ones((b, th, 1 + n), dtype=bool)
    anchor = x[:, -1].copy()
    win = Windows(
        np.array([0, 0, 0, 0, 1]),
        np.array([5, 7, 8, 7, 7]),
        np.array([10, 10, 10, 11, 10]),
        np.array([[7, 8, 9, -1]] + [[-1] * n] * 4),
    )
    out = strangers_own_tracks(coords, x, mask, anchor, win)
    np.testing.assert_array_equal(out[0, :, 1], coords[1, :, 0] + [2.0, 0.0])
    unchanged = np.ones_like(out, dtype=bool)
    unchanged[0, :, 1] = False
    np.testing.assert_array_equal(out[unchanged], coords[unchanged])
    # the companion is a stranger once it never came within 1.2 m ...
    x[0, :, 2] = [1.5, 0.0]
    anchor = x[:, -1].copy()
    out = strangers_own_tracks(coords, x, mask, anchor, win)
    np.testing.assert_array_equal(out[0, :, 2], coords[2, :, 0] + [1.5, 0.0])
    # ... and a companion again if it did at one step where the ego and it were both seen
    x[0, 0, 2] = [1.0, 0.0]
    out = strangers_own_tracks(coords, x, mask, anchor, win)
    np.testing.assert_array_equal(out[0, :, 2], coords[0, :, 2])
    mask[0, 0, 0] = False
    out = strangers_own_tracks(coords, x, mask, anchor, win)
    np.testing.assert_array_equal(out[0, :, 2], coords[2, :, 0] + [1.5, 0.0])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 12), st.integers(0, 4))
def test_strangers_own_tracks_equal_the_reference(seed, b, n):
    rng = np.random.default_rng(seed)
    th, tf, agents = 3, 2, 5
    coords = rng.normal(size=(b, tf, 1 + n, 2))
    # float32 histories and anchors, as a batch holds them (the kernel reads them so)
    x = rng.uniform(-3, 3, size=(b, th, 1 + n, 2)).astype(np.float32)
    x[rng.random((b, th, 1 + n)) < 0.1] = 0.0  # coincident points
    x[rng.random((b, th, 1 + n)) < 0.05] = np.float32(1.2)  # on the companion's edge
    mask = rng.random((b, th, 1 + n)) < 0.8
    anchor = rng.uniform(-3, 3, size=(b, 1 + n, 2)).astype(np.float32)
    win = Windows(
        rng.integers(0, 2, b),
        rng.integers(0, agents, b),
        rng.integers(0, 3, b),
        rng.integers(-1, agents, (b, n)),
    )
    got = strangers_own_tracks(coords, x, mask, anchor, win)  # masi_fast's Rust kernel
    np.testing.assert_array_equal(got, _reference(coords, x, mask, anchor, win))
    twin = reference.strangers_own_tracks(coords, x, mask, anchor, *win)
    np.testing.assert_array_equal(got, twin)


def _scene_and_model(radius):
    rng = np.random.default_rng(3)
    t, agents = 40, 7
    start = rng.uniform(0, 8, (1, agents, 2))
    tracks = start + np.cumsum(rng.normal(0, 0.3, (t, agents, 2)), axis=0)
    tracks[rng.random((t, agents)) < 0.05] = np.nan
    samples = masi_fast.build_samples(tracks, radius, 4, 3, max_members=4)
    torch.manual_seed(0)
    kw = {"residual": "velocity", "coord_features": "motion", "heading_frame": True}
    model = DARNN(5, 4, 3, own_frame=True, **kw)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.2 * torch.randn_like(p))  # away from constant velocity
    return tracks, samples, model.eval()


def _history_only(model, tracks, samples):
    """Every agent's window of the history alone at each start, as the stream makes them
    (frame_samples), predicted: (its batch with "coords", its Windows)."""
    h, rows, ids = samples.history, [], [[], [], [], []]
    for s in np.unique(samples.start).tolist():
        fs = masi_fast.frame_samples(tracks[s : s + h], samples.radius, h, max_members=4)
        b = ClusterDataset(tracks[s : s + h], fs, "ts").get_batch(np.arange(len(fs)), future=False)
        b["coords"] = predict_batch(
            model, b, framework="ts", radius=samples.radius, future=3
        ).coords
        rows.append(b)
        for out, a in zip(ids, (np.zeros(len(fs), np.int64), fs.ego, fs.start + s, fs.members)):
            out.append(a)
    batch = {k: np.concatenate([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    batch = {k: (torch.from_numpy(v) if k != "coords" else v) for k, v in batch.items()}
    return batch, Windows(*(np.concatenate(a) for a in ids))


def test_a_strangers_own_track_does_not_depend_on_its_future():
    """The scored window of (ego, start) predicts the same coordinates whether a stranger of it
    stays in the scene after the history or leaves: its own track comes from the history
    (was: from its own scored window, which exists only if it stays the whole horizon)."""
    from masi_model.evaluation.scoring import _collect

    tracks, samples, model = _scene_and_model(3.7)
    h, future = samples.history, samples.future
    ds = ClusterDataset(tracks, samples, "ts")
    # a window with a member that is also an ego at that start and is never within 1.2 m
    key = {(e, s) for e, s in zip(samples.ego.tolist(), samples.start.tolist())}
    batch = ds.get_batch(np.arange(len(ds)))
    picked = None
    for i, (e, s) in enumerate(zip(samples.ego.tolist(), samples.start.tolist())):
        for j, m in enumerate(samples.members[i].tolist()):
            gaps = np.hypot(*(batch["x"][i, :, 1 + j] - batch["x"][i, :, 0]).numpy().T)
            seen = (batch["x_mask"][i, :, 1 + j] & batch["x_mask"][i, :, 0]).numpy()
            if m >= 0 and (m, s) in key and seen.any() and (gaps[seen] > COMPANION_M).all():
                picked = (i, e, s, m)
                break
        if picked:
            break
    assert picked is not None
    i, e, s, m = picked
    gone = tracks.copy()
    gone[s + h + 1 :, m] = np.nan  # the stranger leaves one step into the horizon
    cut = masi_fast.build_samples(gone, 3.7, h, future, max_members=4)
    row = np.flatnonzero((cut.ego == e) & (cut.start == s))
    assert len(row) == 1 and not ((cut.ego == m) & (cut.start == s)).any()
    np.testing.assert_array_equal(cut.members[row[0]], samples.members[i])
    coords = [
        np.concatenate(
            _collect(model, ClusterDataset(t, smp, "ts"), 64, "cpu", 0, False)[0].coords[0]
        )
        for t, smp in ((tracks, samples), (gone, cut))
    ]
    np.testing.assert_array_equal(coords[1][row[0]], coords[0][i])


@pytest.mark.parametrize("radius", [0.8, 3.7])
def test_evaluate_labels_strangers_from_their_own_windows(radius):
    """Whole-dataset evaluation (any batch size, a ClusterConcat of two copies) gives the labels
    of the reference composition, and the joint ones without ``own_frame``; within 0.8 m every
    member is a companion."""
    tracks, samples, model = _scene_and_model(radius)
    ds = ClusterDataset(tracks, samples, "ts")
    batch = ds.get_batch(np.arange(len(ds)))
    joint = predict_batch(model, batch, framework="ts", radius=radius, future=3)
    win = Windows(np.zeros(len(ds), np.int64), samples.ego, samples.start, samples.members)
    own, own_win = _history_only(model, tracks, samples)
    x, m, a = (
        np.concatenate([own[k].numpy(), batch[k].numpy()]) for k in ("x", "x_mask", "anchor")
    )
    every = Windows(*(np.concatenate([u, v]) for u, v in zip(own_win, win)))
    want = _reference(np.concatenate([own["coords"], joint.coords]), x, m, a, every)[
        len(own_win.ego) :
    ]
    assert np.array_equal(want, joint.coords) == (radius < COMPANION_M)
    from masi_model.evaluation.scoring import _from_coords

    labels = _from_coords("ts", want, batch, radius, 0.0, QtcOptions.of(ds)).labels
    from masi_model.evaluation.metrics import label_scores

    ref = label_scores(batch["y_qtc1"].numpy(), labels["ts,1"], "c1")["d_qtc_mean"]
    for data, bs in ((ds, 7), (ds, 1000), (ClusterConcat([ds, ds]), 16)):
        got = {r["framework"]: r["d_qtc_mean"] for r in evaluate(model, data, batch_size=bs)}
        assert got["ts,1"] == pytest.approx(ref, rel=1e-12)
    model.own_frame = False  # the cluster's joint prediction for every member
    got = {r["framework"]: r for r in evaluate(model, ds, batch_size=7)}
    assert got["ts,1"]["d_qtc_mean"] == pytest.approx(
        label_scores(batch["y_qtc1"].numpy(), joint.labels["ts,1"], "c1")["d_qtc_mean"], rel=1e-12
    )
    sub = limit(ds, len(ds) // 2, seed=1)
    ids = window_ids(sub)
    np.testing.assert_array_equal(ids.ego, samples.ego[np.asarray(sub.indices)])
    np.testing.assert_array_equal(ids.start, samples.start[np.asarray(sub.indices)])
    both = window_ids(ClusterConcat([ds, ds]))
    np.testing.assert_array_equal(both.part, np.repeat([0, 1], len(ds)))


def test_window_ids_of_other_datasets_is_none():
    from masi_model.windows.synthetic import SyntheticClusters

    assert window_ids(SyntheticClusters(4, "ts")) is None
    assert window_ids(torch.utils.data.TensorDataset(torch.zeros(3))) is None


def test_bad_inputs_are_named():
    b, n = 2, 1
    args = dict(
        coords=np.zeros((b, 3, 1 + n, 2)),
        x=np.zeros((b, 2, 1 + n, 2), np.float32),
        x_mask=np.ones((b, 2, 1 + n), bool),
        anchor=np.zeros((b, 1 + n, 2), np.float32),
        part=np.zeros(b, np.int64),
        ego=np.arange(b),
        start=np.zeros(b, np.int64),
        members=np.zeros((b, n), np.int64),
    )
    with pytest.raises(TypeError, match="coords must be a real float array"):
        masi_fast.strangers_own_tracks(**{**args, "coords": np.zeros((b, 3, 2, 2), bool)})
    with pytest.raises(TypeError, match="x_mask must be a bool array"):
        masi_fast.strangers_own_tracks(**{**args, "x_mask": np.ones((b, 2, 2))})
    with pytest.raises(TypeError, match="members must be an integer array"):
        masi_fast.strangers_own_tracks(**{**args, "members": np.zeros((b, n))})
    with pytest.raises(ValueError, match="must agree"):
        masi_fast.strangers_own_tracks(**{**args, "members": np.zeros((b, 2), np.int64)})
    with pytest.raises(ValueError, match="near_m must be a finite number"):
        masi_fast.strangers_own_tracks(**args, near_m=float("nan"))
    with pytest.raises(TypeError, match="near_m must be a real number"):
        masi_fast.strangers_own_tracks(**args, near_m="a")
    huge = np.full((b, n), 2**64 - 1, np.uint64)  # was wrapped to -1: a fake member
    with pytest.raises(ValueError, match="members holds .* too large for an int64"):
        masi_fast.strangers_own_tracks(**{**args, "members": huge})
    with pytest.raises(ValueError, match="coords must hold finite positions or NaN"):
        masi_fast.strangers_own_tracks(**{**args, "coords": np.full((b, 3, 1 + n, 2), np.inf)})
    out = masi_fast.strangers_own_tracks(**args)
    assert out.dtype == np.float64 and out.shape == (b, 3, 1 + n, 2)


def test_an_x_mask_with_other_axes_is_a_shape_error():
    """x_mask is (B, T_h, 1 + n*): other axes were rust-numpy's bare "dimensionality mismatch"."""
    b, tf, th, n = 2, 2, 3, 1
    args = (np.zeros((b, tf, n + 1, 2)), np.zeros((b, th, n + 1, 2)))
    rest = (np.zeros((b, n + 1, 2)), np.zeros(b, int), np.arange(b), np.zeros(b, int))
    for mask in (np.ones((b, th), bool), np.bool_(True)):
        with pytest.raises(masi_fast.ShapeError, match=r"x_mask must be a \(B, T_h, 1 \+ n\*\)"):
            masi_fast.strangers_own_tracks(*args, mask, *rest, np.zeros((b, n), int))
