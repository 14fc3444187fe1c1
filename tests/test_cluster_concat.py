"""ClusterConcat: several scenes' ClusterDatasets as one batched dataset.

A batch of the concatenation must equal, value for value and in the requested order, the items
of the parts it maps to -- the definition ``torch.utils.data.ConcatDataset`` implements item by
item. Checked on the real ETH/UCY excerpts in ``tests/data`` (two scenes, split in parts as the
pipeline splits them) and on hypothesis-drawn parts and positions.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

import masi_fast  # noqa: E402
from masi_model.windows.build import DS_ATTRS, limit  # noqa: E402
from masi_model.windows.dataset import ClusterConcat, ClusterDataset, split_rows  # noqa: E402

FRAMEWORKS = ("qtc4", "qtc6", "ts")
HISTORY, FUTURE, RADIUS, N_STAR = 8, 12, 3.7, 4


@pytest.fixture(scope="module")
def scenes(excerpts):
    """(tracks, samples) of the ETH and zara01 excerpts at T_h = 8, T_f = 12, n* = 4."""
    out = []
    for name in ("biwi_eth_excerpt", "crowds_zara01_excerpt"):
        sc = masi_fast.load_ethucy(excerpts / "ethucy" / f"{name}.txt")
        s = masi_fast.build_samples(sc.tracks, RADIUS, HISTORY, FUTURE, max_members=N_STAR)
        assert len(s) > 50
        out.append((sc.tracks, s))
    return out


def _parts(scenes, framework):
    """The pipeline's parts: eth whole, zara01 split chronologically into train/val/test."""
    (eth, s_eth), (zara, s_zara) = scenes
    parts = [ClusterDataset(eth, s_eth, framework)]
    for rows in split_rows(s_zara, "chronological", (0.6, 0.2, 0.2), n_steps=zara.shape[0]):
        parts.append(ClusterDataset(zara, s_zara, framework, rows=rows))
    return parts


def _stacked_items(parts, positions):
    """The definition: item by item through torch's ConcatDataset, then stacked."""
    ref = torch.utils.data.ConcatDataset(parts)
    items = [ref[int(p)] for p in positions]
    return torch.utils.data.default_collate(items)


def _assert_same(got, want):
    assert got.keys() == want.keys()
    for key in want:
        assert got[key].dtype == want[key].dtype, key
        torch.testing.assert_close(got[key], want[key], rtol=0, atol=0, equal_nan=True)


@pytest.mark.parametrize("framework", FRAMEWORKS)
def test_batches_equal_the_parts_items_on_real_scenes(scenes, framework):
    parts = _parts(scenes, framework)
    cat = ClusterConcat(parts)
    assert len(cat) == sum(len(p) for p in parts)
    for attr in DS_ATTRS:
        assert getattr(cat, attr) == getattr(parts[0], attr)
    rng = np.random.default_rng(0)
    # Across all parts, shuffled, with repeats and positions counted from the end.
    pos = rng.integers(0, len(cat), 96)
    pos[:4] = [0, len(cat) - 1, len(parts[0]) - 1, len(parts[0])]  # the ends of parts
    want = _stacked_items(parts, pos)
    _assert_same(cat.get_batch(pos), want)
    neg = np.where(np.arange(pos.size) % 2 == 0, pos - len(cat), pos)
    _assert_same(cat[neg.tolist()], want)
    _assert_same(cat[torch.from_numpy(pos)], want)
    # DataLoader paths: __getitems__ (per-item collate) and BatchSampler + batch_size=None.
    order = pos.tolist()
    collated = next(iter(torch.utils.data.DataLoader(cat, batch_size=len(order), sampler=order)))
    _assert_same(collated, want)
    batches = torch.utils.data.BatchSampler(order, batch_size=len(order), drop_last=False)
    direct = next(iter(torch.utils.data.DataLoader(cat, sampler=batches, batch_size=None)))
    _assert_same(direct, want)
    # One item, and a batch within one part, match the part itself.
    k = len(parts[0]) + 3
    _assert_same(cat[k], parts[1][3])
    _assert_same(cat.get_batch([k, k + 1]), parts[1].get_batch([3, 4]))


def test_limit_keeps_the_batched_path(scenes):
    parts = _parts(scenes, "ts")
    cat = ClusterConcat(parts)
    sub = limit(cat, 100, seed=3)
    assert len(sub) == 100 and all(getattr(sub, a) == getattr(cat, a) for a in DS_ATTRS)
    idx = np.asarray(sub.indices)
    want = _stacked_items(parts, idx[[5, 99, 0, 42]])
    _assert_same(sub[[5, 99, 0, 42]], want)
    _assert_same(torch.utils.data.default_collate(sub.__getitems__([5, 99, 0, 42])), want)
    assert np.array_equal(limit(cat, 100, seed=3).indices, sub.indices)  # the same subset
    for bad, what in ((2.5, "max_samples"), ("3", "max_samples"), (True, "max_samples")):
        with pytest.raises(TypeError, match=what):
            limit(cat, bad, seed=3)
    with pytest.raises(TypeError, match="seed must be an integer, got NoneType"):
        limit(cat, 100, seed=None)  # another subset on every call


class CountingIndex:
    """A part's SampleIndex that records which part called its window kernels."""

    def __init__(self, index, part, calls):
        self.index, self.part, self.calls = index, part, calls

    def qtc_windows(self, *args, **kwargs):
        self.calls.append(self.part)
        return self.index.qtc_windows(*args, **kwargs)

    def coord_windows(self, *args, **kwargs):
        self.calls.append(self.part)
        return self.index.coord_windows(*args, **kwargs)


@pytest.mark.parametrize("framework", ["qtc6", "ts"])
def test_a_batch_costs_one_kernel_call_per_part(scenes, framework):
    parts = _parts(scenes, framework)
    calls = []
    for i, part in enumerate(parts):
        part.index = CountingIndex(part.index, i, calls)
    cat = ClusterConcat(parts)
    pos = np.random.default_rng(1).permutation(len(cat))[:200]
    cat.get_batch(pos)
    touched = np.unique(np.searchsorted(cat.ends, pos, side="right"))
    assert sorted(calls) == touched.tolist() and len(touched) > 1


def test_empty_parts_and_empty_batches(scenes):
    (tracks, s), _ = scenes
    empty = ClusterDataset(tracks, s, "ts", rows=[])
    full = ClusterDataset(tracks, s, "ts", rows=[3, 4, 5])
    cat = ClusterConcat([empty, full, empty, ClusterDataset(tracks, s, "ts", rows=[9])])
    assert len(cat) == 4
    _assert_same(cat.get_batch([3, 0, 2]), _stacked_items(cat.parts, [3, 0, 2]))
    none = cat.get_batch([])
    assert none["x"].shape == (0, HISTORY, 1 + N_STAR, 2) and none["y_qtc2"].shape[0] == 0


def test_concatenations_nest(scenes):
    parts = _parts(scenes, "qtc4")
    nested = ClusterConcat([ClusterConcat(parts[:2]), ClusterConcat(parts[2:])])
    flat = ClusterConcat(parts)
    pos = np.random.default_rng(2).integers(0, len(flat), 50)
    _assert_same(nested.get_batch(pos), flat.get_batch(pos))


def test_bad_parts_and_indices(scenes):
    (tracks, s), (zara, s_zara) = scenes
    ds = ClusterDataset(tracks, s, "ts")
    with pytest.raises(ValueError, match="at least one"):
        ClusterConcat([])
    with pytest.raises(TypeError, match="list of ClusterDatasets"):
        ClusterConcat(ds)
    with pytest.raises(TypeError, match=r"parts\[1\]"):
        ClusterConcat([ds, torch.utils.data.TensorDataset(torch.zeros(3))])
    with pytest.raises(ValueError, match=r"parts\[1\]\.framework"):
        ClusterConcat([ds, ClusterDataset(tracks, s, "qtc4")])
    with pytest.raises(ValueError, match=r"parts\[1\]\.fill = -1\.0 but parts\[0\]\.fill = 0\.0"):
        ClusterConcat([ds, ClusterDataset(tracks, s, "ts", fill=-1.0)])
    with pytest.raises(ValueError, match=r"parts\[1\]\.threshold"):
        ClusterConcat([ds, ClusterDataset(tracks, s, "ts", threshold=0.1)])
    other = masi_fast.build_samples(zara, RADIUS, HISTORY - 1, FUTURE, max_members=N_STAR)
    with pytest.raises(ValueError, match=r"parts\[1\]\.history = 7 but parts\[0\]\.history = 8"):
        ClusterConcat([ds, ClusterDataset(zara, other, "ts")])
    cat = ClusterConcat([ds, ClusterDataset(zara, s_zara, "ts")])
    with pytest.raises(IndexError, match="out of range"):
        cat[len(cat)]
    with pytest.raises(IndexError, match="out of range"):
        cat.get_batch([0, -len(cat) - 1])
    with pytest.raises(TypeError, match="integers"):
        cat.get_batch([0.5])
    with pytest.raises(TypeError, match="integer"):
        cat["a"]


# --- random parts ---------------------------------------------------------------------------


def _random_scene(seed: int, steps: int, agents: int):
    rng = np.random.default_rng(seed)
    tracks = np.cumsum(rng.normal(0, 0.3, (steps, agents, 2)), axis=0)
    tracks[rng.random((steps, agents)) < 0.1] = np.nan
    return tracks, masi_fast.build_samples(tracks, 2.0, 3, 2, max_members=3)


SMALL_SCENES = [_random_scene(seed, 30 + 7 * seed, 6) for seed in range(3)]


@st.composite
def concat_case(draw):
    framework = draw(st.sampled_from(FRAMEWORKS))
    fill = draw(st.sampled_from([0.0, -1.0]))
    parts = []
    for _ in range(draw(st.integers(1, 5))):
        tracks, s = SMALL_SCENES[draw(st.integers(0, len(SMALL_SCENES) - 1))]
        rows = draw(st.lists(st.integers(0, len(s) - 1), max_size=12))
        parts.append(ClusterDataset(tracks, s, framework, rows=rows, fill=fill))
    total = sum(len(p) for p in parts)
    if total == 0:
        return parts, []
    positions = draw(st.lists(st.integers(-total, total - 1), max_size=40))
    return parts, positions


@settings(max_examples=60, deadline=None)
@given(concat_case())
def test_random_concatenations_equal_the_items(case):
    parts, positions = case
    assert all(s.n_members == 3 for _, s in SMALL_SCENES)
    cat = ClusterConcat(parts)
    got = cat.get_batch(positions)
    if not positions:
        assert all(v.shape[0] == 0 for v in got.values())
        return
    n = len(cat)
    _assert_same(got, _stacked_items(parts, [p % n for p in positions]))
    # One part made of the same rows in one scene gives the same batch in one kernel call.
    if len({id(p.tracks) for p in parts}) == 1:
        first = parts[0]
        rows = np.concatenate([p.rows for p in parts])
        one = ClusterDataset(
            first.tracks, first.samples, first.framework, rows=rows, fill=first.fill
        )
        _assert_same(got, one.get_batch(positions))
