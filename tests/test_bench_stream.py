"""The stream bench's kernel-alone rows: the Rust kernel timed on each count's last frame
batch, one row per Rust predictor for every agent, the batch's sample count beside it."""

from __future__ import annotations

import re
import sys

import pytest

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_kernel_alone_times_each_rust_predictor_on_its_last_batch(load_bench, monkeypatch, capsys):
    bench = load_bench("bench_stream")
    argv = ["bench_stream.py", "--agents", "6", "--frames", "3", "--warmup", "8"]
    monkeypatch.setattr(sys, "argv", [*argv, "--qtc6", "--kernel", "4"])
    bench.main()
    out = capsys.readouterr().out
    rows = re.findall(r"^\s+(.+?) +([0-9.]+)ms +([0-9.]+)ms +\((\d+) samples\)$", out, re.M)
    assert [r[0] for r in rows] == ["ts rust", "QTC-6 rust"]
    for _, p10, median, samples in rows:
        assert 0 < float(p10) <= float(median)
        assert 1 <= int(samples) <= 6  # one sample per ego of the last frame


def test_kernel_calls_must_not_be_negative(load_bench, monkeypatch, capsys):
    bench = load_bench("bench_stream")
    monkeypatch.setattr(sys, "argv", ["bench_stream.py", "--kernel", "-1"])
    with pytest.raises(SystemExit):
        bench.main()
    assert "--kernel must be a number of calls >= 0, got -1" in capsys.readouterr().err


def test_narrow_adds_rust_rows_at_the_lower_level(load_bench, monkeypatch, capsys):
    import masi_fast.darnn

    bench = load_bench("bench_stream")
    argv = ["bench_stream.py", "--agents", "6", "--frames", "3", "--warmup", "4"]
    monkeypatch.setattr(sys, "argv", [*argv, "--narrow", "plain", "--kernel", "2"])
    try:
        bench.main()
    finally:
        masi_fast.darnn.limit_instruction_set("avx512")
    out = capsys.readouterr().out
    names = re.findall(r"^\s*(.+?) +[0-9.]+ms +[0-9.]+ms +[0-9.]+ms", out, re.M)
    assert "ts rust plain" in names and "ts rust plain, 1 ego" in names and "ts rust" in names
    assert "of the Rust and constant-velocity rows" in out
    # the kernel alone at both levels
    kernel = re.findall(r"^\s+(.+?) +[0-9.]+ms +[0-9.]+ms +\(\d+ samples\)$", out, re.M)
    assert kernel == ["ts rust", "ts rust plain"]
