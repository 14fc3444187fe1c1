"""The README's domain-shift table (Table II's layout) for the ETH/UCY leave-one-out splits.

    for s in eth hotel univ zara1 zara2; do
        masi run -c configs/shift_ethucy_$s.toml -o runs/shift_ethucy_$s
    done
    python benches/shift_table.py runs/shift_ethucy_{eth,hotel,univ,zara1,zara2}

At one radius (``--radius``, Table II's 1.2 m by default), each run trains on the other
scenes (their first 80 % in time; 10 % validation) and is tested twice: on those scenes' last
10 % (in domain, Table II's first column) and on the held-out scene whole (the shift, its
second). Per split, horizon and test set it prints μ(d_QTC) of each learned framework beside
its baseline (the better in bold), the ego's ADE, which start each model kept, and the ratio
shift / in domain of F^ts,1 (the paper's "transfers with a 12.2 % decrease ... in mean loss");
then, per framework and test set, the cells won.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import ethucy_table
from ethucy_table import _pair

#: μ(d_QTC) of the four frameworks and the ego's ADE (the LOO table's columns but FDE).
PAIRS = ethucy_table.PAIRS[:5]
MODELS = ("QTC-4", "QTC-6", "ts,1")
WHERE = {"split": "in domain (10 %)", "shift": "held out (100 %)"}
HEADER = (
    "| held out | T_f | test | ts,1 / cv,1 | ts,2 / cv,2 | QTC-4 / persist,1 | "
    "QTC-6 / persist,2 | ego ADE ts / cv (m) | ts,1 shift / in domain | kept QTC-4, QTC-6, ts |"
)


def _entries(run: Path, radius: float) -> dict[tuple[str, float, str], dict]:
    data = json.loads((run / "metrics.json").read_text())
    return {
        (e["framework"], float(e["horizon_s"]), e.get("test_on", "split")): e
        for e in data["results"]
        if abs(float(e["radius_m"]) - radius) < 1e-9
    }


def _split_name(run: Path) -> str:
    return run.name.removeprefix("shift_ethucy_")


def table(runs: list[Path], radius: float = 1.2) -> str:
    rows = [HEADER, "|" + "---|" * 10]
    won: dict[tuple[str, str], list[bool]] = {}
    for run in runs:
        entries = _entries(run, radius)
        horizons = sorted({h for (_, h, _) in entries})
        for h in horizons:
            for test_on in ("split", "shift"):
                cells = []
                for model, base, key in PAIRS:
                    a = entries.get((model, h, test_on), {}).get(key)
                    b = entries.get((base, h, test_on), {}).get(key)
                    cells.append(_pair(a, b))
                    if key == "d_qtc_mean" and a is not None and b is not None:
                        won.setdefault((model, test_on), []).append(a < b)
                ratio = ""
                if test_on == "shift":
                    inside = entries.get(("ts,1", h, "split"), {}).get("d_qtc_mean")
                    out = entries.get(("ts,1", h, "shift"), {}).get("d_qtc_mean")
                    if inside and out is not None:
                        ratio = f"{out / inside:.2f}"
                kept = ", ".join(
                    str(entries.get((m, h, test_on), {}).get("kept", "–")) for m in MODELS
                )
                rows.append(
                    f"| {_split_name(run)} | {h:g} s | {WHERE[test_on]} | "
                    + " | ".join(cells)
                    + f" | {ratio} | {kept} |"
                )
    lines = [
        f"{model} below {base}: "
        + ", ".join(
            f"{WHERE[t]} {sum(won.get((model, t), []))} of {len(won.get((model, t), []))}"
            for t in ("split", "shift")
        )
        for model, base, key in PAIRS
        if key == "d_qtc_mean"
    ]
    return "\n".join(rows) + "\n\n" + "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="run directories of shift_ethucy_*.toml")
    p.add_argument("--radius", type=float, default=1.2, help="R in metres (Table II's: 1.2)")
    args = p.parse_args()
    print(table(args.runs, args.radius))


if __name__ == "__main__":
    main()
