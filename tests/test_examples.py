"""The README's base-install example runs from a checkout alone (the shipped ETH/UCY excerpt)
and prints the states of the plain-Python reference."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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


def test_ros2_bridge_drives_masi_stream(quick_demo, one_torch_thread):
    """The ROS 2 example's bridge (its ROS-free part) drives a real ``masi stream`` process
    with a recorded scene: one answer per frame, the in-process predictor's predictions."""
    import importlib.util

    from masi_model.stream import Predictor

    spec = importlib.util.spec_from_file_location(
        "ros2_bridge", ROOT / "examples" / "ros2_bridge.py"
    )
    bridge = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bridge)
    scene = masi_fast.Scene.load(quick_demo / "scenes" / "all_0.npz")
    movers = scene.kinds != "object"
    p = Predictor.load(quick_demo)
    command = [sys.executable, "-m", "masi_model.cli"]
    with bridge.MasiStream(["--model", str(quick_demo)], command) as stream:
        for f in range(300, 320):
            here = movers & ~np.isnan(scene.tracks[f, :, 0])
            people = [(i, x, y) for i, (x, y) in zip(scene.ids[here], scene.tracks[f, here])]
            t = float(scene.timestamps[f])
            answer = stream.send(bridge.frame(t, people))
            want = p.update(t, [i for i, _, _ in people], scene.tracks[f, here]).record()
            assert answer["egos"] == json.loads(json.dumps(want["egos"]))
        assert "repeats" in stream.send(bridge.frame(t, people))["error"]
    assert want["egos"], "no ego in 1.3 s of the café"
    assert bridge.yaw(0.0, 0.0, np.sin(0.3), np.cos(0.3)) == pytest.approx(0.6)
    local = bridge.frame(1.0, [("a", 1.0, 0.0)], (2.0, 3.0, 0.5), local=True)
    assert local == {"t": 1.0, "agents": [{"id": "a", "x": 1.0, "y": 0.0}], "pose": [2.0, 3.0, 0.5]}


def test_ros2_bridge_says_when_masi_stream_has_exited():
    """A child that has exited (a bad --model, a Ctrl-C) is a RuntimeError naming its code,
    not a BrokenPipeError, and closing it does not raise (it hid the first error)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "ros2_bridge", ROOT / "examples" / "ros2_bridge.py"
    )
    bridge = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bridge)
    stream = bridge.MasiStream([], [sys.executable, "-c", "import sys; sys.exit(3)"])
    stream.proc.wait(timeout=30)
    with pytest.raises(RuntimeError, match=r"masi stream exited \(code 3\)"):
        for _ in range(3):  # the first writes may still land in the pipe's buffer
            stream.send(bridge.frame(0.0, [("a", 0.0, 0.0)]))
    stream.close()
