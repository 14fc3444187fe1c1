"""Package a finished run as a pretrained set shipped in masi (``pretrained:<name>``).

    masi run --config configs/pretrain_ethucy.toml --out runs/pretrain_ethucy
    python benches/package_pretrained.py runs/pretrain_ethucy --name ethucy

Writes ``python/masi_model/pretrained/<name>/`` (the run's config, preprocess record, every
experiment's ``best.pt`` without optimizer state, training summaries, ``card.json`` with the
sha256 of every file, ``card.md``), replacing an older set of that name in one step.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

from masi_model.pretrained import ROOT, card_markdown, package

INFO = {
    "ethucy": {
        "summary": (
            "F^QTC-4, F^QTC-6 and F^ts for R 1.2 and 3.7 m, T_h 3.2 s, T_f 4.8 s at 2.5 fps "
            "(ETH/UCY's rate; the stream resamples a faster tracker to it), n* 8"
        ),
        "data": (
            "the eight ETH/UCY sequences (biwi_eth, biwi_hotel, students001, students003, "
            "uni_examples, crowds_zara01/02/03; Trajectron++'s copy), each split in time: first "
            "80 % training, next 10 % validation (model selection), last 10 % test (the card's "
            "test numbers)"
        ),
        "licence": (
            "ETH (Pellegrini et al., ICCV 2009): no licence given; UCY (Lerner et al., "
            "Eurographics 2007): credit the original authors; copied from the MIT-licensed "
            "Trajectron++ repository. Credit both wherever results of these models are shown"
        ),
        "settings": "masi's settings (train.preset = 'masi'), 6 epochs, seed 0, 2 torch threads",
    }
}


def _trained_with(run: Path) -> str:
    """The torch version in the run's environment.json (``masi run`` writes it), else this
    environment's (a run made before that file existed: package it where it was trained)."""
    import json

    env = run / "environment.json"
    if env.is_file():
        return str(json.loads(env.read_text())["torch"])
    return __import__("torch").__version__.split("+")[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a finished run directory (masi run)")
    ap.add_argument("--name", default="ethucy", help="the set's name (pretrained:<name>)")
    ap.add_argument("--dest", type=Path, default=ROOT, help="where sets live (the package)")
    ap.add_argument("--commit", help="the commit the run was trained at (default: HEAD)")
    ap.add_argument(
        "--torch",
        help="the torch version the run was trained with (default: the run's environment.json, "
        "else this environment's)",
    )
    args = ap.parse_args()
    commit = (
        args.commit
        or subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
        ).stdout.strip()
    )
    info = {
        **INFO.get(args.name, {}),
        "command": f"masi run --config configs/pretrain_{args.name}.toml --out {args.run}",
        "commit": commit or "unknown",
        # bit for bit needs the same torch (its kernels' rounding changes between versions)
        "torch": args.torch or _trained_with(args.run),
    }
    out = package(args.run, args.name, info, args.dest)
    print(card_markdown(__import__("json").loads((out / "card.json").read_text())))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
