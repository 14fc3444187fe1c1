"""The real-data excerpts in ``tests/data`` are verbatim parts of the originals in
``../shared/data`` (checked when those are there), small, and credited."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "data"
SEQ = "zara02-robot-walk"


def test_excerpts_are_small_and_credited():
    files = [p for p in HERE.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 400_000
    readme = (HERE / "README.md").read_text()
    for needle in ("Pellegrini", "Lerner", "Trajectron++", "JRDB", "QSRlib", "MIT"):
        assert needle in readme, needle
    for folder in ("ethucy", "qsrlib_vectors", "qsrlib_vectors/qsrlib_tests"):
        assert (HERE / folder / "LICENSE").is_file(), folder


def test_ethucy_excerpts_are_runs_of_original_lines(shared_data):
    for name, original in (
        ("biwi_eth_excerpt.txt", "biwi_eth.txt"),
        ("crowds_zara01_excerpt.txt", "crowds_zara01.txt"),
    ):
        part = (HERE / "ethucy" / name).read_text()
        whole = (shared_data / "ethucy" / "all_data" / original).read_text()
        assert part and part in whole, name
        lines = part.splitlines()
        assert 400 < len(lines) < 2000, name


def test_jrdb_excerpt_is_the_first_frames(shared_data):
    full, part = shared_data / "jrdb_format_sample", HERE / "jrdb_format_sample"
    for rel, key in (
        (f"labels/labels_3d/{SEQ}.json", "labels"),
        (f"odometry/{SEQ}.json", "odometry"),
    ):
        a = json.loads((part / rel).read_text())[key]
        b = json.loads((full / rel).read_text())[key]
        assert list(a) == [f"{i:06d}.pcd" for i in range(90)]
        assert all(a[k] == b[k] for k in a)
    rel = f"timestamps/{SEQ}/frames_pc.json"
    a = json.loads((part / rel).read_text())["data"]
    assert a == json.loads((full / rel).read_text())["data"][:90]
    ta, tb = (np.load(r / f"{SEQ}_world_truth.npz") for r in (part, full))
    cols = [tb["ids"].tolist().index(i) for i in ta["ids"]]
    np.testing.assert_array_equal(ta["xy"], tb["xy"][:90, cols])
    assert float(ta["fps"]) == float(tb["fps"])


def test_qsrlib_excerpt_files_are_copies(shared_data):
    part, full = HERE / "qsrlib_vectors", shared_data / "qsrlib_vectors"
    # QSRlib's licence sits in qsrlib_tests only in the original.
    originals = {Path("LICENSE"): full / "qsrlib_tests" / "LICENSE"}
    files = sorted(p.relative_to(part) for p in part.rglob("*") if p.is_file())
    for rel in files:
        original = originals.get(rel, full / rel)
        assert (part / rel).read_bytes() == original.read_bytes(), rel
    # Every data1 file of QSRlib's tests is shipped (only data2-4 stay shared-only).
    data1 = {Path("qsrlib_tests") / p.name for p in (full / "qsrlib_tests").glob("data1_*")}
    assert len(data1) == 24 and data1 <= set(files)
