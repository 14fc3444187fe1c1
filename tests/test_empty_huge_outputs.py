"""Outputs with a zero-length axis and a huge other one (a hand-built Samples, max_members or a
horizon near 64 bits): numpy refuses to make such an array, and rust-numpy handed its NULL on,
a segfault; or a buffer rayon made for an empty batch panicked. Now each is a Python error
naming the output. Run in a child process, so that a crash fails the test, not the suite."""

from __future__ import annotations

import subprocess
import sys

CASES = [
    (
        "mf.velocity_states(np.zeros((1, 1, 1, 2)), 1, 2**62, 'c1', 1.0)",
        "MemoryError",
        "velocity_states: an array of shape (1, 4611686018427387904, 0) is too large",
    ),
    (
        "mf.velocity_states(np.zeros((0, 1, 4, 2)), 1, 2**61 - 2, 'c1', 1.0)",
        "MemoryError",
        "velocity_states: an array of shape (0, 2305843009213693950, 3) is too large",
    ),
    (
        "mf.build_samples(np.zeros((2, 1, 2)), 1.0, 1, 1, max_members=2**60, static=[True])",
        "MemoryError",
        "build_samples members: an array of shape (0, 1152921504606846976)",
    ),
    (
        "mf.build_samples(np.zeros((2, 1, 2)), 1.0, 1, 1, max_members=2**63, static=[True])",
        "MemoryError",
        "build_samples members: too large an array",
    ),
    (
        "mf.frame_samples(np.zeros((1, 0, 2)), 1.0, 1, max_members=2**60)",
        "MemoryError",
        "an array of shape (0, 1152921504606846976) is too large",
    ),
    (
        "mf.coord_windows(np.zeros((1, 1, 2)), hand(2**58, 1))",
        "MemoryError",
        "coord_windows: an array of shape (0, 288230376151711745, 2, 2) is too large",
    ),
    (
        "mf.qtc_windows(np.zeros((1, 1, 2)), hand(2**62, 1))",
        "MemoryError",
        "qtc_windows: windows of 1 + 4611686018427387904 steps and 1 members are too large",
    ),
    # outputs numpy makes for a kernel to fill: numpy's ValueError, the MemoryError documented
    ("mf.encode_qtc(np.empty((0, 2**31, 2)))", "MemoryError", "the output: array is too big"),
    (
        "mf.encode_qtc_indices(np.empty((0, 2**31, 2)), 'c1')",
        "MemoryError",
        "the output: array is too big",
    ),
    (
        "mf.coord_windows(np.zeros((1, 1, 2)), hand(2**64, 1))",
        "ValueError",
        "samples.future = 18446744073709551616 steps is longer than any scene",
    ),
]

CHILD = """
import numpy as np, masi_fast as mf
E = np.zeros(0, np.int64)

def hand(future, n_star):
    return mf.Samples(E, E, np.zeros((0, n_star), np.int64), 1.0, 1, future, 1, "history")

for call in CALLS:
    try:
        eval(call)
        print("returned", flush=True)
    except Exception as e:
        print(type(e).__name__ + ": " + str(e), flush=True)
"""


def test_empty_outputs_of_huge_shapes_are_python_errors():
    code = f"CALLS = {[c for c, _, _ in CASES]!r}\n" + CHILD
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    lines = run.stdout.splitlines()
    assert run.returncode == 0, f"crashed after {len(lines)} cases: {run.stderr[-1500:]}"
    assert len(lines) == len(CASES)
    for line, (call, error, told) in zip(lines, CASES):
        assert line.startswith(error + ": ") and told in line, (call, line)
    # a huge but empty array numpy can make is returned as it is, not refused
    ok = "mf.qtc_windows(np.zeros((1, 1, 2)), hand(2**58, 1))"
    run = subprocess.run(
        [sys.executable, "-c", f"CALLS = [{ok!r}]\n" + CHILD], capture_output=True, text=True
    )
    assert run.returncode == 0 and run.stdout.strip() == "returned", run.stdout + run.stderr
