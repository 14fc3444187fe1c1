"""ClusterDataset (lazy torch samples) and split_rows.

The item checks compare the dataset with the public window functions of ``masi_fast``: Rust
against Rust, a check of the plumbing (rows, masks, fill, slicing). The kernels themselves are
checked against the independent ``masi_fast.reference`` in test_samples*.py.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from masi_fast import build_samples, coord_windows, qtc_windows  # noqa: E402
from masi_model.windows.build import limit  # noqa: E402
from masi_model.windows.dataset import (  # noqa: E402
    ClusterConcat,
    ClusterDataset,
    direct_batches,
    split_rows,
)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(11)
    tracks = np.cumsum(rng.normal(0, 0.2, (60, 10, 2)), axis=0) + rng.uniform(0, 3, (10, 2))
    tracks[rng.random((60, 10)) < 0.05] = np.nan
    tracks[:, 9] = (1.5, 1.5)  # a static object
    static = np.zeros(10, bool)
    static[9] = True
    samples = build_samples(tracks, 1.5, 4, 3, static=static)
    assert len(samples) > 50
    return tracks, samples


@pytest.mark.parametrize(
    ("framework", "variant", "classes"), [("qtc4", "c1", 82), ("qtc6", "c2", 730)]
)
def test_qtc_items(scene, framework, variant, classes):
    tracks, s = scene
    ds = ClusterDataset(tracks, s, framework)
    assert len(ds) == len(s)
    assert (ds.n_classes, ds.n_series, ds.n_members) == (classes, s.n_members, s.n_members)
    assert (ds.history, ds.future, ds.radius, ds.framework) == (4, 3, 1.5, framework)
    q = qtc_windows(tracks, s, variant).astype(np.int64)
    item = ds[5]
    assert set(item) == {"x", "y"}
    assert item["x"].dtype == torch.int64 and item["x"].shape == (4, s.n_members)
    assert item["y"].shape == (3, s.n_members)
    np.testing.assert_array_equal(item["x"].numpy(), q[5, :4])
    np.testing.assert_array_equal(item["y"].numpy(), q[5, 4:])
    assert int(item["y"].max()) <= classes - 1
    np.testing.assert_array_equal(ds[-1]["y"].numpy(), q[-1, 4:])


def test_ts_items(scene):
    tracks, s = scene
    ds = ClusterDataset(tracks, s, "ts", fill=-7.0)
    assert ds.n_series == 1 + s.n_members and ds.n_classes is None
    c = coord_windows(tracks, s)
    fake_rows = np.flatnonzero((s.members == -1).any(axis=1))
    i = int(fake_rows[0])
    item = ds[i]
    n = 1 + s.n_members
    shapes = {
        "x": (4, n, 2),
        "x_mask": (4, n),
        "y": (3, n, 2),
        "y_mask": (3, n),
        "anchor": (n, 2),
        "anchor_mask": (n,),
        "y_qtc1": (3, s.n_members),
        "y_qtc2": (3, s.n_members),
    }
    assert {k: tuple(v.shape) for k, v in item.items()} == shapes
    assert item["x"].dtype == torch.float32 and item["x_mask"].dtype == torch.bool
    assert item["y_qtc1"].dtype == torch.int64
    mask = ~np.isnan(c[i]).any(axis=-1)
    np.testing.assert_array_equal(item["x_mask"].numpy(), mask[:4])
    np.testing.assert_array_equal(item["y_mask"].numpy(), mask[4:])
    want = np.where(mask[..., None], c[i], -7.0).astype(np.float32)
    np.testing.assert_array_equal(item["x"].numpy(), want[:4])
    np.testing.assert_array_equal(item["y"].numpy(), want[4:])
    np.testing.assert_array_equal(item["anchor"].numpy(), want[3])
    # The ego is the origin of its anchor; a fake member is masked out everywhere.
    np.testing.assert_array_equal(item["anchor"][0].numpy(), [0.0, 0.0])
    j = 1 + int(np.flatnonzero(s.members[i] == -1)[0])
    assert not item["x_mask"][:, j].any() and (item["x"][:, j] == -7.0).all()
    # True labels are exactly the future QTC windows.
    np.testing.assert_array_equal(item["y_qtc1"].numpy(), qtc_windows(tracks, s, "c1")[i, 4:])
    np.testing.assert_array_equal(item["y_qtc2"].numpy(), qtc_windows(tracks, s, "c2")[i, 4:])


@pytest.mark.parametrize("framework", ["qtc4", "ts"])
def test_dataloader_batches_match_items(scene, framework):
    tracks, s = scene
    rows = np.arange(3, len(s), 4)
    ds = ClusterDataset(tracks, s, framework, rows=rows)
    assert len(ds) == len(rows)
    order = np.random.default_rng(0).permutation(len(ds))[:8].tolist()
    loader = torch.utils.data.DataLoader(ds, batch_size=8, sampler=order)
    batch = next(iter(loader))
    for key, value in batch.items():
        assert value.shape[0] == 8
        for b, pos in enumerate(order):
            torch.testing.assert_close(value[b], ds[pos][key], rtol=0, atol=0)
    # The list-index path (DataLoader with a BatchSampler and batch_size=None).
    sampler = torch.utils.data.BatchSampler(order, batch_size=8, drop_last=False)
    fast = next(iter(torch.utils.data.DataLoader(ds, sampler=sampler, batch_size=None)))
    assert fast.keys() == batch.keys()
    for key in batch:
        torch.testing.assert_close(fast[key], batch[key], rtol=0, atol=0)
    direct = ds.get_batch([0, 1])
    want = qtc_windows(tracks, s, "c1", rows=rows[:2])[:, 4:] if framework == "qtc4" else None
    if want is not None:
        np.testing.assert_array_equal(direct["y"].numpy(), want)


@pytest.mark.parametrize("framework", ["qtc6", "ts"])
def test_direct_batches_are_the_loaders(scene, framework):
    """The evaluation's batches without a DataLoader: the loader's, tensor for tensor, for
    a dataset, a Subset and a Subset of a Subset; None for a dataset without get_batch."""
    tracks, s = scene
    prior = {"velocity_prior": True} if framework == "qtc6" else {}
    ds = ClusterDataset(tracks, s, framework, rows=np.arange(1, len(s), 2), **prior)
    inner = torch.utils.data.Subset(ds, np.random.default_rng(1).permutation(len(ds))[:20])
    parts = [
        ClusterDataset(tracks, s, framework, rows=np.arange(i, len(s), 3), **prior)
        for i in range(2)
    ]
    joined = limit(ClusterConcat(parts), 25, seed=3)  # a Subset of two scenes' parts
    for data in (ds, inner, torch.utils.data.Subset(inner, [5, 0, -1, 3, 3, 7, 11]), joined):
        direct = direct_batches(data, 3)
        loader = list(torch.utils.data.DataLoader(data, batch_size=3, shuffle=False))
        assert direct is not None and len(direct) == len(loader) == -(-len(data) // 3)
        for got, want in zip(direct, loader, strict=True):
            assert got.keys() == want.keys()
            for key in want:
                assert got[key].dtype == want[key].dtype
                torch.testing.assert_close(got[key], want[key], rtol=0, atol=0, equal_nan=True)
    assert direct_batches(torch.utils.data.TensorDataset(torch.zeros(4)), 2) is None
    with pytest.raises(TypeError, match="integers"):  # as the loader's items would refuse them
        direct_batches(torch.utils.data.Subset(ds, [0.5, 1.0]), 2)


@pytest.mark.parametrize("framework", ["qtc4", "ts"])
def test_batch_without_future_is_the_history_part(scene, framework):
    tracks, s = scene
    ds = ClusterDataset(tracks, s, framework)
    rows = np.arange(0, len(ds), 3)
    full, past = ds.get_batch(rows), ds.get_batch(rows, future=False)
    future = {"y", "y_mask", "y_qtc1", "y_qtc2"}
    assert past.keys() == full.keys() - future
    assert len(past) == (1 if framework == "qtc4" else 4)
    for key, value in past.items():
        torch.testing.assert_close(value, full[key], rtol=0, atol=0)


@pytest.mark.parametrize("framework", ["qtc6", "ts"])
def test_qtc_options_reach_the_items(scene, framework):
    tracks, s = scene
    opts = {"definition": "qsrlib", "threshold": 0.1, "angle_threshold": 0.4}
    ds = ClusterDataset(tracks, s, framework, **opts)
    got = ds.get_batch(np.arange(len(ds)))
    want = qtc_windows(tracks, s, "c2", **opts)[:, 4:]
    np.testing.assert_array_equal((got["y"] if framework == "qtc6" else got["y_qtc2"]), want)
    assert (want != qtc_windows(tracks, s, "c2")[:, 4:]).any()


def test_dataset_bad_input(scene):
    tracks, s = scene
    with pytest.raises(ValueError, match="framework"):
        ClusterDataset(tracks, s, "qtc5")
    with pytest.raises(TypeError, match="Samples"):
        ClusterDataset(tracks, s.members, "ts")
    with pytest.raises(ValueError, match="steps"):
        ClusterDataset(tracks[:-1], s, "ts")
    with pytest.raises(ValueError, match="rows"):
        ClusterDataset(tracks, s, "ts", rows=[len(s)])
    ds = ClusterDataset(tracks, s, "qtc4", rows=[0, 1])
    with pytest.raises(IndexError):
        ds[2]
    for huge in (2**64 - 1, [2**64 - 2], np.array([2**63], np.uint64)):  # wrapped to -1, -2
        with pytest.raises(IndexError):
            ds[huge]
    with pytest.raises(TypeError):
        ds[0.5]


def test_chronological_split(scene):
    tracks, s = scene
    train, val, test = split_rows(s)
    # T = 60: cuts at 48 and 54; windows of 7 steps must fit inside a part.
    end = s.start + s.window
    assert (end[train] <= 48).all()
    assert ((s.start[val] >= 48) & (end[val] <= 54)).all()
    assert ((s.start[test] >= 54) & (end[test] <= 60)).all()
    everything = np.flatnonzero(end <= 48)
    np.testing.assert_array_equal(train, everything)
    # 48..54 and 54..60 hold 6 steps, less than a window: no validation or test samples.
    assert len(val) == len(test) == 0
    assert set(train).isdisjoint(val) and set(val).isdisjoint(test)
    # Cuts at 36 and 48: validation starts 36..41, test starts 48..53 (by hand).
    t2, v2, te2 = split_rows(s, fractions=(0.6, 0.2, 0.2))
    np.testing.assert_array_equal(t2, np.flatnonzero(s.start <= 29))
    np.testing.assert_array_equal(v2, np.flatnonzero((s.start >= 36) & (s.start <= 41)))
    np.testing.assert_array_equal(te2, np.flatnonzero((s.start >= 48) & (s.start <= 53)))
    assert len(v2) > 0 and len(te2) > 0
    # fractions the config accepts (a sum within 1e-6 of 1) split too
    t3, v3, te3 = split_rows(s, fractions=(0.6, 0.2, 0.2000005))
    np.testing.assert_array_equal(t3, t2)
    with pytest.raises(ValueError, match="must sum to 1"):
        split_rows(s, fractions=(0.6, 0.2, 0.21))


def test_horizons_count_half_steps_up():
    from masi_model.pipeline.samples import steps

    # at 2.5 fps: 1.0 s and 1.4 s are 2.5 and 3.5 steps (round() made them 2 and 4)
    assert [steps(t, 2.5) for t in (1.0, 1.4, 3.2, 4.8, 0.1)] == [3, 4, 8, 12, 1]
    assert steps(3.2, 15.0) == 48 and steps(4.8, 15.0) == 72


def test_random_split(scene):
    _, s = scene
    train, val, test = split_rows(s, "random", seed=3)
    n = len(s)
    assert (len(train), len(val)) == (int(0.8 * n), int(0.1 * n))
    np.testing.assert_array_equal(np.sort(np.concatenate([train, val, test])), np.arange(n))
    again = split_rows(s, "random", seed=3)
    for a, b in zip((train, val, test), again, strict=True):
        np.testing.assert_array_equal(a, b)
    other = split_rows(s, "random", seed=4)
    assert not np.array_equal(train, other[0])
    # None drew another split at each call (numpy's fresh entropy), silently
    with pytest.raises(TypeError, match="seed must be an integer, got NoneType"):
        split_rows(s, "random", seed=None)
    with pytest.raises(ValueError, match="seed must be >= 0"):
        split_rows(s, "random", seed=-1)


def test_split_bad_input(scene):
    _, s = scene
    with pytest.raises(ValueError, match="how"):
        split_rows(s, "temporal")
    with pytest.raises(ValueError, match="sum to 1"):
        split_rows(s, fractions=(0.8, 0.1, 0.2))
    with pytest.raises(ValueError, match="fractions"):
        split_rows(s, fractions=(0.8, 0.2))
    with pytest.raises(ValueError, match="n_steps"):
        split_rows(s, n_steps=10)


def test_review_findings_on_arguments(scene):
    """Found by a review: each refused or misread before. Shorter tracks were blamed on a
    sample's window, not on the scene's length; a fractional prior_future was cut to an int;
    split_rows(n_steps=12.0) raised an error naming nothing; a 0-d index gave a batch of one;
    two parts of NaN fill were refused as different (NaN != NaN)."""
    tracks, s = scene
    with pytest.raises(ValueError, match="tracks has T = 59 steps but the samples were built"):
        ClusterDataset(tracks[:-1], s, "ts")
    for bad, err in ((2.5, TypeError), ("3", TypeError), (-1, ValueError)):
        with pytest.raises(err, match="prior_future"):
            ClusterDataset(tracks, s, "qtc4", velocity_prior=True, prior_future=bad)
    with pytest.raises(TypeError, match="n_steps must be an integer, got float"):
        split_rows(s, n_steps=60.0)
    ds = ClusterDataset(tracks, s, "ts")
    for index in (torch.tensor(3), np.int64(3), np.array(3)):
        item = ds[index]
        assert item["x"].shape == ds[3]["x"].shape and torch.equal(item["x"], ds[3]["x"])
    parts = [ClusterDataset(tracks, s, "ts", fill=float("nan"), rows=[r]) for r in (0, 1)]
    joined = ClusterConcat(parts)
    assert np.isnan(joined.fill) and len(joined) == 2
    with pytest.raises(ValueError, match="must share fill"):
        ClusterConcat([parts[0], ClusterDataset(tracks, s, "ts", fill=0.0)])
