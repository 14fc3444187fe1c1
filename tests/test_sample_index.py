"""SampleIndex: the scene and its samples checked once, window batches that check only their
rows, kernel errors mapped to the right Python exception, and no private imports from the
torch layer."""

from __future__ import annotations

import ast
import pickle
from pathlib import Path

import numpy as np
import pytest

import masi_fast
from masi_fast import _masi_fast as rs
from masi_fast.reference import cluster as ref

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def scene():
    rng = np.random.default_rng(4)
    tracks = np.cumsum(rng.normal(0, 0.3, (30, 8, 2)), axis=0) + rng.uniform(0, 3, (8, 2))
    tracks[rng.random((30, 8)) < 0.1] = np.nan
    return tracks, masi_fast.build_samples(tracks, 2.0, 4, 3, stride=2)


def test_index_answers_like_the_reference(scene):
    tracks, s = scene
    index = masi_fast.SampleIndex(tracks, s)
    assert isinstance(index, rs.SampleIndex) and len(index) == len(s) > 20
    assert (index.history, index.future, index.radius, index.n_members) == (4, 3, 2.0, s.n_members)
    assert index.tracks is tracks  # C-contiguous float64: kept by reference
    rows = np.array([5, 0, 5, len(s) - 1])
    np.testing.assert_array_equal(index.coord_windows(rows), ref.coord_windows(tracks, s)[rows])
    opts = {"definition": "qsrlib", "threshold": 0.1, "angle_threshold": 0.2}
    np.testing.assert_array_equal(
        index.qtc_windows("c2", rows=rows, **opts), ref.qtc_windows(tracks, s, "c2", **opts)[rows]
    )
    np.testing.assert_array_equal(index.qtc_windows(), masi_fast.qtc_windows(tracks, s))
    assert index.coord_windows([]).shape == (0, 7, 1 + s.n_members, 2)


def test_the_scene_is_checked_once_the_rows_every_call(scene):
    tracks, s = scene
    with pytest.raises(ValueError, match="finite coordinates or NaN"):
        masi_fast.SampleIndex(np.where(np.isnan(tracks), np.inf, tracks), s)
    bad = masi_fast.Samples(s.ego, s.start, s.members.copy(), 2.0, 4, 3, 2, "history")
    bad.members[-1, 0] = 8  # N = 8: not an agent column, in the last sample only
    with pytest.raises(ValueError, match=rf"samples.members\[{len(s) - 1}\] holds 8"):
        masi_fast.SampleIndex(tracks, bad)
    scene_copy = tracks.copy()
    index = masi_fast.SampleIndex(scene_copy, s)
    scene_copy[0, 0] = np.inf  # after the check: not scanned again, no error
    index.coord_windows([1])
    with pytest.raises(ValueError, match="rows holds"):
        index.coord_windows([len(s)])
    with pytest.raises(ValueError, match="rows"):
        index.qtc_windows(rows=[-1])
    # Arrays changed after the check are re-checked row by row: an error, never a bad read.
    index.members[3, 0] = 99
    with pytest.raises(ValueError, match=r"samples.members\[3\] holds 99"):
        index.qtc_windows(rows=[3])
    index.coord_windows([2])  # the other rows still work


def test_kernel_shape_errors_are_value_errors_not_memory_errors(scene):
    tracks, s = scene
    ego = np.ascontiguousarray(s.ego)
    with pytest.raises(ValueError, match="samples are inconsistent"):
        rs.SampleIndex(tracks, ego, ego[:-1].copy(), s.members, 4, 3, 2.0)
    with pytest.raises(ValueError, match="C-contiguous"):
        rs.SampleIndex(np.asfortranarray(tracks), ego, s.start, s.members, 4, 3, 2.0)
    with pytest.raises(ValueError, match="overflows"):
        rs.SampleIndex(tracks, ego, s.start, s.members, 2**63, 2**63, 2.0)
    # A size error is a MemoryError (and only a size error is).
    with pytest.raises(MemoryError, match="build_samples"):
        masi_fast.build_samples(tracks, 2.0, 2, 2, max_members=2**62)


def test_index_pickles(scene):
    tracks, s = scene
    index = masi_fast.SampleIndex(tracks, s)
    again = pickle.loads(pickle.dumps(index))
    assert type(again) is masi_fast.SampleIndex and len(again) == len(index)
    np.testing.assert_array_equal(again.qtc_windows("c2"), index.qtc_windows("c2"))


def test_bad_arguments(scene):
    tracks, s = scene
    with pytest.raises(TypeError, match="Samples"):
        masi_fast.SampleIndex(tracks, s.members)
    with pytest.raises(ValueError, match=r"shape \(T, N, 2\)"):
        masi_fast.SampleIndex(tracks[..., 0], s)
    index = masi_fast.SampleIndex(tracks, s)
    with pytest.raises(ValueError, match="variant"):
        index.qtc_windows("c3")
    with pytest.raises(TypeError, match="rows"):
        index.coord_windows(np.array([0.5]))


def test_the_torch_layer_imports_no_private_masi_fast_module():
    for path in (ROOT / "python" / "masi_model").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("masi_fast"):
                # masi_fast or one of its public modules (arguments, atomic, loaders, ...)
                parts = node.module.split(".")
                assert not any(q.startswith("_") for q in parts), (path, node.module)
                assert not any(a.name.startswith("_") for a in node.names), path
            elif isinstance(node, ast.Import):
                assert all(
                    a.name.split(".")[0] != "masi_fast" or a.name == "masi_fast" for a in node.names
                ), path
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                if node.value.id == "masi_fast":
                    assert not node.attr.startswith("_"), (path, node.attr)
