"""Benchmark of radial clusters and training samples (masi_fast.build_samples & co.).

Run from the repository root after ``maturin develop --release``::

    python benches/bench_samples.py              # all cases (a few minutes on 2 cores)
    python benches/bench_samples.py --quick      # smaller crowd, fewer N values
    python benches/bench_samples.py --case cafe  # one case: cafe | scaling | crowd | dataset

Cases (each runs in a fresh subprocess so that its peak resident memory is its own):

* ``cafe``: a JRDB-cafe-size synthetic scene (1,700 steps at 15 Hz, 60 people, T_h = 10,
  T_f = 72, R = 1.2 m and 3.7 m): time of build_samples, of the QTC_C1 and QTC_C2 labels of
  every sample, and the speed-up over the O(N^2) pure-Python reference measured in the same run:
  build_samples on the whole scene, build + QTC_C1 on the first ``--ref-steps`` steps (the
  reference's QTC loops are too slow for the whole scene).
* ``scaling``: build_samples + QTC_C1 labels vs N (50, 100, 200, 500) at constant density
  (1,700 steps, stride 5).
* ``crowd``: a 10,000 x 500 crowd: build_samples, then the QTC_C1 labels of every sample in
  chunks of 20,000 (as a DataLoader would), with peak memory; speed-up over the reference on the
  first ``--crowd-ref-steps`` steps.
* ``dataset``: iterate a ClusterDataset ("ts" and "qtc4") over the whole cafe scene with
  batch 256 (plain DataLoader, and with a BatchSampler + ``batch_size=None``) and report peak
  resident memory (target: < 1 GB).

Timings are wall-clock medians of ``--repeat`` runs; ratios are reference / Rust.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover - optional

    def tqdm(x, **_):
        return x


ROOT = Path(__file__).resolve().parents[1]
FPS = 15.0


def crowd(n_steps: int, n: int, *, density: float = 0.3, seed: int = 0) -> np.ndarray:
    """Synthetic scene: n agents walking (about 1.2 m/s, smooth heading changes) in a square of
    n / density square metres, each present for one random interval (enter / leave); 10% of
    them stand still (seated guests)."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / density)
    dt = 1.0 / FPS
    heading = rng.uniform(0, 2 * np.pi, n) + np.cumsum(rng.normal(0, 0.05, (n_steps, n)), axis=0)
    speed = rng.uniform(0.8, 1.6, n)
    speed[rng.random(n) < 0.1] = 0.0
    step = np.stack([np.cos(heading), np.sin(heading)], axis=-1) * (speed[:, None] * dt)
    pos = rng.uniform(0, side, (n, 2)) + np.cumsum(step, axis=0)
    pos = np.abs(np.mod(pos, 2 * side) - side)  # reflect into the square
    length = rng.integers(n_steps // 4, n_steps + 1, n)
    first = rng.integers(0, n_steps - length + 1)
    t = np.arange(n_steps)[:, None]
    pos[(t < first) | (t >= first + length)] = np.nan
    return pos


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def case_cafe(args) -> dict:
    import masi_fast as mf
    from masi_fast.reference import cluster as ref

    tracks = crowd(1700, 60, seed=1)
    out = {}
    for radius in (1.2, 3.7):
        t_build, s = timed(lambda r=radius: mf.build_samples(tracks, r, 10, 72), args.repeat)
        t_q1, _ = timed(lambda s=s: mf.qtc_windows(tracks, s, "c1"), args.repeat)
        t_q2, _ = timed(lambda s=s: mf.qtc_windows(tracks, s, "c2"), args.repeat)
        sub = tracks[: args.ref_steps]

        def rust_sub(r=radius, sub=sub):
            ss = mf.build_samples(sub, r, 10, 72)
            return mf.qtc_windows(sub, ss, "c1")

        def ref_sub(r=radius, sub=sub):
            ss = ref.build_samples(sub, r, 10, 72)
            return ref.qtc_windows(sub, ss, "c1")

        t_rs, q_rs = timed(rust_sub, args.repeat)
        t_ref, q_ref = timed(ref_sub, 1)
        assert np.array_equal(q_rs, q_ref), "Rust and reference disagree"
        t_ref_build, s_ref = timed(lambda r=radius: ref.build_samples(tracks, r, 10, 72), 1)
        assert np.array_equal(s_ref.members, s.members), "Rust and reference disagree"
        out[f"R={radius}"] = {
            "samples": len(s),
            "n_star": s.n_members,
            "build_s": t_build,
            "qtc_c1_s": t_q1,
            "qtc_c2_s": t_q2,
            "build_plus_c1_s": t_build + t_q1,
            "ref_build_whole_scene_s": t_ref_build,
            "build_speedup_vs_reference": t_ref_build / t_build,
            f"ref_build+c1_first{args.ref_steps}_s": t_ref,
            f"rust_build+c1_first{args.ref_steps}_s": t_rs,
            "speedup_vs_reference": t_ref / t_rs,
        }
    out["peak_rss_mb"] = peak_mb()
    return out


def case_scaling(args) -> dict:
    import masi_fast as mf

    out = {}
    for n in tqdm(args.ns, desc="N"):
        tracks = crowd(args.scaling_steps, n, seed=2)
        t_build, s = timed(lambda t=tracks: mf.build_samples(t, 1.2, 10, 72, stride=5), args.repeat)
        t_q, _ = timed(lambda t=tracks, s=s: mf.qtc_windows(t, s, "c1"), args.repeat)
        out[f"N={n}"] = {
            "steps": args.scaling_steps,
            "samples": len(s),
            "n_star": s.n_members,
            "build_s": t_build,
            "qtc_c1_s": t_q,
            "us_per_sample_total": 1e6 * (t_build + t_q) / max(1, len(s)),
        }
    return out


def case_crowd(args) -> dict:
    import masi_fast as mf
    from masi_fast.reference import cluster as ref

    tracks = crowd(args.crowd_steps, args.crowd_n, seed=3)
    t0 = time.perf_counter()
    s = mf.build_samples(tracks, 1.2, 10, 72, stride=args.crowd_stride)
    t_build = time.perf_counter() - t0
    chunk = 20_000
    t_q, impossible, labels = 0.0, 0, 0
    for lo in tqdm(range(0, len(s), chunk), desc="qtc chunks"):
        rows = np.arange(lo, min(lo + chunk, len(s)))
        t0 = time.perf_counter()
        q = mf.qtc_windows(tracks, s, "c1", rows=rows)
        t_q += time.perf_counter() - t0
        if lo % (10 * chunk) == 0:  # impossible share on every 10th chunk
            impossible += int((q == 81).sum())
            labels += q.size
    # Speed-up over the reference on the first ref steps (the reference is O(T N^2) Python).
    sub = tracks[: args.crowd_ref_steps]
    t0 = time.perf_counter()
    s_sub = mf.build_samples(sub, 1.2, 10, 72, stride=args.crowd_stride)
    q_sub = mf.qtc_windows(sub, s_sub, "c1")
    t_rs = time.perf_counter() - t0
    t0 = time.perf_counter()
    s_ref = ref.build_samples(sub, 1.2, 10, 72, stride=args.crowd_stride)
    q_ref = ref.qtc_windows(sub, s_ref, "c1")
    t_ref = time.perf_counter() - t0
    assert np.array_equal(q_sub, q_ref), "Rust and reference disagree"
    return {
        "steps": args.crowd_steps,
        "agents": args.crowd_n,
        "stride": args.crowd_stride,
        "samples": len(s),
        "n_star": s.n_members,
        "build_s": t_build,
        "qtc_c1_all_samples_s": t_q,
        "ns_per_label": 1e9 * t_q / max(1, len(s) * s.window * s.n_members),
        "impossible_fraction": impossible / max(1, labels),
        f"ref_build+c1_first{args.crowd_ref_steps}_s": t_ref,
        f"rust_build+c1_first{args.crowd_ref_steps}_s": t_rs,
        "ref_samples": len(s_ref),
        "speedup_vs_reference": t_ref / t_rs,
        "peak_rss_mb": peak_mb(),
    }


def case_dataset(args) -> dict:
    import torch

    import masi_fast as mf
    from masi_model.windows.dataset import ClusterDataset

    tracks = crowd(1700, 60, seed=1)
    s = mf.build_samples(tracks, 1.2, 10, 72, max_members=16)
    out = {"samples": len(s), "n_star": s.n_members, "rss_before_mb": peak_mb()}
    for framework in ("ts", "qtc4"):
        ds = ClusterDataset(tracks, s, framework)
        loader = torch.utils.data.DataLoader(ds, batch_size=256, shuffle=True)
        t0 = time.perf_counter()
        n = 0
        for batch in tqdm(loader, desc=framework):
            n += batch["x"].shape[0]
        out[f"{framework}_epoch_s"] = time.perf_counter() - t0
        out[f"{framework}_items"] = n
        sampler = torch.utils.data.BatchSampler(
            torch.utils.data.RandomSampler(ds), batch_size=256, drop_last=False
        )
        fast = torch.utils.data.DataLoader(ds, sampler=sampler, batch_size=None)
        t0 = time.perf_counter()
        for batch in tqdm(fast, desc=f"{framework} batched"):
            n += batch["x"].shape[0]
        out[f"{framework}_epoch_batched_sampler_s"] = time.perf_counter() - t0
    out["peak_rss_mb"] = peak_mb()
    full = len(s) * s.window * (1 + s.n_members) * 2 * 4 / 2**20
    out["materialised_ts_float32_mb"] = full
    return out


CASES = {"cafe": case_cafe, "scaling": case_scaling, "crowd": case_crowd, "dataset": case_dataset}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--case", choices=sorted(CASES), action="append")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--ref-steps", type=int, default=400)
    p.add_argument("--ns", type=int, nargs="+", default=[50, 100, 200, 500])
    p.add_argument("--scaling-steps", type=int, default=1700)
    p.add_argument("--crowd-steps", type=int, default=10_000)
    p.add_argument("--crowd-n", type=int, default=500)
    p.add_argument("--crowd-stride", type=int, default=1)
    p.add_argument("--crowd-ref-steps", type=int, default=200)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.quick:
        args.crowd_steps, args.crowd_n, args.repeat = 2000, 200, 1
        args.ns = [50, 100, 200]
    cases = args.case or list(CASES)
    if args.child:
        print(json.dumps(CASES[cases[0]](args)))
        return
    passthrough = [a for a in sys.argv[1:] if a not in ("--case",) and a not in CASES]
    for name in cases:
        cmd = [sys.executable, __file__, "--child", "--case", name, *passthrough]
        res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
        if res.returncode != 0:
            print(f"== {name}: FAILED\n{res.stderr}")
            continue
        print(f"== {name}")
        print(json.dumps(json.loads(res.stdout.strip().splitlines()[-1]), indent=2))


if __name__ == "__main__":
    main()
