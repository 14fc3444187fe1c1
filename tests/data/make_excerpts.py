"""Write the real-data excerpts of this folder from the full data in ``../shared/data``.

Usage: python tests/data/make_excerpts.py [SHARED_DATA]  (default: $MASI_SHARED_DATA or the
checkout's sibling ../shared/data). Every excerpt is a verbatim part of an original file (whole
lines or whole JSON records); ``tests/test_excerpts.py`` checks that against the originals when
they are there.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEQ = "zara02-robot-walk"
JRDB_FRAMES = 90  # 6 s at 15 Hz
# (source file, first frame, last frame), frames as numbered in the file (steps of 10).
ETHUCY = {
    "biwi_eth_excerpt.txt": ("biwi_eth.txt", 8000, 8900),  # holds the example's encounter
    "crowds_zara01_excerpt.txt": ("crowds_zara01.txt", 0, 2990),  # the first 300 steps
}
QSRLIB = (
    "data1.csv",
    "data1_qtccs_q0p0.csv",
    "data1_qtccs_q2p0.csv",
    "qsrlib_original_data1_qtccs_novalidate_nocollapse.json",
)
# From qsrlib_vectors/qsrlib_tests, besides every data1_* file (the data2-4 ones are megabytes).
QSRLIB_TESTS = (
    "LICENSE",
    "README.md",  # lists the validated, collapsed chains that QSRlib's qtc_tester.py expects
    "qtc.csv",
    "qtcbs_nocollapse.txt",
    "qtccs_nocollapse.txt",
    "qtcbcs_nocollapse.txt",
)


def shared_data() -> Path:
    if len(sys.argv) > 1:
        return Path(sys.argv[1])
    env = os.environ.get("MASI_SHARED_DATA")
    return Path(env) if env else HERE.parents[2] / "shared" / "data"


def ethucy(src: Path) -> None:
    out = HERE / "ethucy"
    out.mkdir(exist_ok=True)
    for name, (original, first, last) in ETHUCY.items():
        lines = (src / "ethucy" / "all_data" / original).read_text().splitlines(keepends=True)
        keep = [ln for ln in lines if ln.strip() and first <= float(ln.split()[0]) <= last]
        (out / name).write_text("".join(keep))


def jrdb(src: Path) -> None:
    root, out = src / "jrdb_format_sample", HERE / "jrdb_format_sample"
    frames = [f"{i:06d}.pcd" for i in range(JRDB_FRAMES)]
    labels = json.loads((root / "labels" / "labels_3d" / f"{SEQ}.json").read_text())["labels"]
    odometry = json.loads((root / "odometry" / f"{SEQ}.json").read_text())["odometry"]
    stamps = json.loads((root / "timestamps" / SEQ / "frames_pc.json").read_text())["data"]
    parts = {
        out / "labels" / "labels_3d" / f"{SEQ}.json": {"labels": {f: labels[f] for f in frames}},
        out / "odometry" / f"{SEQ}.json": {"odometry": {f: odometry[f] for f in frames}},
        out / "timestamps" / SEQ / "frames_pc.json": {"data": stamps[:JRDB_FRAMES]},
    }
    for path, data in parts.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, separators=(",", ":")))
    truth = np.load(root / f"{SEQ}_world_truth.npz")
    xy = truth["xy"][:JRDB_FRAMES]
    seen = ~np.isnan(xy[..., 0]).all(axis=0)
    np.savez_compressed(
        out / f"{SEQ}_world_truth.npz", xy=xy[:, seen], ids=truth["ids"][seen], fps=truth["fps"]
    )


def qsrlib(src: Path) -> None:
    out = HERE / "qsrlib_vectors"
    out.mkdir(exist_ok=True)
    for name in QSRLIB:
        shutil.copyfile(src / "qsrlib_vectors" / name, out / name)
    tests, out_tests = src / "qsrlib_vectors" / "qsrlib_tests", out / "qsrlib_tests"
    shutil.copyfile(tests / "LICENSE", out / "LICENSE")
    out_tests.mkdir(exist_ok=True)
    for name in sorted(p.name for p in tests.glob("data1_*")) + list(QSRLIB_TESTS):
        shutil.copyfile(tests / name, out_tests / name)


def main() -> None:
    src = shared_data()
    if not src.is_dir():
        sys.exit(f"no shared data at {src}: pass its path")
    ethucy(src)
    jrdb(src)
    qsrlib(src)
    shutil.copyfile(
        src / "ethucy" / "Trajectron-plus-plus_LICENSE.txt",
        HERE / "ethucy" / "LICENSE",
    )
    total = sum(p.stat().st_size for p in HERE.rglob("*") if p.is_file())
    print(f"excerpts written to {HERE} ({total / 1024:.0f} KiB in all)")


if __name__ == "__main__":
    main()
