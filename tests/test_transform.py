"""Frame transforms: Rust kernels against the reference, round trips and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import masi_fast
from masi_fast.reference import transform as ref

coord = st.floats(-1e3, 1e3, allow_nan=False, width=64)
maybe_nan = st.one_of(coord, st.just(float("nan")))
yaw = st.one_of(st.floats(-10.0, 10.0, allow_nan=False), st.just(float("nan")))


@st.composite
def scenes(draw):
    t = draw(st.integers(0, 6))
    n = draw(st.integers(0, 5))
    pts = draw(hnp.arrays(np.float64, (t, n, 2), elements=maybe_nan))
    # A point is absent as a whole: make x NaN wherever y is and vice versa.
    pts[np.isnan(pts).any(axis=2)] = np.nan
    if draw(st.booleans()) and t and n:  # coincident points and stationary agents
        pts[:, -1] = pts[0, 0]
    xy = draw(hnp.arrays(np.float64, (t, 2), elements=maybe_nan))
    yw = draw(hnp.arrays(np.float64, (t, 1), elements=yaw))
    return pts, np.concatenate([xy, yw], axis=1)


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_to_world_matches_reference(data):
    pts, poses = data
    got = masi_fast.to_world(pts, poses)
    np.testing.assert_allclose(got, ref.to_world(pts, poses), rtol=1e-12, atol=1e-9)
    assert np.array_equal(np.isnan(got), np.isnan(ref.to_world(pts, poses)))


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_to_local_matches_reference(data):
    pts, poses = data
    got = masi_fast.to_local(pts, poses)
    want = ref.to_local(pts, poses)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    assert np.array_equal(np.isnan(got), np.isnan(want))


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_round_trips(data):
    pts, poses = data
    before = pts.copy()
    back = masi_fast.to_local(masi_fast.to_world(pts, poses), poses)
    np.testing.assert_array_equal(pts, before)  # inputs untouched
    ok = ~np.isnan(poses).any(axis=1)
    np.testing.assert_allclose(back[ok], pts[ok], rtol=0, atol=1e-9)
    assert np.isnan(back[~ok]).all()
    again = masi_fast.to_world(masi_fast.to_local(pts, poses), poses)
    np.testing.assert_allclose(again[ok], pts[ok], rtol=0, atol=1e-9)


def test_known_pose():
    # Robot at (2, 1) facing +y (yaw 90 deg): 1 m ahead is (2, 2), 1 m to its left is (1, 1).
    pts = np.array([[[1.0, 0.0], [0.0, 1.0], [np.nan, np.nan]]])
    w = masi_fast.to_world(pts, [[2.0, 1.0, math.pi / 2]])
    np.testing.assert_allclose(w[0, :2], [[2.0, 2.0], [1.0, 1.0]], atol=1e-15)
    assert np.isnan(w[0, 2]).all()
    # Distances between points are preserved by an isometry.
    rng = np.random.default_rng(3)
    p = rng.normal(size=(4, 7, 2))
    poses = rng.normal(size=(4, 3))
    q = masi_fast.to_world(p, poses)
    d = lambda a: np.linalg.norm(a[:, :, None] - a[:, None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(d(q), d(p), atol=1e-12)


def test_accepts_float32_and_strided_views():
    rng = np.random.default_rng(0)
    big = rng.normal(size=(6, 8, 4))
    pts = big[::2, ::2, 1:3]  # non-contiguous view
    poses = rng.normal(size=(3, 3))
    np.testing.assert_allclose(
        masi_fast.to_world(pts, poses), ref.to_world(np.ascontiguousarray(pts), poses), atol=1e-12
    )
    f32 = masi_fast.to_world(pts.astype(np.float32), poses)
    assert f32.dtype == np.float64


@pytest.mark.parametrize(
    ("points", "poses", "exc", "match"),
    [
        (np.zeros((2, 3)), np.zeros((2, 3)), ValueError, r"points must have shape \(T, N, 2\)"),
        (np.zeros((2, 3, 3)), np.zeros((2, 3)), ValueError, r"points must have shape"),
        (np.zeros((2, 3, 2)), np.zeros((3, 3)), ValueError, r"poses must have one row per frame"),
        (np.zeros((2, 3, 2)), np.zeros((2, 2)), ValueError, r"poses must have shape \(T, 3\)"),
        (np.full((1, 1, 2), np.inf), np.zeros((1, 3)), ValueError, "points must hold finite"),
        (np.zeros((1, 1, 2)), [[0.0, np.inf, 0.0]], ValueError, "poses must hold finite"),
        (np.array([[["a", "b"]]]), np.zeros((1, 3)), TypeError, "points must be a real float"),
        (np.zeros((1, 1, 2)), np.array([["a", "b", "c"]]), TypeError, "poses must be a real"),
    ],
)
def test_bad_input(points, poses, exc, match):
    with pytest.raises(exc, match=match):
        masi_fast.to_world(points, poses)
    with pytest.raises(exc, match=match):
        masi_fast.to_local(points, poses)


quat_angle = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 1))
def test_yaw_matches_reference(x, y, z, w):
    q = np.array([x, y, z, w])
    nrm = np.linalg.norm(q)
    if nrm < 1e-3:
        return
    q = q / nrm
    got = masi_fast.yaw_from_quaternion(q)
    assert isinstance(got, float)
    assert got == pytest.approx(ref.yaw_from_quaternion(*q), abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(quat_angle)
def test_yaw_of_rotation_about_z(a):
    q = [0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]
    got = masi_fast.yaw_from_quaternion(q)
    # Same angle modulo 2*pi (a = +-pi are the same rotation).
    assert math.isclose(math.cos(got), math.cos(a), abs_tol=1e-12)
    assert math.isclose(math.sin(got), math.sin(a), abs_tol=1e-12)


def test_yaw_from_components():
    a = np.array([0.3, -2.0, 3.0])
    got = masi_fast.yaw_from_quaternion(0.0, 0.0, np.sin(a / 2), np.cos(a / 2))
    np.testing.assert_allclose(got, a, atol=1e-12)
    assert masi_fast.yaw_from_quaternion(0.0, 0.0, 0.0, 1.0) == 0.0
    with pytest.raises(TypeError, match="all of x, y, z, w"):
        masi_fast.yaw_from_quaternion(0.0, 0.0, 0.0)


def test_yaw_shapes_and_errors():
    qs = np.zeros((2, 3, 4))
    qs[..., 3] = 1.0
    qs[1, 2] = np.nan
    out = masi_fast.yaw_from_quaternion(qs)
    assert out.shape == (2, 3)
    assert np.isnan(out[1, 2]) and (out[~np.isnan(out)] == 0).all()
    assert masi_fast.yaw_from_quaternion(np.zeros((0, 4))).shape == (0,)
    with pytest.raises(ValueError, match=r"quaternions must have shape \(\.\.\., 4\)"):
        masi_fast.yaw_from_quaternion([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="unit quaternions.*row 0"):
        masi_fast.yaw_from_quaternion([0.0, 0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        masi_fast.yaw_from_quaternion([0.0, 0.0, np.inf, 1.0])
    with pytest.raises(TypeError, match="quaternions must be a real"):
        masi_fast.yaw_from_quaternion(["a", "b", "c", "d"])
