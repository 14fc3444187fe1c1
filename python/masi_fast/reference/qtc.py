"""Pure-Python QTC: encoding, dictionaries and the conceptual distance, from the definitions.

This is the oracle of the property tests, written for reading, not speed: one scalar loop over
steps and pairs, one line per symbol of the definitions in the README ("QTC definitions").

Floating point: every norm is ``math.sqrt(x * x + y * y)`` and every angle ``math.atan2``, with
the operations in the same order as the Rust kernels (``rust/src/qtc.rs``). ``math.sqrt`` is
correctly rounded (IEEE 754) and ``math.atan2`` calls the same C libm as Rust's ``f64::atan2``,
so the two implementations agree bit for bit. That matters because a symbol flips at an exact
tie (``a - b > threshold``): numpy's SIMD ufuncs (``np.hypot``, ``np.arctan2``) and
``math.hypot`` are not the plain libm formulas and can differ by one ulp, which would turn
legitimate ties (symmetric motion, displacements equal to the threshold) into spurious test
failures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

IMPOSSIBLE = 10
SYMBOLS = {"b": 2, "c1": 4, "c2": 6}
DEFINITIONS = ("paper", "qsrlib")

Point = tuple[float, float]


def _norm(x: float, y: float) -> float:
    return math.sqrt(x * x + y * y)


def _sign(value: float, threshold: float) -> int:
    """+1 above ``threshold``, -1 below ``-threshold``, 0 within (and for NaN)."""
    if value > threshold:
        return 1
    if value < -threshold:
        return -1
    return 0


def _towards(k0: Point, k1: Point, l0: Point, l1: Point, definition: str, eps: float) -> int:
    """q1 of k against l: -1 towards, +1 away (q2 is the call with k and l swapped)."""
    if definition == "paper":
        # -1 if d(k0, l1) - d(k1, l1) > eps, +1 if d(k1, l1) - d(k0, l1) > eps.
        before = _norm(l1[0] - k0[0], l1[1] - k0[1])
        after = _norm(l1[0] - k1[0], l1[1] - k1[1])
        return _sign(after - before, eps)
    # QSRlib: sign of -(v_k . u), u the unit vector k0 -> l0, 0 when |v_k . u| <= eps.
    dx, dy = l0[0] - k0[0], l0[1] - k0[1]
    d = _norm(dx, dy)
    if d == 0.0:
        return 0
    vx, vy = k1[0] - k0[0], k1[1] - k0[1]
    along = (vx * dx + vy * dy) / d
    return _sign(-along, eps)


def _side(k0: Point, k1: Point, l0: Point, eps: float) -> int:
    """q3 of k: +1 right of the directed line k0 -> l0, -1 left, 0 within eps or k0 == l0."""
    dx, dy = l0[0] - k0[0], l0[1] - k0[1]
    d = _norm(dx, dy)
    if d == 0.0:
        return 0
    vx, vy = k1[0] - k0[0], k1[1] - k0[1]
    # cross(v_k, l0 - k0) / |l0 - k0|: positive when v_k points to the right of the line.
    return _sign((vx * dy - vy * dx) / d, eps)


def _angle(k0: Point, k1: Point, l0: Point) -> float:
    """Angle in [0, pi] between v_k and l0 - k0."""
    dx, dy = l0[0] - k0[0], l0[1] - k0[1]
    vx, vy = k1[0] - k0[0], k1[1] - k0[1]
    return math.atan2(abs(vx * dy - vy * dx), vx * dx + vy * dy)


def pair_state(
    k0: Point,
    k1: Point,
    l0: Point,
    l1: Point,
    variant: str = "c1",
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
) -> tuple[int, ...]:
    """QTC state (q1, ..., qm) of the motion k0 -> k1 against l0 -> l1."""
    m = SYMBOLS[variant]
    if any(math.isnan(c) for c in (*k0, *k1, *l0, *l1)):
        return (IMPOSSIBLE,) * m
    q1 = _towards(k0, k1, l0, l1, definition, threshold)
    q2 = _towards(l0, l1, k0, k1, definition, threshold)
    q3 = _side(k0, k1, l0, threshold)
    q4 = _side(l0, l1, k0, threshold)
    speed_k = _norm(k1[0] - k0[0], k1[1] - k0[1])
    speed_l = _norm(l1[0] - l0[0], l1[1] - l0[1])
    q5 = _sign(speed_k - speed_l, threshold)
    if k0 == l0 or speed_k <= threshold or speed_l <= threshold:
        q6 = 0
    else:
        q6 = _sign(_angle(k0, k1, l0) - _angle(l0, l1, k0), angle_threshold)
    return (q1, q2, q3, q4, q5, q6)[:m]


def encode_qtc(
    tracks: Any,
    variant: str = "c1",
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    pairs: Any = None,
) -> np.ndarray:
    """Reference of :func:`masi_fast.encode_qtc`: int8 (T, N, N, m), or (T, P, m) with pairs."""
    arr = np.asarray(tracks, dtype=np.float64)
    t_len, n = arr.shape[0], arr.shape[1]
    m = SYMBOLS[variant]
    pair_list = (
        [(k, l) for k in range(n) for l in range(n)]
        if pairs is None
        else [(int(k), int(l)) for k, l in np.asarray(pairs).reshape(-1, 2)]
    )
    out = np.full((t_len, len(pair_list), m), IMPOSSIBLE, dtype=np.int8)
    pts = arr.tolist()  # Python floats: the loop below is scalar math only
    for t in range(1, t_len):
        for i, (k, l) in enumerate(pair_list):
            if k == l:
                continue
            out[t, i] = pair_state(
                tuple(pts[t - 1][k]),
                tuple(pts[t][k]),
                tuple(pts[t - 1][l]),
                tuple(pts[t][l]),
                variant,
                definition,
                float(threshold),
                float(angle_threshold),
            )
    if pairs is None:
        return out.reshape(t_len, n, n, m)
    return out


def encode_qtc_indices(
    tracks: Any,
    variant: str = "c1",
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    pairs: Any = None,
) -> np.ndarray:
    """Reference of :func:`masi_fast.encode_qtc_indices`: the indices of :func:`encode_qtc`."""
    symbols = encode_qtc(
        tracks,
        variant,
        definition=definition,
        threshold=threshold,
        angle_threshold=angle_threshold,
        pairs=pairs,
    )
    return qtc_index(symbols)


def qtc_index(symbols: Any) -> np.ndarray:
    """Index sum_i (q_i + 1) * 3**(m - i) over the last axis; all-IMPOSSIBLE -> 3**m."""
    arr = np.asarray(symbols, dtype=np.int64)
    m = arr.shape[-1]
    flat = arr.reshape(-1, m)
    out = np.empty(flat.shape[0], dtype=np.int64)
    for row, state in enumerate(flat.tolist()):
        if all(q == IMPOSSIBLE for q in state):
            out[row] = 3**m
            continue
        if any(q not in (-1, 0, 1) for q in state):
            raise ValueError(f"invalid QTC state {state}")
        out[row] = sum((q + 1) * 3 ** (m - 1 - i) for i, q in enumerate(state))
    return out.reshape(arr.shape[:-1])


def qtc_symbols(indices: Any, variant: str) -> np.ndarray:
    """Inverse of :func:`qtc_index`: int8 of shape indices.shape + (m,)."""
    arr = np.asarray(indices, dtype=np.int64)
    m = SYMBOLS[variant]
    out = np.empty((arr.size, m), dtype=np.int8)
    for row, idx in enumerate(arr.ravel().tolist()):
        if idx == 3**m:
            out[row] = IMPOSSIBLE
            continue
        if not 0 <= idx < 3**m:
            raise ValueError(f"index {idx} outside the {variant} dictionary")
        digits = []
        for _ in range(m):
            digits.append(idx % 3 - 1)
            idx //= 3
        out[row] = digits[::-1]
    return out.reshape(*arr.shape, m)


def conceptual_distance(a: Any, b: Any, variant: str, *, masked: bool = False) -> np.ndarray:
    """sum_i |q_a,i - q_b,i| of the states of indices a (true) and b (predicted), int64.

    Impossible symbols count literally as 10; with ``masked`` an impossible true state gives 0.
    """
    sa = qtc_symbols(a, variant).astype(np.int64)
    sb = qtc_symbols(b, variant).astype(np.int64)
    d = np.abs(sa - sb).sum(axis=-1)
    if masked:
        d = np.where(np.asarray(a) == 3 ** SYMBOLS[variant], 0, d)
    return d.astype(np.int64)


@dataclass(frozen=True)
class DistanceStats:
    """Mean, population std and number of the distances averaged."""

    mean: float
    std: float
    count: int


def distance_stats(a: Any, b: Any, variant: str, *, masked: bool = False) -> DistanceStats:
    """Mean and std of d_QTC over all positions; ``masked`` drops impossible true states."""
    d = conceptual_distance(a, b, variant).ravel().tolist()
    keep = np.asarray(a).ravel().tolist()
    if masked:
        d = [x for x, idx in zip(d, keep, strict=True) if idx != 3 ** SYMBOLS[variant]]
    if not d:
        return DistanceStats(float("nan"), float("nan"), 0)
    mean = math.fsum(d) / len(d)
    var = math.fsum((x - mean) ** 2 for x in d) / len(d)
    return DistanceStats(mean, math.sqrt(var), len(d))
