"""DA-RNN throughput: training samples/s and evaluation latency for each framework.

Run (CPU, quick):   python benches/bench_model.py --quick
Run (paper sizes):  python benches/bench_model.py --hidden 256 --members 16 --future 48 72
On a GPU:           python benches/bench_model.py --device cuda   (add --device cpu cuda for both
                    in one run: the script then prints the GPU/CPU ratio measured side by side)
Options:            --threads-study (1 vs 2 torch threads, alone and beside a busy process),
                    --compile (eager vs torch.compile training steps), --skip-eval, --skip-train

1. Training through the real data path (``fit`` on scene samples; the ETH/UCY hotel split's
   training scenes when the shared data is there, else seeded synthetic walks; sizes
   ``--train-hidden/--train-members/--train-history/--train-future``, default hidden 64, n* 8,
   T_h 8, T_f 12), per framework, in interleaved rounds:

   - before: the scenes in a torch ``ConcatDataset`` (item-by-item fetch and collate, as the
     pipeline had it) at the paper's batch size (10 for QTC, 5 for ts);
   - after, paper batch: a ``ClusterConcat`` fed whole batches, same batch size;
   - after: the same at the recommended batch (``--batch-size``, 256);
   - after, masi settings: ``TrainConfig.recommended`` (factored QTC output, augmentation,
     motion features, ...) at the same sizes and batch;
   - before, torch threads: "before" with torch's own thread count (one per core), which main
     left in place, when that differs from ``--threads``;

   with the after/before ratio, the CPU share (process time / wall / threads), and the fetch
   time per batch of the two data paths alone.
2. For every framework (QTC-4, QTC-6, ts) and horizon, on random inputs of the right dtypes and
   shapes (the network's cost does not depend on the values):

   - training: forward + loss + backward + Adam step at the paper's batch size -> samples/s;
   - evaluation: a no-grad forward at batch 1 (latency per sample, the paper's 5.8 ms / 9.3 ms
     on a GTX 1080 Ti for T_f = 48 / 72) and at batch 64 (per batch and per sample);
   - and, as the yardstick measured in the same run, the constant-velocity baseline's
     prediction time per sample at batch 64.

``--compile`` times training steps at batch 256 eager and under ``torch.compile`` on the same
batches. On the 2-core CPU it did not pay: F^ts ran 0.69x as fast compiled (136 s to compile),
F^QTC-6 1.21x (103 s to compile, more than it saves in a 15-minute budget), so training does
not use it.

Seeded; prints tables. Times are medians over ``--repeats`` runs after a warm-up, with
``--threads`` torch threads (default: ``masi_model.training.threads.default_threads()``, 1 on
2 cores: oversubscribed torch threads can be many times slower).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import default_collate

import masi_fast
from masi_model.evaluation.baselines import ConstantVelocity
from masi_model.frameworks import get_framework
from masi_model.model import DARNN
from masi_model.model.devices import resolve_device, sync
from masi_model.training import TrainConfig, build_model, fit
from masi_model.training.losses import loss_terms, objective
from masi_model.training.threads import default_threads
from masi_model.windows.build import DS_ATTRS
from masi_model.windows.dataset import ClusterConcat, ClusterDataset

CPU = torch.device("cpu")


def _batch(spec, b: int, th: int, tf: int, n: int, device: torch.device) -> dict:
    g = torch.Generator().manual_seed(0)
    if spec.categorical:
        x = torch.randint(0, spec.n_classes, (b, th, n), generator=g)
        y = torch.randint(0, spec.n_classes, (b, tf, n), generator=g)
        return {"x": x.to(device), "y": y.to(device)}
    return {
        "x": torch.randn(b, th, n + 1, 2, generator=g).to(device),
        "y": torch.randn(b, tf, n + 1, 2, generator=g).to(device),
        "x_mask": torch.ones(b, th, n + 1, dtype=torch.bool),
    }


def _median_time(fn, device: torch.device, repeats: int) -> float:
    fn()  # warm-up
    sync(device)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench(name: str, future: int, args: argparse.Namespace, device: torch.device) -> dict:
    spec = get_framework(name)
    th = args.history or spec.history
    n_series = args.members if spec.categorical else args.members + 1
    torch.manual_seed(0)
    model = DARNN(n_series, th, future, n_classes=spec.n_classes, hidden=args.hidden).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    tb = _batch(spec, spec.batch_size, th, future, args.members, device)

    def train_step() -> None:
        model.train()
        total, count = loss_terms(model, tb, spec, device=device)
        loss = total / count
        opt.zero_grad()
        loss.backward()
        opt.step()

    t_train = _median_time(train_step, device, args.repeats)
    model.eval()
    one = _batch(spec, 1, th, future, args.members, device)["x"]
    big = _batch(spec, 64, th, future, args.members, device)
    with torch.no_grad():
        t1 = _median_time(lambda: model(one), device, args.repeats)
        t64 = _median_time(lambda: model(big["x"]), device, args.repeats)
    row = {
        "framework": name,
        "device": str(device),
        "T_h": th,
        "T_f": future,
        "train_samples_per_s": spec.batch_size / t_train,
        "latency_ms_b1": 1e3 * t1,
        "latency_ms_per_batch_b64": 1e3 * t64,
        "latency_ms_per_sample_b64": 1e3 * t64 / 64,
    }
    if not spec.categorical:
        cv = ConstantVelocity()
        xs, xm = big["x"].cpu(), big["x_mask"]
        t_cv = _median_time(lambda: cv.predict_coords(xs, xm, future), torch.device("cpu"), 5)
        row["cv_ms_per_sample_b64"] = 1e3 * t_cv / 64
    return row


# --- training through the real data path ---------------------------------------------------


def _shared_data() -> Path:
    env = os.environ.get("MASI_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _walk_scenes(seed: int = 0) -> list[np.ndarray]:
    """Three seeded scenes of people crossing a 12 m square at ~1.2 m/s (2.5 fps)."""
    rng = np.random.default_rng(seed)
    scenes = []
    for _ in range(3):
        steps, people = 400, 40
        tracks = np.full((steps, people, 2), np.nan)
        for k in range(people):
            t0 = int(rng.integers(0, steps - 30))
            t1 = min(steps, t0 + int(rng.integers(30, 150)))
            heading = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0, 0.05, t1 - t0))
            v = 0.48 * rng.uniform(0.3, 1.3) * np.stack([np.cos(heading), np.sin(heading)], -1)
            tracks[t0:t1, k] = rng.uniform(0, 12, 2) + np.cumsum(v, axis=0)
        scenes.append(tracks)
    return scenes


def scene_parts(args: argparse.Namespace) -> tuple[str, list[tuple[np.ndarray, object]]]:
    """(what, [(tracks, samples)]): the ETH/UCY hotel split's training scenes when the shared
    data is there (the issue's measurement), else seeded synthetic walks."""
    folder = _shared_data() / "ethucy" / "hotel" / "train"
    if args.scenes == "ethucy" and folder.is_dir():
        what = f"ETH/UCY hotel split, train scenes ({folder})"
        tracks = [masi_fast.load_ethucy(f).tracks for f in sorted(folder.glob("*.txt"))]
    else:
        what = "synthetic walks (3 scenes, 400 steps, 40 people)"
        tracks = _walk_scenes()
    out = []
    for t in tracks:
        s = masi_fast.build_samples(
            t, args.radius, args.train_history, args.train_future, max_members=args.train_members
        )
        if len(s):
            out.append((t, s))
    return what, out


def _old_concat(parts: list[ClusterDataset]) -> torch.utils.data.ConcatDataset:
    """The multi-scene training set as the pipeline had it: a ConcatDataset (item by item)."""
    cat = torch.utils.data.ConcatDataset(parts)
    for attr in DS_ATTRS:
        setattr(cat, attr, getattr(parts[0], attr))
    return cat


def _fit_rate(cfg: TrainConfig, ds, seconds: float) -> tuple[float, float]:
    """(samples/s, CPU share) of the training loop (``fit``) over ``seconds`` of one epoch."""
    with tempfile.TemporaryDirectory() as tmp:
        warm = dataclasses.replace(cfg, max_batches_per_epoch=2, max_time_s=None)
        fit(warm, ds, None, Path(tmp) / "warm", resume=False)
        c0, t0 = time.process_time(), time.perf_counter()
        res = fit(cfg, ds, None, Path(tmp) / "run", resume=False)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    threads = cfg.num_threads or torch.get_num_threads()
    return res.history[0]["samples_per_s"], cpu / wall / threads


def fetch_times(parts: list[ClusterDataset], repeats: int) -> list[str]:
    """Per-batch fetch: the old ConcatDataset item-by-item collate vs ClusterConcat.get_batch."""
    old, new = _old_concat(parts), ClusterConcat(parts)
    rng = np.random.default_rng(0)
    lines = []
    for b in (64, 256):
        picks = [rng.choice(len(new), b, replace=False).tolist() for _ in range(repeats + 1)]
        olds, news = iter(picks), iter(picks)
        t_old = _median_time(
            lambda olds=olds: default_collate([old[i] for i in next(olds)]), CPU, repeats
        )
        t_new = _median_time(lambda news=news: new[next(news)], CPU, repeats)
        lines.append(
            f"  batch {b:3d}: ConcatDataset + per-item collate {1e3 * t_old:7.2f} ms, "
            f"ClusterConcat.get_batch {1e3 * t_new:6.2f} ms  ({t_old / t_new:.0f}x)"
        )
    return lines


def train_rows(args: argparse.Namespace) -> None:
    """Training samples/s per framework through ``fit`` on scene data: before (ConcatDataset,
    per-item collate, the paper's batch) and after (ClusterConcat, whole batches, batch 256)."""
    what, scenes = scene_parts(args)
    size = (
        f"hidden {args.train_hidden}, n* {args.train_members}, T_h {args.train_history}, "
        f"T_f {args.train_future}, R {args.radius:g} m"
    )
    print(f"\ntraining through the data path: {what}; {size}; {args.seconds:g} s per run")
    print(f"torch threads {args.threads} (both paths); load average before: {_load()}")
    for name in args.frameworks:
        spec = get_framework(name)
        parts = [ClusterDataset(t, s, spec.key) for t, s in scenes]
        if name == args.frameworks[0]:
            print(f"{sum(len(p) for p in parts)} samples in {len(parts)} scenes; per-batch fetch:")
            print("\n".join(fetch_times(parts, args.repeats)))
        common = {
            "framework": name,
            "hidden": args.train_hidden,
            "epochs": 1,
            "progress": False,
            "device": "cpu",
            "num_threads": args.threads,
            "max_time_s": args.seconds,
        }
        paper = TrainConfig(**common)  # the paper's network and loss, the loop's defaults
        masi = TrainConfig.recommended(
            history=args.train_history,
            future=args.train_future,
            batch_size=args.batch_size,
            **common,
        )
        old, new = _old_concat(parts), ClusterConcat(parts)
        runs = {  # label: (dataset, config)
            "before": (old, dataclasses.replace(paper, batch_size=spec.batch_size)),
            "after, paper batch": (new, dataclasses.replace(paper, batch_size=spec.batch_size)),
            "after": (new, dataclasses.replace(paper, batch_size=args.batch_size)),
            "after, masi settings": (new, masi),
        }
        if args.torch_threads != args.threads:  # main left torch's own thread count
            runs["before, torch threads"] = (
                old,
                dataclasses.replace(paper, batch_size=spec.batch_size, num_threads=None),
            )
        rates: dict[str, list[float]] = {k: [] for k in runs}
        shares: dict[str, list[float]] = {k: [] for k in runs}
        for _ in range(args.rounds):  # interleaved, so that load changes hit all alike
            for label, (ds, cfg) in runs.items():
                torch.set_num_threads(args.torch_threads)  # what a run that sets nothing gets
                r, share = _fit_rate(cfg, ds, args.seconds)
                rates[label].append(r)
                shares[label].append(share)
        torch.set_num_threads(args.threads)
        med = {k: statistics.median(v) for k, v in rates.items()}
        for label, (_, cfg) in runs.items():
            n = cfg.num_threads or args.torch_threads
            print(
                f"{name:6s} {label:21s} batch {cfg.batch_size:3d}, {n} thread{'s' * (n > 1)}: "
                f"{med[label]:8.1f} samples/s (runs {', '.join(f'{r:.0f}' for r in rates[label])}"
                f"; CPU share {statistics.median(shares[label]):.2f})"
            )
        print(
            f"{name:6s} after / before: {med['after'] / med['before']:.1f}x, with masi's "
            f"settings {med['after, masi settings'] / med['before']:.1f}x (data path alone, "
            f"paper batch: {med['after, paper batch'] / med['before']:.2f}x)"
            + (
                f"; after / before with torch's {args.torch_threads} threads: "
                f"{med['after'] / med['before, torch threads']:.1f}x"
                if "before, torch threads" in med
                else ""
            )
        )
    print(f"load average after: {_load()}")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _busy_process() -> subprocess.Popen:
    """Another CPU-heavy process on the same cores (a Python busy loop)."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def thread_rows(args: argparse.Namespace) -> None:
    """samples/s of the new path at 1 and 2 torch threads, alone and beside a busy process."""
    _, scenes = scene_parts(args)
    print(f"\ntorch threads, batch {args.batch_size} (load average before: {_load()}):")
    for name in ("ts", "QTC-6"):
        spec = get_framework(name)
        ds = ClusterConcat([ClusterDataset(t, s, spec.key) for t, s in scenes])
        for loaded in (False, True):
            busy = _busy_process() if loaded else None
            try:
                for n in (1, 2):
                    cfg = TrainConfig(
                        framework=name,
                        hidden=args.train_hidden,
                        batch_size=args.batch_size,
                        epochs=1,
                        progress=False,
                        device="cpu",
                        num_threads=n,
                        max_time_s=args.seconds,
                    )
                    rate, share = _fit_rate(cfg, ds, args.seconds)
                    print(
                        f"{name:6s} {'+ busy process' if loaded else 'alone':14s} threads {n}: "
                        f"{rate:8.1f} samples/s, CPU share {share:.2f} "
                        f"(load {os.getloadavg()[0]:.2f})",
                        flush=True,
                    )
            finally:
                if busy is not None:
                    busy.kill()
                    busy.wait()


def compile_rows(args: argparse.Namespace) -> None:
    """Training step at batch 256, eager vs ``torch.compile`` (same model, same batches)."""
    _, scenes = scene_parts(args)
    print(f"\ntorch.compile (CPU), batch {args.batch_size}:")
    for name in args.frameworks:
        spec = get_framework(name)
        ds = ClusterConcat([ClusterDataset(t, s, spec.key) for t, s in scenes])
        cfg = TrainConfig(
            framework=name, hidden=args.train_hidden, batch_size=args.batch_size, device="cpu"
        )
        order = np.random.default_rng(0).permutation(len(ds))
        batches = [ds[order[i : i + cfg.batch_size].tolist()] for i in range(0, 4 * 256, 256)]
        times = {}
        for label in ("eager", "torch.compile"):
            model = build_model(cfg, ds)
            net = torch.compile(model) if label != "eager" else model
            opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
            it = iter(batches * (args.repeats + 2))

            def step(net=net, opt=opt, it=it, cfg=cfg, radius=ds.radius) -> None:
                loss, _ = objective(net, next(it), cfg, radius=radius, device=CPU)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

            t0 = time.perf_counter()
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - report whatever stops the compiler
                print(f"{name:6s} {label}: failed ({type(exc).__name__}: {exc})"[:300])
                break
            first = time.perf_counter() - t0
            times[label] = _median_time(step, CPU, args.repeats)
            print(
                f"{name:6s} {label:13s}: {cfg.batch_size / times[label]:8.1f} samples/s "
                f"(first step {first:.1f} s)",
                flush=True,
            )
        if len(times) == 2:
            print(f"{name:6s} compiled / eager: {times['eager'] / times['torch.compile']:.2f}x")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", nargs="+", default=["cpu"], help="cpu, cuda, auto (one or more)")
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--members", type=int, default=16, help="n*")
    p.add_argument("--history", type=int, default=None, help="T_h (default: the paper's)")
    p.add_argument("--future", type=int, nargs="+", default=[48, 72])
    p.add_argument("--frameworks", nargs="+", default=["QTC-4", "QTC-6", "ts"])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument(
        "--threads", type=int, default=None, help="torch CPU threads (default: default_threads())"
    )
    p.add_argument("--quick", action="store_true", help="small sizes (hidden 64, T_f 12)")
    g = p.add_argument_group("training through the data path")
    g.add_argument("--scenes", choices=["ethucy", "synthetic"], default="ethucy")
    g.add_argument("--train-hidden", type=int, default=64)
    g.add_argument("--train-members", type=int, default=8, help="n*")
    g.add_argument("--train-history", type=int, default=8, help="T_h")
    g.add_argument("--train-future", type=int, default=12, help="T_f")
    g.add_argument("--radius", type=float, default=1.2)
    g.add_argument("--batch-size", type=int, default=256, help="the recommended batch")
    g.add_argument("--seconds", type=float, default=4.0, help="training time per run")
    g.add_argument("--rounds", type=int, default=2, help="interleaved rounds per run")
    g.add_argument("--threads-study", action="store_true")
    g.add_argument("--compile", action="store_true", help="eager vs torch.compile")
    p.add_argument("--skip-train", action="store_true", help="no data-path training rows")
    p.add_argument("--skip-eval", action="store_true", help="no random-input rows")
    args = p.parse_args()
    if args.quick:
        args.hidden, args.future, args.members, args.repeats = 64, [12], 8, 3
    args.torch_threads = torch.get_num_threads()  # what a run that sets nothing gets
    args.threads = args.threads or default_threads()
    torch.set_num_threads(args.threads)
    if not args.skip_train:
        train_rows(args)
    if args.threads_study:
        thread_rows(args)
    if args.compile:
        compile_rows(args)
    if not args.skip_eval:
        print("\nrandom inputs:")
        eval_rows(args)


def eval_rows(args: argparse.Namespace) -> None:
    """The random-input rows: training at the paper's batch, evaluation latency, and cv."""
    rows = []
    for dev_name in args.device:
        device = resolve_device(dev_name)
        for fw in args.frameworks:
            for tf in args.future:
                r = bench(fw, tf, args, device)
                rows.append(r)
                cv = r.get("cv_ms_per_sample_b64")
                print(
                    f"{r['framework']:6s} {r['device']:6s} T_h={r['T_h']:2d} T_f={r['T_f']:3d}  "
                    f"train {r['train_samples_per_s']:9.1f} samples/s  "
                    f"eval b1 {r['latency_ms_b1']:8.2f} ms  "
                    f"b64 {r['latency_ms_per_batch_b64']:8.2f} ms/batch "
                    f"{r['latency_ms_per_sample_b64']:7.3f} ms/sample"
                    + (
                        f"  (cv {cv:.4f} ms/sample, "
                        f"DA-RNN/cv {r['latency_ms_per_sample_b64'] / cv:.0f}x)"
                        if cv
                        else ""
                    ),
                    flush=True,
                )
    devices = {r["device"] for r in rows}
    if len(devices) > 1 and "cpu" in devices:
        print("\nratios against the CPU in this run:")
        cpu = {(r["framework"], r["T_f"]): r for r in rows if r["device"] == "cpu"}
        for r in rows:
            if r["device"] == "cpu":
                continue
            c = cpu[(r["framework"], r["T_f"])]
            print(
                f"{r['framework']:6s} {r['device']} T_f={r['T_f']}: training "
                f"{r['train_samples_per_s'] / c['train_samples_per_s']:.1f}x, eval b1 "
                f"{c['latency_ms_b1'] / r['latency_ms_b1']:.1f}x, eval b64 "
                f"{c['latency_ms_per_batch_b64'] / r['latency_ms_per_batch_b64']:.1f}x faster"
            )
    print("\npaper (GTX 1080 Ti, F^ts,1): 5.8 ms (T_f = 48) and 9.3 ms (T_f = 72) evaluation")


if __name__ == "__main__":
    main()
