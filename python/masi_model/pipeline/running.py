"""``masi run`` / ``masi demo``: the four steps in a row, the table printed at the end."""

from __future__ import annotations

import time
from pathlib import Path

from masi_fast.atomic import write_json

from ..config import RunConfig
from .evaluation import evaluate
from .preprocessing import preprocess
from .reporting import report
from .training import check_device, init_root, train


def run_all(cfg: RunConfig, out: Path) -> Path:
    """preprocess, train, evaluate, report; prints the table at the end."""
    from ..evaluation.results import markdown_table

    out = Path(out)
    t0 = time.perf_counter()
    print(f"masi: {cfg.name} -> {out}")
    check_device(cfg)  # before the preprocessing, not after it
    if cfg.train.init:
        init_root(cfg)
    seconds: dict[str, float] = {}
    for i, (name, step) in enumerate(
        (("preprocess", preprocess), ("train", train), ("evaluate", evaluate)), 1
    ):
        print(f"[{i}/4] {name}")
        start = time.perf_counter()
        results = step(cfg, out)
        seconds[f"{name}_s"] = time.perf_counter() - start
    print("[4/4] report")
    start = time.perf_counter()
    path = report(cfg, out)
    seconds["report_s"] = time.perf_counter() - start
    seconds["total_s"] = time.perf_counter() - t0
    write_json(out / "timing.json", seconds)
    write_json(out / "environment.json", environment())
    print()
    print(markdown_table(results, paper_table=cfg.report.paper_table))
    print(f"report: {path}  ({seconds['total_s']:.0f} s)")
    print(next_steps(cfg, out))
    return path


def environment() -> dict[str, str]:
    """The versions a run was made with (bit-for-bit reproduction needs the same torch)."""
    import platform

    import numpy
    import torch

    import masi_fast

    return {
        "python": platform.python_version(),
        "torch": torch.__version__.split("+")[0],
        "numpy": numpy.__version__,
        "masi_fast": getattr(masi_fast, "__version__", "unknown"),
        "machine": platform.machine(),
    }


def next_steps(cfg: RunConfig, out: Path) -> str:
    """The closing hint of a run: how to scale it up."""
    if cfg.scene.source == "simulate":
        return (
            "scale up: a longer, busier scene and larger budgets with "
            "'masi demo --config configs/cafe_demo_full.toml' (or edit "
            f"{out / 'config.toml'} and run 'masi run --config FILE --out DIR')"
        )
    other = "masi" if cfg.train.preset == "paper" else "paper"
    return (
        f"next: edit {out / 'config.toml'} (e.g. train.epochs, train.hidden, or train.preset = "
        f"\"{other}\" for {other}'s settings) and run 'masi run --config FILE --out NEW_DIR'"
    )
