"""Benchmark of the state chains: every ordered pair of a T = 2000, N = 200 scene.

Run (after ``maturin develop --release``)::

    python benches/bench_chains.py                  # T = 2000, N = 200
    python benches/bench_chains.py --t 500 --n 50   # a quicker look

The scene: people walking with smoothly turning headings (2.5 fps, about 1.3 m/s) in a 40 m
square, each present for a random stretch of the 2000 steps, plus static key objects. For the
QSRlib defaults (validate and collapse) and the other three option combinations it prints, in
one run on the same per-step states:

* masi: ``qtc_chains`` on the (T, N, N) indices of ``encode_qtc_indices`` (and, for context,
  the time of that encoding);
* a QSRlib-style per-pair Python implementation (``qsrlib_style_chain`` below, written from the
  rule: numpy collapse of a pair's (T, m) symbol array, then a loop over its transitions that
  builds each intermediate state with numpy), timed on a random sample of pairs and scaled to
  all of them; its chains are checked equal to masi's on the sample;
* the ratio of the two.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

import masi_fast

IMPOSSIBLE = masi_fast.IMPOSSIBLE


def make_tracks(t_len: int, n: int, seed: int = 0) -> np.ndarray:
    """Walkers with smoothly turning headings, present for part of the time; 10% static objects."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0, 2 * np.pi, size=n) + np.cumsum(
        rng.normal(0, 0.08, size=(t_len, n)), axis=0
    )
    speed = rng.uniform(0.3, 0.7, size=n)  # metres per step at 2.5 fps
    steps = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    tracks = rng.uniform(0, 40, size=(1, n, 2)) + np.cumsum(steps, axis=0)
    static = rng.random(n) < 0.1
    tracks[:, static] = tracks[0, static]
    for i in np.flatnonzero(~static):
        start = rng.integers(0, t_len // 2)
        stop = rng.integers(start + t_len // 4, t_len + 1)
        tracks[:start, i] = np.nan
        tracks[stop:, i] = np.nan
    return tracks


def qsrlib_style_chain(q: np.ndarray, validate: bool, collapse: bool) -> np.ndarray:
    """One pair's chain from its (T, m) per-step symbols, the QSRlib way (numpy per pair and
    per transition), with masi's treatment of gaps: leading/trailing impossible steps dropped,
    transitions into or out of impossible never validated."""
    real = np.flatnonzero(q[:, 0] != IMPOSSIBLE)
    if real.size == 0:
        return q[:0]
    q = q[real[0] : real[-1] + 1].astype(np.float64)
    if collapse:
        q = q[np.concatenate(([True], np.any(q[1:] != q[:-1], axis=1)))]
    if not validate or len(q) < 2:
        return q
    m = q.shape[1]
    out = [q[0]]
    for i in range(1, len(q)):
        prev, cur = q[i - 1], q[i]
        if prev[0] != IMPOSSIBLE and cur[0] != IMPOSSIBLE:
            ins = cur.copy()
            ins[np.abs(prev - ins) > 1] = 0
            for j1 in range(m - 1):
                for j2 in range(j1 + 1, m):
                    a, b = prev[[j1, j2]], ins[[j1, j2]]
                    if np.abs(a).sum() == 1 and np.abs(b).sum() == 1 and np.any(a != b):
                        ins[[j1, j2]] = 0
            if not np.array_equal(ins, cur):
                out.append(ins)
        out.append(cur)
    return np.array(out)


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def best_of(fn, repeat: int) -> tuple[float, float]:
    """Best wall time and the CPU time (all threads) of that run."""
    best = (float("inf"), 0.0)
    for _ in range(repeat):
        start, cpu = time.perf_counter(), cpu_seconds()
        fn()
        best = min(best, (time.perf_counter() - start, cpu_seconds() - cpu))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--t", type=int, default=2000, help="steps (default 2000)")
    parser.add_argument("--n", type=int, default=200, help="agents (default 200)")
    parser.add_argument("--variant", default="c1", choices=("b", "c1", "c2"))
    parser.add_argument("--sample", type=int, default=300, help="pairs timed in Python")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    tracks = make_tracks(args.t, args.n)
    variant = args.variant
    pairs = args.n * args.n
    print(
        f"T = {args.t}, N = {args.n} ({pairs} ordered pairs), {variant}, qsrlib definition; "
        f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    )
    t_enc, cpu_enc = best_of(
        lambda: masi_fast.encode_qtc_indices(tracks, variant, definition="qsrlib"), args.repeat
    )
    idx = masi_fast.encode_qtc_indices(tracks, variant, definition="qsrlib")
    real = int((idx != masi_fast.impossible_index(variant)).sum())
    print(
        f"encode_qtc_indices: {t_enc * 1e3:.0f} ms (CPU {cpu_enc * 1e3:.0f} ms; "
        f"{real / 1e6:.1f} M real pair-steps)"
    )

    rng = np.random.default_rng(1)
    live = np.flatnonzero((idx != masi_fast.impossible_index(variant)).any(axis=0).ravel())
    sample = rng.choice(live, size=min(args.sample, live.size), replace=False)
    cols = idx.reshape(args.t, -1)[:, sample]
    symbols = masi_fast.qtc_symbols(cols, variant)  # (T, S, m)
    print(
        f"{'validate':>8} {'collapse':>8} {'states':>10} {'masi':>8} {'(CPU)':>8} "
        f"{'python':>9} {'ratio':>7}"
    )
    for validate, collapse in [(True, True), (True, False), (False, True), (False, False)]:
        kw = {"validate": validate, "collapse": collapse}
        t_masi, cpu_masi = best_of(
            lambda kw=kw: masi_fast.qtc_chains(idx, variant, **kw), args.repeat
        )
        chains = masi_fast.qtc_chains(idx, variant, **kw)
        start = time.perf_counter()
        py = [qsrlib_style_chain(symbols[:, j], validate, collapse) for j in range(len(sample))]
        t_py = (time.perf_counter() - start) * pairs / len(sample)
        for j, p in enumerate(sample.tolist()):
            want = masi_fast.qtc_symbols(chains.states[chains.span(*divmod(p, args.n))], variant)
            assert np.array_equal(py[j], want), f"pair {p} differs"
        print(
            f"{validate!s:>8} {collapse!s:>8} {len(chains.states):>10} "
            f"{t_masi * 1e3:>6.0f}ms {cpu_masi * 1e3:>6.0f}ms {t_py:>8.1f}s {t_py / t_masi:>6.0f}x"
        )
    print(
        f"python timed on {len(sample)} pairs and scaled to {pairs}; masi: best of "
        f"{args.repeat} (CPU: all threads), chains from the per-step indices (the encoding "
        "above not included); ratio of wall times"
    )


if __name__ == "__main__":
    main()
