"""Benchmark of the QTC encoder: all ordered pairs of T = 2000 steps, N = 50 and N = 200 agents.

Run (after ``maturin develop --release``)::

    python benches/bench_qtc.py                 # N = 50 and 200, T = 2000
    python benches/bench_qtc.py --n 50 --t 500  # a quicker look

For each variant (c1, c2) and output (int8 symbols, uint16 indices) it prints, all measured in
the same run on the same input:

* throughput in pair-steps per second (T * N * N output cells, diagonal and t = 0 included);
* the speed-up against the pure-Python reference (timed on a small slice, scaled per pair-step);
* the speed-up against the best vectorised numpy version below (``numpy_qtc``), timed on the
  full problem in chunks of steps so its temporaries stay cache-sized;
* the ratio to the output-write bandwidth: the time of ``np.full`` of an array of the same size
  and dtype as the output (the least any encoder has to pay). 1.0 would be "as fast as memset".

The numpy version is also checked for agreement with masi (it uses ``np.arctan2``, whose SIMD
implementation may differ from libm by an ulp, so a handful of exact q6 ties could differ).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

import masi_fast
from masi_fast import reference as ref

IMPOSSIBLE = masi_fast.IMPOSSIBLE


def make_tracks(t_len: int, n: int, seed: int = 0) -> np.ndarray:
    """Random walks (1.3 m/s, 2.5 fps) in a 20 m square with a few NaN gaps."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 20, size=(1, n, 2))
    steps = rng.normal(0, 0.5, size=(t_len, n, 2))
    tracks = start + np.cumsum(steps, axis=0)
    gaps = rng.random((t_len, n)) < 0.02
    tracks[gaps] = np.nan
    return tracks


def _sign(value: np.ndarray, threshold: float) -> np.ndarray:
    return (value > threshold).astype(np.int8) - (value < -threshold).astype(np.int8)


def numpy_qtc(
    tracks: np.ndarray,
    variant: str = "c1",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    chunk: int | None = None,
) -> np.ndarray:
    """Vectorised numpy QTC (paper definition), broadcasting over (steps, k, l) in chunks."""
    t_len, n, _ = tracks.shape
    m = {"b": 2, "c1": 4, "c2": 6}[variant]
    out = np.full((t_len, n, n, m), IMPOSSIBLE, dtype=np.int8)
    if chunk is None:
        chunk = max(1, 200_000 // max(1, n * n))
    eye = np.eye(n, dtype=bool)
    for start in range(1, t_len, chunk):
        stop = min(t_len, start + chunk)
        p0 = tracks[start - 1 : stop - 1]  # (c, N, 2) at t-1
        p1 = tracks[start:stop]  # at t
        v = p1 - p0  # (c, N, 2)
        # Pairwise vectors: a[:, k, l] = x[:, l] - y[:, k].
        k0x, k0y = p0[:, :, None, 0], p0[:, :, None, 1]
        k1x, k1y = p1[:, :, None, 0], p1[:, :, None, 1]
        l0x, l0y = p0[:, None, :, 0], p0[:, None, :, 1]
        l1x, l1y = p1[:, None, :, 0], p1[:, None, :, 1]
        bx, by = l1x - k0x, l1y - k0y
        before_k = np.sqrt(bx * bx + by * by)
        ax, ay = l1x - k1x, l1y - k1y
        after_k = np.sqrt(ax * ax + ay * ay)
        bx, by = k1x - l0x, k1y - l0y
        before_l = np.sqrt(bx * bx + by * by)
        # d(l1, k1) == d(k1, l1) bit for bit (squares of negated differences).
        q = [_sign(after_k - before_k, threshold), _sign(after_k - before_l, threshold)]
        if m > 2:
            dx, dy = l0x - k0x, l0y - k0y
            dist = np.sqrt(dx * dx + dy * dy)
            vkx, vky = v[:, :, None, 0], v[:, :, None, 1]
            vlx, vly = v[:, None, :, 0], v[:, None, :, 1]
            cross_k = vkx * dy - vky * dx
            cross_l = vly * dx - vlx * dy  # v_l against -d
            with np.errstate(invalid="ignore", divide="ignore"):
                q3 = _sign(cross_k / dist, threshold)
                q4 = _sign(cross_l / dist, threshold)
            zero = dist == 0
            q3[zero] = 0
            q4[zero] = 0
            q += [q3, q4]
        if m > 4:
            speed = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
            sk, sl = speed[:, :, None], speed[:, None, :]
            q.append(_sign(sk - sl, threshold))
            theta_k = np.arctan2(np.abs(cross_k), vkx * dx + vky * dy)
            theta_l = np.arctan2(np.abs(cross_l), -(vlx * dx + vly * dy))
            q6 = _sign(theta_k - theta_l, angle_threshold)
            q6[(dx == 0) & (dy == 0) | (sk <= threshold) | (sl <= threshold)] = 0
            q.append(q6)
        block = np.stack(q, axis=-1)
        missing = np.isnan(p0).any(-1) | np.isnan(p1).any(-1)  # (c, N)
        bad = missing[:, :, None] | missing[:, None, :] | eye
        block[bad] = IMPOSSIBLE
        out[start:stop] = block
    return out


def best_of(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def bench(t_len: int, n: int, repeat: int) -> None:
    tracks = make_tracks(t_len, n)
    cells = t_len * n * n
    print(f"\nT = {t_len}, N = {n}: {cells:.3g} pair-steps per encoding")
    for variant in ("c1", "c2"):
        m = masi_fast.qtc.SYMBOLS[variant]
        # Pure-Python reference on a small slice, scaled per pair-step.
        small = tracks[:21, :10]
        t_ref = best_of(lambda s=small, v=variant: ref.encode_qtc(s, v), 1) / small[:, :, 0].size
        t_ref /= small.shape[1]
        t_np = best_of(lambda v=variant: numpy_qtc(tracks, v), 1)
        got = masi_fast.encode_qtc(tracks, variant)
        agree = float((numpy_qtc(tracks[:200], variant) == got[:200]).all(axis=-1).mean())
        del got
        for what, fn, dtype, size in (
            ("symbols", masi_fast.encode_qtc, np.int8, m),
            ("indices", masi_fast.encode_qtc_indices, np.uint16, 1),
        ):
            t_rs = best_of(lambda f=fn, v=variant: f(tracks, v), repeat)
            t_write = best_of(
                lambda d=dtype, s=size: np.full((t_len, n, n, s), IMPOSSIBLE, dtype=d), repeat
            )
            print(
                f"  {variant} {what:7s}: {t_rs * 1e3:8.1f} ms"
                f"  {cells / t_rs / 1e6:8.1f} M pair-steps/s"
                f"  | x{t_ref * cells / t_rs:8.0f} vs reference"
                f"  | x{t_np / t_rs:6.1f} vs numpy ({t_np * 1e3:.0f} ms)"
                f"  | {t_rs / t_write:5.2f} x write time ({t_write * 1e3:.1f} ms)"
            )
        print(f"  {variant} numpy agrees with masi on {agree:.4%} of states (first 200 steps)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--t", type=int, default=2000, help="steps")
    parser.add_argument("--n", type=int, nargs="+", default=[50, 200], help="agents")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = parser.parse_args()
    print(f"masi QTC benchmark: {os.cpu_count()} CPUs, numpy {np.__version__}")
    for n in args.n:
        bench(args.t, n, args.repeat)


if __name__ == "__main__":
    main()
