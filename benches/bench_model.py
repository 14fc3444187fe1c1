"""DA-RNN throughput: training samples/s and evaluation latency for each framework.

Run (CPU, quick):   python benches/bench_model.py --quick
Run (paper sizes):  python benches/bench_model.py --hidden 256 --members 16 --future 48 72
On a GPU:           python benches/bench_model.py --device cuda   (add --device cpu cuda for both
                    in one run: the script then prints the GPU/CPU ratio measured side by side)

For every framework (QTC-4, QTC-6, ts) and horizon it times, on random inputs of the right
dtypes and shapes (the network's cost does not depend on the values):

- training: forward + loss + backward + Adam step at the paper's batch size (10 for QTC, 5 for
  ts) -> samples/s;
- evaluation: a no-grad forward at batch 1 (latency per sample, the paper's 5.8 ms / 9.3 ms on
  a GTX 1080 Ti for T_f = 48 / 72) and at batch 64 (per batch and per sample);
- and, as the yardstick measured in the same run, the constant-velocity baseline's
  prediction time per sample at batch 64.

Seeded; prints a table. Times are medians over ``--repeats`` runs after a warm-up. On a small
shared CPU pass ``--threads 1``: oversubscribed torch threads can be many times slower.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from masi_model.baselines import ConstantVelocity
from masi_model.darnn import DARNN
from masi_model.frameworks import get_framework
from masi_model.train import loss_terms
from masi_model.utils import resolve_device, sync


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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", nargs="+", default=["cpu"], help="cpu, cuda, auto (one or more)")
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--members", type=int, default=16, help="n*")
    p.add_argument("--history", type=int, default=None, help="T_h (default: the paper's)")
    p.add_argument("--future", type=int, nargs="+", default=[48, 72])
    p.add_argument("--frameworks", nargs="+", default=["QTC-4", "QTC-6", "ts"])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.add_argument("--quick", action="store_true", help="small sizes (hidden 64, T_f 12)")
    args = p.parse_args()
    if args.quick:
        args.hidden, args.future, args.members, args.repeats = 64, [12], 8, 3
    if args.threads:
        torch.set_num_threads(args.threads)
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
