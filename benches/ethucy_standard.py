"""masi's F^ts on the standard ETH/UCY protocol, beside the published deterministic numbers.

    for s in eth hotel univ zara1 zara2; do
        masi run -c configs/ethucy_$s.toml -o runs/ethucy_$s
    done
    python benches/ethucy_standard.py runs/ethucy_eth runs/ethucy_hotel runs/ethucy_univ \\
        runs/ethucy_zara1 runs/ethucy_zara2

The protocol: leave one scene out, observe 8 steps (3.2 s) and predict 12 (4.8 s) at 2.5 fps,
one sample per pedestrian fully present over the 20 frames and per start frame, one
deterministic prediction, ADE / FDE in metres per split and averaged. masi's test samples of
those runs are these windows (a sample is an ego present at every step of its window, every
start: ``samples.stride = 1``), so the ego's ADE / FDE in each run's ``metrics.json`` (the
whole test scene: ``evaluate.max_samples = 0``) are masi's numbers, for F^ts and constant
velocity on the same windows. The Social-GAN loader the published rows use (SingularTrajectory
and its lineage) also drops the windows with a single fully present pedestrian (``num_peds >
min_ped = 1``): ``--social-gan`` scores each run's F^ts model again on those windows only
(constant velocity beside it: 0.520 / 1.141 on average, the published 0.52 / 1.14). One row
per radius R (the members the network reads).
"""

from __future__ import annotations

import argparse
import json
import math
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


def social_gan_errors(
    run: Path, radius: float, horizon_s: float = 4.8
) -> dict[str, tuple[float, float, int]]:
    """ADE / FDE of the ego by F^ts ("ts,1") and constant velocity ("cv,1") over the test
    windows of ``run`` that hold more than one fully present pedestrian (the Social-GAN
    loader's ``min_ped``): a window's pedestrians are its samples (each ego present over it)."""
    import numpy as np

    from masi_model import config
    from masi_model.evaluation.baselines import ConstantVelocity
    from masi_model.evaluation.own_frame import window_ids
    from masi_model.evaluation.scoring import predict
    from masi_model.pipeline.datasets import datasets
    from masi_model.pipeline.experiments import planned
    from masi_model.rundir import RunDir

    cfg = config.load(run / "config.toml")
    rd = RunDir(run)
    roles = rd.load_scenes(cfg)
    exp = next(
        (
            e
            for e in planned(cfg, roles, rd.preprocess_record())
            if e.framework == "ts"
            and math.isclose(e.radius, radius)
            and math.isclose(e.horizon_s, horizon_s)
        ),
        None,
    )
    if exp is None:
        raise SystemExit(f"{run}: no F^ts experiment at R = {radius:g} m, T_f = {horizon_s:g} s")
    ds = datasets(cfg, roles, exp)["test"]
    win = window_ids(ds)
    group = win.part * (int(win.start.max()) + 1) + win.start
    _, inverse, counts = np.unique(group, return_inverse=True, return_counts=True)
    keep = counts[inverse] > 1
    out = {}
    for name, who in (("ts,1", rd.load_model(cfg, exp.key)), ("cv,1", ConstantVelocity())):
        got = predict(who, ds)
        err = np.linalg.norm(got["pred_coords"][:, :, 0] - got["true_coords"][:, :, 0], axis=-1)
        out[name] = (float(err[keep].mean()), float(err[keep, -1].mean()), int(keep.sum()))
    return out


def table(runs: list[Path], social_gan: bool = False) -> str:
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
    if social_gan:
        for radius in (1.2, 3.7):
            got = {s: social_gan_errors(by_split[s], radius) for s in SPLITS}
            for label, name in (("masi F^ts", "ts,1"), ("constant velocity", "cv,1")):
                per = [got[s][name] for s in SPLITS]
                cells = [f"{a:.3f} / {f:.3f}" for a, f, _ in per]
                ade, fde = (sum(v[i] for v in per) / len(per) for i in (0, 1))
                rows.append(
                    f"| {label}, R = {radius:g} m, Social-GAN windows (> 1 pedestrian) | "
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
    ap.add_argument(
        "--social-gan",
        action="store_true",
        help="also score on the windows with more than one pedestrian (the published rows')",
    )
    args = ap.parse_args()
    print(table(args.runs, args.social_gan))


if __name__ == "__main__":
    main()
