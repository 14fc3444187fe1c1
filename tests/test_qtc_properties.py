"""Property tests: the Rust QTC kernels against the pure-Python reference on random scenes.

Scenes mix a small grid of coordinates (so coincident points, collinear motion, exact ties and
static agents are common) with arbitrary floats and NaN gaps, scaled from 1e-9 to 1e9 metres.
Results must agree exactly (the reference uses the same libm operations in the same order).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import masi_fast
from masi_fast import reference as ref

SETTINGS = settings(max_examples=200, deadline=None)
GRID = [-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0]
SCALES = [1e-9, 1e-3, 1.0, 7.0, 1e6, 1e9]
VARIANTS = st.sampled_from(["b", "c1", "c2"])
DEFINITIONS = st.sampled_from(["paper", "qsrlib"])


@st.composite
def scenes(draw, max_t: int = 6, max_n: int = 5) -> np.ndarray:
    """(T, N, 2) float64 tracks with NaN gaps, static agents and degenerate geometry."""
    t = draw(st.integers(0, max_t))
    n = draw(st.integers(0, max_n))
    element = st.one_of(
        st.sampled_from(GRID),
        st.floats(-10, 10, allow_nan=False, allow_infinity=False, width=64),
        st.just(float("nan")),
    )
    tracks = draw(hnp.arrays(np.float64, (t, n, 2), elements=element))
    if t and n:
        for agent in draw(st.lists(st.integers(0, n - 1), max_size=n)):
            tracks[:, agent] = tracks[0, agent]  # static agent
        if draw(st.booleans()):
            tracks[..., 1] = 0.0  # everybody on one line
        if n > 1 and draw(st.booleans()):
            tracks[:, 1] = tracks[:, 0]  # two agents walking together (coincident)
    return tracks * draw(st.sampled_from(SCALES))


thresholds = st.one_of(st.just(0.0), st.sampled_from([0.5, 1.0]), st.floats(0, 3, width=64))
angle_thresholds = st.one_of(st.just(0.0), st.floats(0, 3.2, width=64))


@SETTINGS
@given(scenes(), VARIANTS, DEFINITIONS, thresholds, angle_thresholds)
def test_encode_matches_reference(tracks, variant, definition, threshold, angle_threshold):
    kw = {"definition": definition, "threshold": threshold, "angle_threshold": angle_threshold}
    keep = tracks.copy()
    got = masi_fast.encode_qtc(tracks, variant, **kw)
    want = ref.encode_qtc(tracks, variant, **kw)
    assert got.dtype == np.int8 and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    idx = masi_fast.encode_qtc_indices(tracks, variant, **kw)
    np.testing.assert_array_equal(idx, ref.encode_qtc_indices(tracks, variant, **kw))
    np.testing.assert_array_equal(tracks, keep)  # NaN == NaN here


@SETTINGS
@given(scenes(max_t=5, max_n=4), VARIANTS, DEFINITIONS, st.sampled_from(["f4", "view", "neg"]))
def test_float32_and_strided_views(tracks, variant, definition, layout):
    if layout == "f4":
        arr = tracks.astype(np.float32)  # the reference sees the same rounded values
        want = ref.encode_qtc(arr.astype(np.float64), variant, definition=definition)
    else:
        # A strided (or negative-stride) view into a larger buffer.
        big = np.full((2 * tracks.shape[0] + 1, 2 * tracks.shape[1] + 1, 3), 99.0)
        big[1::2, 1::2, :2] = tracks
        # "neg": steps and agents reversed, x and y swapped, all through negative strides.
        arr = big[1::2, 1::2, :2] if layout == "view" else big[-2::-2, -2::-2, 1::-1]
        assert arr.shape == tracks.shape
        want = ref.encode_qtc(np.array(arr), variant, definition=definition)
    np.testing.assert_array_equal(masi_fast.encode_qtc(arr, variant, definition=definition), want)


@st.composite
def scene_and_pairs(draw):
    tracks = draw(scenes(max_t=5, max_n=5))
    n = tracks.shape[1]
    pair = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)) if n else st.nothing()
    pairs = draw(st.lists(pair, max_size=8 if n else 0))
    return tracks, np.array(pairs, dtype=np.int64).reshape(-1, 2)


@SETTINGS
@given(scene_and_pairs(), VARIANTS, DEFINITIONS, thresholds)
def test_pairs_match_reference(scene, variant, definition, threshold):
    tracks, pairs = scene
    kw = {"definition": definition, "threshold": threshold, "pairs": pairs}
    got = masi_fast.encode_qtc(tracks, variant, **kw)
    want = ref.encode_qtc(tracks, variant, **kw)
    assert got.shape == (tracks.shape[0], pairs.shape[0], masi_fast.qtc.SYMBOLS[variant])
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(
        masi_fast.encode_qtc_indices(tracks, variant, **kw), ref.qtc_index(want)
    )


@st.composite
def index_arrays(draw, same: bool = True):
    variant = draw(VARIANTS)
    top = masi_fast.impossible_index(variant)
    shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5))
    # Bias towards the impossible index, which drives the literal / masked arithmetic.
    element = st.one_of(st.integers(0, top), st.just(top))
    a = draw(hnp.arrays(np.int64, shape, elements=element))
    b = draw(hnp.arrays(np.int64, shape, elements=element))
    return variant, a, b


@SETTINGS
@given(index_arrays(), st.booleans())
def test_distance_matches_reference(arrays, masked):
    variant, a, b = arrays
    got = masi_fast.conceptual_distance(a, b, variant, masked=masked)
    want = ref.conceptual_distance(a, b, variant, masked=masked)
    assert got.shape == a.shape
    np.testing.assert_array_equal(got, want)
    # Symmetric, zero on the diagonal, and bounded by 11 per symbol.
    if not masked:
        np.testing.assert_array_equal(got, masi_fast.conceptual_distance(b, a, variant))
        assert (masi_fast.conceptual_distance(a, a, variant) == 0).all()
    assert (got <= 11 * masi_fast.qtc.SYMBOLS[variant]).all()
    stats = masi_fast.distance_stats(a, b, variant, masked=masked)
    expect = ref.distance_stats(a, b, variant, masked=masked)
    assert stats.count == expect.count
    np.testing.assert_allclose(
        [stats.mean, stats.std], [expect.mean, expect.std], rtol=1e-12, atol=1e-12
    )


@SETTINGS
@given(index_arrays())
def test_index_symbol_round_trip(arrays):
    variant, a, _ = arrays
    sym = masi_fast.qtc_symbols(a, variant)
    np.testing.assert_array_equal(sym, ref.qtc_symbols(a, variant))
    np.testing.assert_array_equal(masi_fast.qtc_index(sym), a)
    np.testing.assert_array_equal(masi_fast.qtc_index(sym.astype(np.int64)), ref.qtc_index(sym))


@settings(max_examples=25, deadline=None)
@given(scenes(max_t=30, max_n=7), VARIANTS, DEFINITIONS, thresholds)
def test_long_scenes_match_reference(tracks, variant, definition, threshold):
    # Longer scenes take the step-parallel path of the kernel (each unordered pair computed
    # once and mirrored); short ones the row-parallel path. Both must equal the reference.
    kw = {"definition": definition, "threshold": threshold}
    want = ref.encode_qtc(tracks, variant, **kw)
    np.testing.assert_array_equal(masi_fast.encode_qtc(tracks, variant, **kw), want)
    np.testing.assert_array_equal(
        masi_fast.encode_qtc_indices(tracks, variant, **kw), ref.qtc_index(want)
    )


def test_fast_paths_equal_exact_pair_path_on_large_scenes():
    # The all-pairs kernel takes shortcuts (squared distances, signs of numerators, a cosine
    # test for q6) and sends near-ties to the exact scalar path; ``pairs=`` always takes the
    # exact path. Compare them on many states, with many exact and near ties.
    rng = np.random.default_rng(7)
    n = 12
    pairs = np.array([(k, l) for k in range(n) for l in range(n)])
    for scale in (1e-9, 1.0, 1e9):
        walk = np.cumsum(rng.normal(size=(300, n, 2)), axis=0)
        grid = rng.integers(-3, 4, size=(300, n, 2)).astype(float)
        near = grid + rng.normal(scale=1e-13, size=grid.shape) * (rng.random(grid.shape) < 0.3)
        for tracks in (walk * scale, grid * scale, near * scale):
            tracks[rng.random((300, n)) < 0.05] = np.nan
            for variant in ("b", "c1", "c2"):
                for definition in ("paper", "qsrlib"):
                    full = masi_fast.encode_qtc(tracks, variant, definition=definition)
                    one = masi_fast.encode_qtc(tracks, variant, definition=definition, pairs=pairs)
                    np.testing.assert_array_equal(full.reshape(one.shape), one)
    # And the exact path itself against the reference on a slice of the near-tie scene.
    small = near[:40, :5]
    for variant in ("c1", "c2"):
        np.testing.assert_array_equal(
            masi_fast.encode_qtc(small, variant, pairs=pairs[pairs.max(1) < 5]),
            ref.encode_qtc(small, variant, pairs=pairs[pairs.max(1) < 5]),
        )
