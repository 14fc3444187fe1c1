"""The README's base-install example runs from a checkout alone (the shipped ETH/UCY excerpt)
and prints the states of the plain-Python reference."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

import masi_fast
from masi_fast import reference

ROOT = Path(__file__).resolve().parents[1]
SIGN = {"-": -1, "0": 0, "+": 1}


def test_encode_pair_example(tmp_path):
    res = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "encode_pair.py")],
        capture_output=True,
        text=True,
        cwd=tmp_path,  # the default file is found from the script, not the working folder
        check=True,
    )
    head = re.search(
        r"pedestrians (\d+) \(k\) and (\d+) \(l\), scene steps (\d+)\.\.(\d+)", res.stdout
    )
    assert head, res.stdout
    k_id, l_id, first, last = (int(g) for g in head.groups())
    states = re.findall(r"step +(\d+): \(([-0+]{4})\)  index +(\d+)", res.stdout)
    assert len(states) == last - first == 12
    scene = masi_fast.load_ethucy(ROOT / "tests" / "data" / "ethucy" / "biwi_eth_excerpt.txt")
    cols = [scene.ids.tolist().index(str(i)) for i in (k_id, l_id)]
    want = reference.encode_qtc(scene.tracks[first : last + 1][:, cols], "c1")[:, 0, 1]
    for step, text, index in states:
        got = np.array([SIGN[c] for c in text])
        np.testing.assert_array_equal(got, want[int(step)])
        assert int(index) == int(reference.qtc_index(got))
    # An encounter: they first approach, then move apart.
    assert states[0][1].startswith("--") and states[-1][1].startswith("++")
