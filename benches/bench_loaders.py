"""Load time of every loader on the largest shared sample, and the café simulation speed.

Run by hand:  python benches/bench_loaders.py [--data DIR] [--skip-sim]
(default DIR: ``$MASI_SHARED_DATA``, else the checkout's sibling ``../shared/data``)

JRDB: the jrdb_format_sample; ETH/UCY: the largest file of all_data (students001); TrajNet++
and CSV: the same students001 tracks written to a temporary .ndjson / .csv; simulate_cafe: the
default 180 s, 40-person café. Each line also prints a plain-numpy baseline measured in the same
run (json.load / np.loadtxt of the same file) as a ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import masi_fast


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def report(name: str, t: float, scene: object, base: str, tb: float) -> None:
    """One line: loader time, the scene, and the same-run baseline with the ratio."""
    print(f"{name:13s} {t * 1e3:8.1f} ms  {scene!r}")
    print(f"{'':13s} baseline {base}: {tb * 1e3:.1f} ms, ratio {t / tb:.1f}")


def main() -> None:
    here = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--skip-sim", action="store_true")
    args = ap.parse_args()
    env = os.environ.get("MASI_SHARED_DATA")
    data = args.data or (Path(env) if env else here.parent / "shared" / "data")
    if not (data / "jrdb_format_sample").is_dir():
        ap.error(f"no shared data at {data}: pass --data DIR or set MASI_SHARED_DATA")
    jrdb = data / "jrdb_format_sample"
    seq = "zara02-robot-walk"
    s, t = timed(lambda: masi_fast.load_jrdb(jrdb, seq))
    _, tj = timed(lambda: json.loads((jrdb / "labels/labels_3d" / f"{seq}.json").read_text()))
    report("load_jrdb", t, s, "json.load of the labels", tj)
    eth = data / "ethucy" / "all_data" / "students001.txt"
    s, t = timed(lambda: masi_fast.load_ethucy(eth))
    raw, tl = timed(lambda: np.loadtxt(eth))
    report("load_ethucy", t, s, "np.loadtxt", tl)
    with tempfile.TemporaryDirectory() as tmp:
        nd = Path(tmp) / "students001.ndjson"
        lines = [json.dumps({"scene": {"id": 0, "p": 1, "s": 0, "e": 10, "fps": 2.5}})]
        lines += [
            json.dumps({"track": {"f": int(f), "p": int(p), "x": x, "y": y}}) for f, p, x, y in raw
        ]
        nd.write_text("\n".join(lines) + "\n")
        s, t = timed(lambda: masi_fast.load_trajnet(nd))
        _, tb = timed(lambda: [json.loads(ln) for ln in nd.read_text().splitlines()])
        report("load_trajnet", t, s, "json.loads per line", tb)
        cs = Path(tmp) / "students001.csv"
        cs.write_text(
            "frame,agent_id,x,y\n"
            + "\n".join(f"{int(f)},{int(p)},{float(x)!r},{float(y)!r}" for f, p, x, y in raw)
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s, t = timed(lambda: masi_fast.load_csv(cs, fps=2.5))
        _, tb = timed(lambda: np.loadtxt(cs, delimiter=",", skiprows=1))
        report("load_csv", t, s, "np.loadtxt", tb)
    if not args.skip_sim:
        s, t = timed(lambda: masi_fast.simulate_cafe(seed=0))
        print(f"simulate_cafe {t:8.2f} s   {s!r}  ({s.duration_s / t:.0f}x real time)")


if __name__ == "__main__":
    main()
