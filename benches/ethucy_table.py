"""The README's ETH/UCY table, made from the run directories of ``configs/ethucy_*.toml``.

    for s in eth hotel univ zara1 zara2; do
        masi run -c configs/ethucy_$s.toml -o runs/ethucy_$s
    done
    python benches/ethucy_table.py runs/ethucy_eth runs/ethucy_hotel runs/ethucy_univ \\
        runs/ethucy_zara1 runs/ethucy_zara2

For every split and radius it prints each learned framework beside its baseline (test split,
μ of d_QTC; ego ADE/FDE in metres), the better of each pair in bold, the run's wall time
(``timing.json``), then the average over the splits and the number of splits won.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

PAIRS = (
    ("ts,1", "cv,1", "d_qtc_mean"),
    ("ts,2", "cv,2", "d_qtc_mean"),
    ("QTC-4", "persist,1", "d_qtc_mean"),
    ("QTC-6", "persist,2", "d_qtc_mean"),
    ("ts,1", "cv,1", "ade_ego"),
    ("ts,1", "cv,1", "fde_ego"),
)
HEADER = (
    "| split | R | ts,1 / cv,1 | ts,2 / cv,2 | QTC-4 / persist,1 | QTC-6 / persist,2 | "
    "ego ADE ts / cv | ego FDE ts / cv | wall time |"
)


def _entries(run: Path) -> dict[tuple[str, float], dict]:
    """The test entries of a run by (framework, R): its configs have one T_f, and a run of
    several is refused (one entry would silently replace another)."""
    data = json.loads((run / "metrics.json").read_text())
    split = [e for e in data["results"] if e.get("test_on", "split") == "split"]
    horizons = sorted({float(e["horizon_s"]) for e in split})
    if len(horizons) > 1:
        raise SystemExit(f"{run}: several T_f ({horizons}); this table takes runs of one")
    return {(e["framework"], float(e["radius_m"])): e for e in split}


def _pair(a: float | None, b: float | None) -> str:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return "–"
    left, right = f"{a:.3f}", f"{b:.3f}"
    if a < b:
        left = f"**{left}**"
    elif b < a:
        right = f"**{right}**"
    return f"{left} / {right}"


def table(runs: list[Path]) -> str:
    rows = [HEADER, "|" + "---|" * 9]
    radii = sorted({r for run in runs for (_, r) in _entries(run)})
    sums: dict[tuple, list[tuple[float, float]]] = {}
    for run in runs:
        entries = _entries(run)
        timing = run / "timing.json"
        wall = json.loads(timing.read_text())["total_s"] if timing.is_file() else None
        for radius in radii:
            cells = []
            for model, base, key in PAIRS:
                a = entries.get((model, radius), {}).get(key)
                b = entries.get((base, radius), {}).get(key)
                cells.append(_pair(a, b))
                if a is not None and b is not None:
                    sums.setdefault((radius, model, base, key), []).append((a, b))
            split = run.name.removeprefix("ethucy_")
            when = f"{wall / 60:.1f} min" if wall and radius == radii[0] else ""
            rows.append(f"| {split} | {radius:g} m | " + " | ".join(cells) + f" | {when} |")
    for radius in radii:
        means, wins = [], []
        for model, base, key in PAIRS:
            pairs = sums.get((radius, model, base, key), [])
            if not pairs:
                means.append("–")
                wins.append("–")
                continue
            a = sum(p[0] for p in pairs) / len(pairs)
            b = sum(p[1] for p in pairs) / len(pairs)
            means.append(_pair(a, b))
            wins.append(f"{sum(p[0] < p[1] for p in pairs)} of {len(pairs)}")
        rows.append(f"| **average** | {radius:g} m | " + " | ".join(means) + " | |")
        rows.append(f"| splits won | {radius:g} m | " + " | ".join(wins) + " | |")
    return "\n".join(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="run directories (masi run --out)")
    args = p.parse_args()
    print(table(args.runs))


if __name__ == "__main__":
    main()
