"""Scoring: d_QTC statistics against a plain reference, coordinates -> labels, baselines."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import masi_fast
from masi_model.evaluation.baselines import ConstantVelocity, Persistence
from masi_model.evaluation.labels import qtc_from_coords
from masi_model.evaluation.metrics import displacement_errors, label_scores
from masi_model.evaluation.scoring import coords_to_labels, evaluate
from masi_model.model import DARNN
from masi_model.windows.synthetic import SyntheticClusters

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# --- references written from the definitions ------------------------------------------------
# The QTC states themselves come from masi_fast.encode_qtc_indices (Rust against Rust here);
# what these references check independently is the scoring rule around them (radius, masks,
# impossible states). The QTC oracle is masi_fast.reference (test_qtc*.py).


def ref_qtc_from_coords(coords: np.ndarray, variant: str, radius: float) -> np.ndarray:
    """One pair at a time: the label of (ego, member j) at step t encodes t-1 -> t."""
    b, t, s, _ = coords.shape
    imp = masi_fast.impossible_index(variant)
    out = np.full((b, t - 1, s - 1), imp, dtype=np.int64)
    for i in range(b):
        for j in range(1, s):
            pair = coords[i][:, [0, j], :]
            idx = masi_fast.encode_qtc_indices(pair, variant)[:, 0, 1]
            for k in range(1, t):
                d = np.hypot(*(pair[k, 1] - pair[k, 0]))
                if np.isfinite(d) and d <= radius:
                    out[i, k - 1, j - 1] = idx[k]
    return out


def ref_distance(a: np.ndarray, b: np.ndarray, variant: str) -> np.ndarray:
    sa = masi_fast.qtc_symbols(a, variant).astype(np.int64)
    sb = masi_fast.qtc_symbols(b, variant).astype(np.int64)
    return np.abs(sa - sb).sum(-1)


coords_st = arrays(
    np.float64,
    st.tuples(st.integers(0, 3), st.integers(1, 5), st.integers(1, 4), st.just(2)),
    elements=st.one_of(st.floats(-3, 3, allow_nan=False), st.just(np.nan)),
)


@settings(max_examples=80, deadline=None)
@given(coords=coords_st, variant=st.sampled_from(["c1", "c2"]), radius=st.floats(0.1, 5.0))
def test_masi_fast_qtc_from_coords_agrees_with_the_scoring_rule(coords, variant, radius):
    np.testing.assert_array_equal(
        qtc_from_coords(coords, variant, radius), ref_qtc_from_coords(coords, variant, radius)
    )


def test_non_finite_predictions_count_as_absent():
    rng = np.random.default_rng(0)
    c = rng.normal(size=(2, 4, 3, 2))
    bad = c.copy()
    bad[0, 2, 1, 0] = np.inf
    nan = c.copy()
    nan[0, 2, 1, 0] = np.nan
    np.testing.assert_array_equal(qtc_from_coords(bad, "c1", 2.0), qtc_from_coords(nan, "c1", 2.0))
    assert bad[0, 2, 1, 0] == np.inf  # the input is not modified


def test_qtc_from_coords_bad_input():
    with pytest.raises(ValueError, match="shape"):
        qtc_from_coords(np.zeros((2, 3, 2)), "c1", 1.0)
    with pytest.raises(ValueError, match="variant"):
        qtc_from_coords(np.zeros((1, 3, 2, 2)), "b", 1.0)


idx_pair = st.integers(1, 4).flatmap(
    lambda s: st.integers(1, 4).flatmap(lambda t: st.integers(1, 3).map(lambda n: (s, t, n)))
)


@settings(max_examples=60, deadline=None)
@given(shape=idx_pair, variant=st.sampled_from(["c1", "c2"]), seed=st.integers(0, 2**31))
def test_label_scores_match_reference(shape, variant, seed):
    rng = np.random.default_rng(seed)
    top = masi_fast.impossible_index(variant)
    # impossible states are frequent in real clusters: draw them often
    t = np.where(rng.random(shape) < 0.3, top, rng.integers(0, top + 1, shape))
    p = np.where(rng.random(shape) < 0.3, top, rng.integers(0, top + 1, shape))
    p = np.where(rng.random(shape) < 0.3, t, p)
    s = label_scores(t, p, variant)
    d = ref_distance(t, p, variant).astype(float)
    assert s["d_qtc_mean"] == pytest.approx(d.mean())
    assert s["d_qtc_std"] == pytest.approx(d.std(), abs=1e-9)
    real = t != top
    if real.any():
        assert s["d_qtc_masked_mean"] == pytest.approx(d[real].mean())
        assert s["d_qtc_masked_std"] == pytest.approx(d[real].std(), abs=1e-9)
    else:
        assert s["d_qtc_masked_mean"] is None and s["d_qtc_masked_count"] == 0
    assert s["accuracy"] == pytest.approx((t == p).mean())
    assert s["d_qtc_per_step"] == pytest.approx([d[:, k].mean() for k in range(shape[1])])
    assert s["accuracy_per_step"] == pytest.approx([(t == p)[:, k].mean() for k in range(shape[1])])
    assert s["labels"] == t.size


def test_impossible_counts_as_in_the_paper():
    # true impossible (all 10) vs the all-zero C1 state: |10 - 0| * 4 = 40
    zero = masi_fast.qtc_index(np.zeros(4, dtype=np.int8))
    s = label_scores(np.full((1, 1, 1), 81), np.full((1, 1, 1), zero), "c1")
    assert s["d_qtc_mean"] == 40.0
    assert s["d_qtc_masked_mean"] is None  # the only position is outside the cluster


def test_displacement_errors_by_hand():
    true = np.zeros((1, 2, 2, 2))
    pred = true.copy()
    pred[0, 0, 0] = [3.0, 4.0]  # ego, step 0: 5 m
    pred[0, 1, 1] = [0.0, 2.0]  # member, last step: 2 m
    pred[0, 0, 1] = [9.0, 9.0]  # member, step 0: masked out
    mask = np.array([[[True, False], [True, True]]])
    e = displacement_errors(pred, true, mask)
    assert e["ade_ego"] == pytest.approx(2.5)
    assert e["fde_ego"] == pytest.approx(0.0)
    assert e["ade_members"] == pytest.approx(2.0)
    assert e["fde_members"] == pytest.approx(2.0)
    pred[0, 1, 0] = [np.nan, 0.0]  # a diverged ego prediction at a scored step
    e = displacement_errors(pred, true, mask)
    assert e["ade_ego"] is None and e["fde_ego"] is None  # was 5.0 / None: the rest alone
    assert e["ade_members"] == pytest.approx(2.0)


def test_true_coordinates_give_the_true_labels():
    """coords_to_labels on the true future reproduces y_qtc1/y_qtc2 exactly (same rule)."""
    ds = SyntheticClusters(12, "ts", history=4, future=5, n_members=3, seed=5)
    items = [ds[i] for i in range(len(ds))]
    b = {k: torch.stack([it[k] for it in items]) for k in items[0]}
    for v in ("c1", "c2"):
        lab = coords_to_labels(
            b["anchor"].numpy(),
            b["anchor_mask"].numpy(),
            ds.window[:, 1 + 4 :],  # true future, NaN for fake members
            b["x_mask"].numpy(),
            v,
            ds.radius,
        )
        np.testing.assert_array_equal(lab, b[f"y_qtc{v[1]}"].numpy())
        # fake members (x_mask all False) are impossible whatever is predicted there
        fake = ~b["x_mask"].numpy()[:, :, 1:].any(1)
        junk = coords_to_labels(
            b["anchor"].numpy(),
            b["anchor_mask"].numpy(),
            np.zeros((12, 5, 4, 2)),
            b["x_mask"].numpy(),
            v,
            ds.radius,
        )
        assert (junk.transpose(0, 2, 1)[fake] == masi_fast.impossible_index(v)).all()


def test_constant_velocity_is_exact_on_straight_lines():
    ds = SyntheticClusters(10, "ts", history=3, future=6, n_members=2, seed=2, turn_std=0.0)
    res = {r["framework"]: r for r in evaluate(ConstantVelocity(), ds)}
    assert set(res) == {"cv,1", "cv,2"}
    assert res["cv,1"]["ade_ego"] < 1e-5 and res["cv,1"]["fde_members"] < 1e-5
    assert res["cv,1"]["d_qtc_mean"] < 0.02 and res["cv,2"]["d_qtc_mean"] < 0.05
    assert res["cv,1"]["samples"] == 10


def test_constant_velocity_by_hand():
    x = torch.tensor([[[[0.0, 0.0], [1.0, 1.0]], [[1.0, 0.0], [0.0, 0.0]]]])  # (1, 2, 2, 2)
    m = torch.tensor([[[True, True], [True, False]]])
    p = ConstantVelocity().predict_coords(x, m, 2)
    np.testing.assert_allclose(p[0, :, 0], [[2.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(p[0, :, 1], [[1.0, 1.0], [1.0, 1.0]])  # last seen, velocity 0


def test_persistence_same_on_qtc_and_ts_data():
    """The two data paths (indices and coordinates) score persistence identically."""
    kw = {"history": 4, "future": 5, "n_members": 3, "seed": 9}
    r4 = evaluate(Persistence(), SyntheticClusters(15, "qtc4", **kw))
    r6 = evaluate(Persistence(), SyntheticClusters(15, "qtc6", **kw))
    rts = {r["framework"]: r for r in evaluate(Persistence(), SyntheticClusters(15, "ts", **kw))}
    assert [r["framework"] for r in r4] == ["persist,1"]
    assert [r["framework"] for r in r6] == ["persist,2"]
    for r in (r4[0], r6[0]):
        o = rts[r["framework"]]
        assert r["d_qtc_mean"] == pytest.approx(o["d_qtc_mean"])
        assert r["d_qtc_masked_mean"] == pytest.approx(o["d_qtc_masked_mean"])
        assert r["accuracy"] == pytest.approx(o["accuracy"])


def test_persistence_by_hand():
    x = torch.tensor([[[1, 2], [3, 4]]])
    np.testing.assert_array_equal(Persistence.from_indices(x, 3)[0], [[3, 4]] * 3)


def test_evaluate_model_entries_and_errors():
    ds = SyntheticClusters(9, "ts", history=4, future=3, n_members=2, seed=1)
    torch.manual_seed(0)
    m = DARNN(3, 4, 3, hidden=8)
    res = evaluate(m, ds, batch_size=4, device="cpu")
    assert [r["framework"] for r in res] == ["ts,1", "ts,2"]
    for r in res:
        for k in ("d_qtc_mean", "d_qtc_std", "latency_ms_per_sample", "ade_ego", "fde_members"):
            assert np.isfinite(r[k]), k
        assert r["samples"] == 9 and len(r["d_qtc_per_step"]) == 3 and r["radius_m"] == 3.0
        assert r["latency_ms_per_batch"] >= r["latency_ms_per_sample"]
    with pytest.raises(ValueError, match="does not fit"):
        evaluate(DARNN(2, 4, 3, n_classes=82, hidden=8), ds)
    with pytest.raises(ValueError, match="T_f"):
        evaluate(DARNN(3, 4, 5, hidden=8), ds)
    with pytest.raises(ValueError, match="ts"):
        evaluate(ConstantVelocity(), SyntheticClusters(3, "qtc4"))
    with pytest.raises(TypeError, match="DARNN"):
        evaluate(object(), ds)
    with pytest.raises(ValueError, match="batch_size"):
        evaluate(m, ds, batch_size=0)
    with pytest.raises(ValueError, match="fps"):
        evaluate(m, ds, fps=0)
    r = evaluate(Persistence(), ds, fps=2.5)[0]
    assert r["horizon_s"] == pytest.approx(3 / 2.5) and r["history_s"] == pytest.approx(4 / 2.5)
    assert res[0]["horizon_s"] is None


def test_compare_to_baselines():
    from masi_model.evaluation import compare_to_baselines

    rows = [
        {"framework": "ts,1", "variant": "c1", "d_qtc_mean": 2.0},
        {"framework": "ts,2", "variant": "c2", "d_qtc_mean": 1.0},
        {"framework": "cv,1", "variant": "c1", "d_qtc_mean": 1.5},
        {"framework": "persist,1", "variant": "c1", "d_qtc_mean": 3.0},
        {"framework": "cv,2", "variant": "c2", "d_qtc_mean": 1.25},
    ]
    c = compare_to_baselines(rows)
    assert set(c) == {"ts,1", "ts,2"}
    assert c["ts,1"]["margins"] == {"cv,1": 0.5, "persist,1": -1.0}
    assert not c["ts,1"]["beats_all"]
    assert c["ts,2"]["margins"] == {"cv,2": -0.25} and c["ts,2"]["beats_all"]


def test_evaluate_a_subset():
    ds = SyntheticClusters(10, "qtc4", history=3, future=2, n_members=2, seed=3)
    part = torch.utils.data.Subset(torch.utils.data.Subset(ds, range(8)), range(2, 6))
    r = evaluate(Persistence(), part)[0]
    assert r["samples"] == 4
    items = [ds[i] for i in range(2, 6)]
    t = np.stack([it["y"].numpy() for it in items])
    p = np.stack([np.repeat(it["x"].numpy()[-1:], 2, axis=0) for it in items])
    assert r["d_qtc_mean"] == pytest.approx(ref_distance(t, p, "c1").mean())


def test_predict_matches_evaluate_and_the_baseline():
    from masi_model.evaluation import predict

    ds = SyntheticClusters(10, "ts", history=3, future=4, n_members=2, seed=8)
    out = predict(ConstantVelocity(), ds, rows=[7, 2, 5])
    items = [ds[i] for i in (7, 2, 5)]
    x = torch.stack([it["x"] for it in items])
    xm = torch.stack([it["x_mask"] for it in items])
    np.testing.assert_allclose(out["pred_coords"], ConstantVelocity().predict_coords(x, xm, 4))
    np.testing.assert_array_equal(out["true_coords"], np.stack([it["y"] for it in items]))
    true1, pred1 = out["labels"]["cv,1"]
    np.testing.assert_array_equal(true1, np.stack([it["y_qtc1"] for it in items]))
    full = predict(ConstantVelocity(), ds)
    r = {e["framework"]: e for e in evaluate(ConstantVelocity(), ds)}
    t, p = full["labels"]["cv,2"]
    assert r["cv,2"]["d_qtc_mean"] == pytest.approx(ref_distance(t, p, "c2").mean())
    q = predict(Persistence(), SyntheticClusters(5, "qtc4", history=3, future=4), rows=[1])
    assert q["pred_coords"] is None and q["labels"]["persist,1"][0].shape == (1, 4, 3)
    with pytest.raises(ValueError, match="rows"):
        predict(Persistence(), ds, rows=[10])


def test_members_unseen_in_the_history_are_not_scored_for_ade():
    """With membership "window" a member may join after the history: constant velocity has
    no position for it, so it is scored for no predictor (F^ts's ADE used to count it while
    constant velocity's could not)."""
    from masi_model.evaluation.scoring import predict
    from masi_model.windows.build import cluster_dataset

    tracks = np.full((8, 2, 2), np.nan)
    tracks[:, 0] = np.stack([0.1 * np.arange(8), np.zeros(8)], 1)  # the ego walks
    tracks[3:, 1] = np.stack([0.5 + 0.1 * np.arange(5), np.full(5, 0.5)], 1)  # joins late
    samples = masi_fast.build_samples(tracks, 2.0, 3, 3, membership="window", max_members=1)
    ds = cluster_dataset("ts", tracks, samples)
    batch = ds.get_batch(np.arange(len(ds)))
    seen = batch["x_mask"][:, :, 1].numpy().any(1)
    real = batch["y_mask"][:, :, 1].numpy()
    assert (~seen & real.any(1)).any() and (seen & real.any(1)).any()
    torch.manual_seed(0)
    model = DARNN(2, 3, 3, hidden=8, residual="velocity").eval()
    for who in (model, ConstantVelocity()):
        got = predict(who, ds)
        np.testing.assert_array_equal(got["coord_mask"][:, :, 1], real & seen[:, None])
        err = np.linalg.norm(got["pred_coords"] - got["true_coords"], axis=-1)[:, :, 1]
        want = err[got["coord_mask"][:, :, 1]].mean()
        entry = [e for e in evaluate(who, ds) if e["framework"] in ("ts,1", "cv,1")][0]
        assert entry["ade_members"] == pytest.approx(want)
