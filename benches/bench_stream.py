"""Online latency: one tracker frame in, every agent's predictions out (``Predictor.update``).

Run:  python benches/bench_stream.py                      (the demo's F^ts architecture)
      python benches/bench_stream.py --model runs/demo    (the demo's trained F^ts model)
      python benches/bench_stream.py --paced 0.02         (the cores idle 20 ms before each
                                                           frame, as a robot's between frames)
      python benches/bench_stream.py --kernel 300          (also the Rust kernel alone, 300
                                                           calls on each count's last batch)
      python benches/bench_stream.py --narrow avx2         (also every Rust row with the
                                                           kernel kept to AVX2)

A synthetic café stream at 15 Hz: ``--agents`` people (default 20, 60 and 150) in a 16 m x 10 m
room, bouncing off its walls, each missing from 2% of the frames (a tracker's dropouts). Every
frame goes to every predictor in the same loop, in a new random order each frame (``--order``),
so that they see the same machine load: F^ts at R = 3.7 m (the demo's: T_h = 5, T_f = 3.2 s =
48 steps, n* = 8, hidden 64, motion features, heading frame, velocity residual; random weights
without ``--model``: the network's cost does not depend on its weights) and constant velocity
with the same window, the yardstick, both predicting for every agent; and F^ts predicting for
one agent only (a robot's own cluster); each F^ts row by the Rust kernel and by torch
(``--qtc6``: F^QTC-6 both ways too). Each ``update`` is the whole online path: the frame's
checks, resampling, the clusters of the current step for every agent
(``masi_fast.frame_samples``), the batch (a ``ClusterDataset``), ``predict_batch``, the labels
and the summary. Printed per predictor: median, 90th and 99th percentile and the largest
latency, and the network's share; then the machine's load during the run: the load average and
how many of the cores other processes kept busy (from /proc/stat, minus this process)."""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np
import torch

import masi_fast.darnn
from masi_model.stream import Predictor


def _walkers(n: int, frames: int, fps: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(frames, n, 2) positions in a 16 m x 10 m room and a (frames, n) mask of seen."""
    rng = np.random.default_rng(seed)
    size = np.array([16.0, 10.0])
    pos = rng.uniform(0, 1, (n, 2)) * size
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(0.3, 1.3, n)
    out = np.empty((frames, n, 2))
    for f in range(frames):
        heading += rng.normal(0, 0.15, n)
        step = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1) / fps
        pos = pos + step
        for d in range(2):  # bounce off the walls
            low, high = pos[:, d] < 0, pos[:, d] > size[d]
            pos[low, d] *= -1
            pos[high, d] = 2 * size[d] - pos[high, d]
            heading[low | high] = np.pi - heading[low | high] if d == 0 else -heading[low | high]
        out[f] = pos
    return out, rng.random((frames, n)) >= 0.02


def _busy_jiffies() -> int | None:
    try:
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except OSError:  # not Linux
        return None
    return sum(fields) - fields[3] - fields[4]  # everything but idle and iowait


def _random_models(args: argparse.Namespace) -> dict[str, tuple[Any, dict[str, Any]]]:
    """F^ts and F^QTC-6 with the demo's architecture (masi's recommended training) and random
    weights (the network's cost does not depend on them), with their predictor settings."""
    from masi_model.model import DARNN

    fps, n_star = 15.0, 8
    future = int(round(args.horizon * fps))
    torch.manual_seed(0)
    common = {"radius": args.radius, "future": future, "n_members": n_star, "fps": fps}
    ts = DARNN(
        n_star + 1,
        5,
        future,
        hidden=64,
        residual="velocity",
        coord_features="motion",
        heading_frame=True,
        own_frame=True,  # masi's run default: strangers' tracks from their own windows
    )
    qtc6 = DARNN(
        n_star,
        10,
        future,
        n_classes=730,
        hidden=64,
        embedding_dim=16,
        output="factored",
        persistence_skip=True,
        velocity_skip=True,  # masi's run default: each frame also labels constant velocity
        decode="min_distance",
    )
    return {
        "ts": (ts, {"framework": "ts", "history": 5, **common}),
        "QTC-6": (qtc6, {"framework": "QTC-6", "history": 10, **common}),
    }


def _predictors(args: argparse.Namespace) -> list[Predictor]:
    """For every agent: F^ts by the Rust kernel and by torch, constant velocity, F^QTC-6 by
    both (with ``--qtc6``); for one agent (a robot's own cluster): F^ts by both and constant
    velocity."""
    one = {"egos": ["pedestrian:0"]}
    out = []
    if args.model:
        sel = {"radius": args.radius, "horizon_s": args.horizon}

        def make(fw: str, engine: str | None, **kw: Any) -> Predictor:
            return Predictor.load(args.model, framework=fw, engine=engine, **sel, **kw)
    else:
        models = _random_models(args)

        def make(fw: str, engine: str | None, **kw: Any) -> Predictor:
            if fw == "cv":
                s = models["ts"][1]
                return Predictor.constant_velocity(
                    fps=s["fps"],
                    radius=s["radius"],
                    history=s["history"],
                    horizon_s=args.horizon,
                    n_members=s["n_members"],
                    **kw,
                )
            model, settings = models[fw]
            return Predictor(model, engine=engine, **settings, **kw)

    for name, fw, engine, kw in (
        ("ts rust", "ts", "rust", {}),
        ("ts torch", "ts", "torch", {}),
        ("cv", "cv", None, {}),
        ("QTC-6 rust", "QTC-6", "rust", {}),
        ("QTC-6 torch", "QTC-6", "torch", {}),
        ("ts rust, 1 ego", "ts", "rust", one),
        ("ts torch, 1 ego", "ts", "torch", one),
        ("cv, 1 ego", "cv", None, one),
    ):
        if fw == "QTC-6" and not args.qtc6:
            continue
        levels = [None] + ([args.narrow] if engine == "rust" and args.narrow else [])
        for level in levels:
            p = make(fw, engine, **kw)
            p.name = name if level is None else name.replace("rust", f"rust {level}")
            p.isa = level or "avx512"  # the widest the CPU has unless --narrow
            out.append(p)
    return out


def _run(preds: list[Predictor], agents: int, args: argparse.Namespace) -> dict[str, Any]:
    """Every frame to every predictor, in a new random order each frame (``--order
    shuffle``: each predictor follows every other as often, so none runs after itself with
    its code and weights still in the caches more often than another), or forwards and
    backwards in turn (``alternate``: the last of the list and the first then run twice in
    a row at every turn, the others always after a neighbour)."""
    fps = preds[0].fps
    total = args.warmup + args.frames
    tracks, seen = _walkers(agents, total, fps, args.seed)
    ids = np.array([f"pedestrian:{i}" for i in range(agents)])
    lat = {p.name: [] for p in preds}
    net = {p.name: [] for p in preds}
    egos = []
    last: dict[str, Any] = {}
    for p in preds:
        p.reset()
    rng = np.random.default_rng(args.seed)
    for f in range(total):
        if args.order == "shuffle":
            order = [preds[i] for i in rng.permutation(len(preds))]
        else:
            order = preds if f % 2 == 0 else preds[::-1]
        for p in order:
            if args.paced:
                time.sleep(args.paced)  # the cores idle, as between a tracker's frames
            masi_fast.darnn.limit_instruction_set(p.isa)
            t0 = time.perf_counter()
            out = p.update(f / fps, ids[seen[f]], tracks[f, seen[f]])
            dt = time.perf_counter() - t0
            last[p.name] = out
            if f >= args.warmup:
                lat[p.name].append(dt)
                net[p.name].append(out.model_seconds)
                if p is preds[0]:
                    egos.append(len(out.egos))
    return {"lat": lat, "net": net, "egos": int(np.median(egos)) if egos else 0, "last": last}


def _kernel_alone(preds: list[Predictor], res: dict[str, Any], calls: int) -> None:
    """The Rust kernel alone on the last frame's batch of every Rust predictor for every agent,
    ``calls`` times in a loop: its 10th percentile and median, steadier than a whole frame's
    latency on a noisy machine (what changes in the kernel shows here first)."""
    from masi_model.model import fast

    print(f"kernel alone, {calls} calls on the last frame's batch: p10 / median")
    for p in preds:
        batch = getattr(res["last"].get(p.name), "inputs", None)
        if "rust" not in p.name or "1 ego" in p.name or batch is None:
            continue
        times = []
        masi_fast.darnn.limit_instruction_set(p.isa)
        for _ in range(calls):
            t0 = time.perf_counter()
            _kernel_once(fast, p.model, batch)
            times.append(time.perf_counter() - t0)
        ms = 1e3 * np.array(times)
        p10, med, n = np.percentile(ms, 10), np.median(ms), len(batch["x"])
        print(f"{p.name:>20} {p10:7.2f}ms {med:7.2f}ms  ({n} samples)")


def _kernel_once(fast: Any, model: Any, batch: dict[str, Any]) -> None:
    """One kernel call on a frame's batch, as the stream makes it (F^QTC: forward and decoding
    in one call, with the velocity prior where the model reads it)."""
    if model.categorical:
        prior = batch.get("prior") if model.velocity_skip else None
        fast.forward_decoded(model, batch["x"], prior)
    else:
        fast.forward(model, batch["x"], batch["x_mask"], "rust")


def _report(preds: list[Predictor], agents: int, res: dict[str, Any]) -> None:
    fps = preds[0].fps
    print(f"\n{agents} agents: egos per frame median {res['egos']}")
    print(f"{'predictor':>20} {'median':>8} {'p90':>8} {'p99':>8} {'max':>8} {'network':>8}  / cv")
    med = {p.name: float(np.median(res["lat"][p.name])) for p in preds}
    for p in preds:
        ms = 1e3 * np.array(res["lat"][p.name])
        share = float(np.median(1e3 * np.array(res["net"][p.name])))
        cv = "cv, 1 ego" if "1 ego" in p.name else "cv"
        ratio = med[p.name] / med[cv]
        print(
            f"{p.name:>20} {np.median(ms):7.2f}ms {np.percentile(ms, 90):7.2f}ms "
            f"{np.percentile(ms, 99):7.2f}ms {ms.max():7.2f}ms {share:7.2f}ms  {ratio:5.2f}x"
        )
    budget = 1e3 / fps
    p99 = {k: np.percentile(1e3 * np.array(v), 99) for k, v in res["lat"].items()}
    worst = max(p99.values())
    # the default paths: the Rust kernel where it applies, and constant velocity
    default = max(p99[p.name] for p in preds if "torch" not in p.name and p.isa == "avx512")
    print(
        f"frame period at {fps:g} Hz: {budget:.1f} ms; largest p99 {worst:.1f} ms "
        f"({worst / budget:.0%} of it), of the Rust and constant-velocity rows {default:.1f} ms "
        f"({default / budget:.0%})"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model", help="a run directory with a trained F^ts (default: random weights)")
    p.add_argument("--agents", type=int, nargs="+", default=[20, 60, 150])
    p.add_argument("--radius", type=float, default=3.7)
    p.add_argument("--horizon", type=float, default=3.2, help="T_f in seconds")
    p.add_argument("--frames", type=int, default=300, help="timed frames per agent count")
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--qtc6", action="store_true", help="also F^QTC-6 (factored, 730 states)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--kernel",
        type=int,
        default=0,
        metavar="N",
        help="also time the Rust kernel alone, N calls on each count's last batch (default 0)",
    )
    p.add_argument(
        "--narrow",
        choices=[lvl for lvl in masi_fast.darnn.INSTRUCTION_SETS if lvl != "avx512"],
        help="also every Rust row with the kernel kept to this vector instruction set (the "
        "two levels side by side in one run)",
    )
    p.add_argument(
        "--paced",
        type=float,
        default=0.0,
        metavar="S",
        help="sleep S seconds before each predictor's frame (idle cores, as a robot's between "
        "frames); default 0: back to back",
    )
    p.add_argument(
        "--order",
        choices=["shuffle", "alternate"],
        default="shuffle",
        help="the predictors' order in each frame (default: a new random one)",
    )
    args = p.parse_args()
    if not args.paced >= 0:
        p.error(f"--paced must be a number of seconds >= 0, got {args.paced}")
    if args.kernel < 0:
        p.error(f"--kernel must be a number of calls >= 0, got {args.kernel}")
    torch.set_num_threads(args.threads)
    preds = _predictors(args)
    print(
        f"{preds[0].fps:g} Hz, R = {args.radius:g} m, T_f = {args.horizon:g} s, "
        f"{args.frames} frames per count, n* = {preds[0].n_members}; torch threads "
        f"{args.threads}, Rust kernel threads {masi_fast.darnn.thread_count()} "
        f"({masi_fast.darnn.instruction_set()}); "
        f"{'trained model ' + args.model if args.model else 'random weights (demo sizes)'}"
        + (f"; {args.paced * 1e3:g} ms idle before each frame" if args.paced else "")
    )
    load0, busy0 = os.getloadavg(), _busy_jiffies()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for agents in args.agents:
        res = _run(preds, agents, args)
        _report(preds, agents, res)
        if args.kernel:
            _kernel_alone(preds, res, args.kernel)
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    busy1, load1 = _busy_jiffies(), os.getloadavg()
    cores = os.cpu_count() or 1
    line = f"\nmachine: {cores} cores; load average {load0[0]:.2f} before, {load1[0]:.2f} after"
    if busy0 is not None and busy1 is not None:
        hz = os.sysconf("SC_CLK_TCK")
        others = max(0.0, (busy1 - busy0) / hz - cpu) / wall
        line += f"; other processes kept {others:.2f} of the {cores} cores busy on average"
    print(line)


if __name__ == "__main__":
    main()
