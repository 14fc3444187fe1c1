"""``masi run`` / ``masi demo``: the four steps in a row, the table printed at the end."""

from __future__ import annotations

import time
from pathlib import Path

from .evaluation import evaluate
from .preprocessing import preprocess
from .reporting import report
from .training import check_device, train


def run_all(cfg: dict, out: Path) -> Path:
    """preprocess, train, evaluate, report; prints the table at the end."""
    from ..report import markdown_table

    out = Path(out)
    t0 = time.perf_counter()
    print(f"masi: {cfg['name']} -> {out}")
    check_device(cfg)  # before the preprocessing, not after it
    print("[1/4] preprocess")
    preprocess(cfg, out)
    print("[2/4] train")
    train(cfg, out)
    print("[3/4] evaluate")
    results = evaluate(cfg, out)
    print("[4/4] report")
    path = report(cfg, out)
    print()
    print(markdown_table(results, paper_table=cfg["report"]["paper_table"]))
    print(f"report: {path}  ({time.perf_counter() - t0:.0f} s)")
    print(
        "scale up: a longer, busier scene and the paper's budgets with "
        "'masi demo --config configs/cafe_demo_full.toml' (or edit "
        f"{out / 'config.toml'} and run 'masi run --config FILE --out DIR')"
    )
    return path
