"""Frame-transform throughput on a JRDB-size scene (1,700 frames x 60 people).

Run by hand:  python benches/bench_transform.py [--frames 1700] [--agents 60] [--repeat 50]

Prints the best-of-N time of masi_fast.to_world / to_local, of a vectorised numpy version and of
the pure-Python reference (once), all measured in the same run, and their ratios.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import masi_fast
from masi_fast.reference import transform as ref


def numpy_to_world(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x, y = points[..., 0], points[..., 1]
    return np.stack([c * x - s * y + poses[:, :1], s * x + c * y + poses[:, 1:2]], axis=-1)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1700)
    ap.add_argument("--agents", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=50)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    pts = rng.normal(scale=5.0, size=(args.frames, args.agents, 2))
    pts[rng.random(pts.shape[:2]) < 0.3] = np.nan
    poses = np.column_stack(
        [rng.normal(size=(args.frames, 2)), rng.uniform(-np.pi, np.pi, args.frames)]
    )

    t_world = best(lambda: masi_fast.to_world(pts, poses), args.repeat)
    t_local = best(lambda: masi_fast.to_local(pts, poses), args.repeat)
    t_numpy = best(lambda: numpy_to_world(pts, poses), args.repeat)
    t0 = time.perf_counter()
    want = ref.to_world(pts, poses)
    t_ref = time.perf_counter() - t0
    err = np.nanmax(np.abs(masi_fast.to_world(pts, poses) - want))
    n = args.frames * args.agents
    print(f"scene {args.frames} frames x {args.agents} agents ({n} points), best of {args.repeat}")
    print(f"  masi_fast.to_world   {t_world * 1e3:8.3f} ms  ({n / t_world / 1e6:6.1f} M points/s)")
    print(f"  masi_fast.to_local   {t_local * 1e3:8.3f} ms")
    print(f"  numpy vectorised     {t_numpy * 1e3:8.3f} ms  -> rust {t_numpy / t_world:5.2f}x")
    print(f"  python reference     {t_ref * 1e3:8.1f} ms  -> rust {t_ref / t_world:5.0f}x")
    print(f"  max |rust - reference| = {err:.2e} m")


if __name__ == "__main__":
    main()
