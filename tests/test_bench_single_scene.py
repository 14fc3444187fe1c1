"""The single-scene benchmark's ``--validation-only`` protocol: the file is cut to its first
90 % of time, and the cut file's chronological split puts its cuts at the original file's
80 %, 85 % and 90 % (so the test tenth is never read)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "single_scene", ROOT / "benches" / "single_scene.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _cuts(fractions, total):
    """The chronological split's cut steps (as ``split_rows`` makes them)."""
    f_train, f_val, _ = fractions
    return (
        math.floor(round(f_train * total, 9)),
        math.floor(round((f_train + f_val) * total, 9)),
    )


@pytest.mark.parametrize("steps", [1000, 1237, 360])
def test_first_part_keeps_the_first_90_percent_of_steps(tmp_path, steps):
    bench = _bench()
    rows = [
        f"{10 * s + 780}\t{p:.1f}\t{s * 0.4:.2f}\t{p:.2f}" for s in range(steps) for p in (1, 2)
    ]
    rows = [r for i, r in enumerate(rows) if i % 7 != 3]  # some agents missing in some frames
    src = tmp_path / "scene.txt"
    src.write_text("\n".join(rows) + "\n")
    out = bench.first_part(src, tmp_path / "cut" / "scene.txt", 0.9)
    kept = np.loadtxt(out)
    whole = np.loadtxt(src)
    cut = math.floor(0.9 * steps)
    assert np.array_equal(kept, whole[(whole[:, 0] - 780) / 10 < cut])
    assert kept[:, 0].max() == 780 + 10 * (cut - 1)
    fraction, fractions = bench.VALIDATION_ONLY
    assert fraction == 0.9 and math.isclose(sum(fractions), 1.0)
    # the cut file's train / validation cuts sit at the original's 80 % and 85 % (within
    # the one step the floors can move)
    new = _cuts(fractions, cut)
    old = (math.floor(0.8 * steps), math.floor(0.85 * steps))
    assert all(abs(a - b) <= 1 for a, b in zip(new, old)), (new, old)
    assert new[1] < cut
