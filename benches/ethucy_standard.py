"""masi's F^ts on the standard ETH/UCY protocol, beside the published deterministic numbers.

    for s in eth hotel univ zara1 zara2; do
        masi run -c configs/ethucy_$s.toml -o runs/ethucy_$s
    done
    python benches/ethucy_standard.py runs/ethucy_eth runs/ethucy_hotel runs/ethucy_univ \\
        runs/ethucy_zara1 runs/ethucy_zara2

The protocol: leave one scene out, observe 8 steps (3.2 s) and predict 12 (4.8 s) at 2.5 fps,
one sample per pedestrian fully present over the 20 frames and per start frame (the Social-GAN
windows), one deterministic prediction, ADE / FDE in metres per split and averaged. masi's test
samples of those runs are exactly these windows (a sample is an ego present at every step of
its window, every start: ``samples.stride = 1``), so the ego's ADE / FDE in each run's
``metrics.json`` (the whole test scene: ``evaluate.max_samples = 0``) are the protocol's numbers,
for F^ts and for constant velocity on the same windows. One row per radius R (the members the
network reads).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")

#: Published deterministic results on this protocol (ADE / FDE per split, then the average).
PUBLISHED = {
    "constant velocity (published)": (None, (0.52, 1.14)),
    "Trajectron++ (most likely)": (None, (0.52, 1.11)),
    "EigenTrajectory": (None, (0.53, 1.13)),
    "SingularTrajectory": (
        ((0.72, 1.23), (0.27, 0.50), (0.57, 1.12), (0.44, 0.93), (0.35, 0.73)),
        (0.47, 0.90),
    ),
}


def _split(run: Path) -> str:
    """The split a run directory holds (its name ends with it, as ``runs/ethucy_<split>``)."""
    for s in SPLITS:
        if run.name.endswith(s):
            return s
    raise SystemExit(f"{run}: cannot tell the split from its name (runs/ethucy_<split>)")


def _errors(run: Path, name: str, radius: float) -> tuple[float, float, int]:
    data = json.loads((run / "metrics.json").read_text())
    for e in data["results"]:
        if (
            e["framework"] == name
            and abs(float(e["radius_m"]) - radius) < 1e-9
            and abs(float(e["horizon_s"]) - 4.8) < 1e-9
            and e.get("test_on", "split") == "split"
        ):
            return float(e["ade_ego"]), float(e["fde_ego"]), int(e["samples"])
    raise SystemExit(f"{run}: no {name} entry at R = {radius} m, T_f = 4.8 s")


def table(runs: list[Path]) -> str:
    by_split = {_split(r): r for r in runs}
    missing = [s for s in SPLITS if s not in by_split]
    if missing:
        raise SystemExit(f"runs of every split needed; missing: {', '.join(missing)}")
    head = "| method | " + " | ".join(SPLITS) + " | average |"
    rows = [head, "|" + "---|" * (len(SPLITS) + 2)]
    for name, (per, avg) in PUBLISHED.items():
        cells = [f"{a:.2f} / {f:.2f}" for a, f in per] if per else ["–"] * len(SPLITS)
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {avg[0]:.2f} / {avg[1]:.2f} |")
    for radius in (1.2, 3.7):
        for label, name in (("masi F^ts", "ts,1"), ("constant velocity (masi's windows)", "cv,1")):
            got = [_errors(by_split[s], name, radius) for s in SPLITS]
            cells = [f"{a:.3f} / {f:.3f}" for a, f, _ in got]
            ade = sum(a for a, _, _ in got) / len(got)
            fde = sum(f for _, f, _ in got) / len(got)
            rows.append(
                f"| {label}, R = {radius:g} m | "
                + " | ".join(cells)
                + f" | {ade:.3f} / {fde:.3f} |"
            )
    samples = [_errors(by_split[s], "ts,1", 1.2)[2] for s in SPLITS]
    rows.append("")
    rows.append("test windows per split: " + ", ".join(f"{s} {n}" for s, n in zip(SPLITS, samples)))
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="runs/ethucy_<split> directories")
    print(table(ap.parse_args().runs))


if __name__ == "__main__":
    main()
