"""The ``masi`` command: the paper's experiments end to end, and small tools around them.

``masi demo`` runs everything on the built-in simulated café; ``masi preprocess/train/evaluate/
report`` run the same steps one by one from a TOML config; ``masi encode`` and ``masi simulate``
only need the base install (no torch).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

import masi_fast

from .frameworks import PREDICTORS, predictor_name

EPILOG_CONFIG = (
    "Configs for the paper's experiments ship in the repository's configs/ folder "
    "(cafe_table1.toml, poster_domain_shift.toml, ethucy_*.toml); every key has a default "
    "(see masi_model/config/defaults.py)."
)


def _add_engine(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine",
        choices=("auto", "rust", "torch"),
        help="the trained network's prediction path: auto (masi_fast's Rust kernel on the "
        "CPU, torch elsewhere; the default, or MASI_ENGINE), rust, or torch (training always "
        "uses torch)",
    )


def _add_run_args(
    p: argparse.ArgumentParser, *, config_required: bool, out_required: bool = True
) -> None:
    _add_engine(p)
    p.add_argument(
        "--config",
        "-c",
        required=config_required,
        help=(
            "TOML config file (the resolved config is saved as <out>/config.toml)"
            + ("" if config_required else "; default: the <out>/config.toml an earlier step saved")
        ),
    )
    p.add_argument("--out", "-o", required=out_required, help="run directory (created if missing)")


def _framework(name: str) -> str:
    try:
        return predictor_name(name)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        "-m",
        required=True,
        help="a run directory, a shipped set 'pretrained:<name>' ('masi pretrained' lists "
        "them), a checkpoint (train/<experiment>/checkpoints/best.pt) or 'cv' (constant "
        "velocity, no model: give --fps and --radius)",
    )
    p.add_argument(
        "--framework",
        type=_framework,
        help=f"which of the run's models: {', '.join(PREDICTORS)} or an alias such as qtc4 "
        "(default: F^ts when trained, else the first); cv and persist are the baselines with "
        "the run's window",
    )
    p.add_argument("--radius", type=float, help="choose the experiment by its R (m)")
    p.add_argument("--horizon", type=float, help="choose the experiment by its T_f (s)")
    p.add_argument("--fps", type=float, help="frame rate: for --model cv or a bare checkpoint")
    p.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1, the steadiest latency)"
    )
    _add_engine(p)


def _add_demo(sub: Any) -> None:
    """The ``masi demo`` command."""
    demo = sub.add_parser(
        "demo",
        help="simulate a café, train the three frameworks, evaluate, write the report",
        description=(
            "The whole pipeline on the built-in simulated café: F^QTC-4, F^QTC-6 and F^ts with "
            "small budgets plus the baselines, the paper's Table I layout and a report. About "
            "5 minutes on 2 quiet CPU cores; --quick about 15 seconds. Scale up with --config "
            "(see configs/cafe_demo_full.toml) or by raising epochs and the scene size."
        ),
    )
    demo.add_argument("--out", "-o", default="runs/demo", help="run directory (default: runs/demo)")
    demo.add_argument("--quick", action="store_true", help="a budget of seconds (smoke test)")
    demo.add_argument(
        "--seed",
        type=int,
        help="seed of the scene and the training, over a --config file's (default: its, or 0)",
    )
    demo.add_argument("--config", "-c", help="TOML overrides of the demo's settings")
    _add_engine(demo)


def _add_encode(sub: Any) -> None:
    """The ``masi encode`` command."""
    enc = sub.add_parser(
        "encode",
        help="QTC of a scene to a file (npz or CSV)",
        description=(
            "Encode every ordered pair of a scene. SCENE is a masi .npz, a CSV "
            "(frame,agent_id,x,y), a TrajNet++ .ndjson or an ETH/UCY .txt. The output suffix "
            "chooses the format: .npz (indices (T, N, N), ids, fps) or .csv (one row per pair "
            "and step where the state is not impossible). With --chains, the QSRlib-style state "
            "chain of every pair goes next to it: OUT.chains.csv for a .csv, OUT.chains.json "
            "for a .npz."
        ),
    )
    enc.add_argument("scene", help="scene file")
    enc.add_argument("output", help="output .npz or .csv")
    enc.add_argument(
        "--variant",
        default="c1",
        choices=masi_fast.VARIANTS,
        help="QTC_B (2 symbols), QTC_C1 (4), QTC_C2 (6) or QTC_BC (C1 within "
        "--distance-threshold, else B); default c1",
    )
    enc.add_argument(
        "--definition",
        default="paper",
        choices=masi_fast.DEFINITIONS,
        help="the paper's q1/q2 rule or STRANDS QSRlib's qtccs (see README); default paper",
    )
    enc.add_argument(
        "--threshold", type=_finite(False, "metres"), default=0.0, help="metres counted as 0"
    )
    enc.add_argument(
        "--distance-threshold",
        type=_finite(False, "metres"),
        default=None,
        help="bc: pairs farther apart than this (metres) get QTC_B (default 1.22, QSRlib's)",
    )
    enc.add_argument(
        "--chains", action="store_true", help="also write the state chain of every pair"
    )
    enc.add_argument(
        "--validate",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="chains: insert the intermediate state of every illegal transition (on by default)",
    )
    enc.add_argument(
        "--no-collapse",
        action="store_true",
        help="chains: keep one state per step instead of merging repeated states",
    )


def _add_stream(sub: Any) -> None:
    """The ``masi stream`` command."""
    stream = sub.add_parser(
        "stream",
        help="online prediction: tracker frames as JSON lines on stdin, predictions on stdout",
        description=(
            'Read one frame per line on stdin, {"t": seconds, "agents": [{"id": .., "x": .., '
            '"y": .., "kind": "person"}], "pose": [x, y, yaw]} ("kind" and "pose" optional; '
            "with a pose, x and y are robot-local), and write one JSON line per frame on "
            'stdout: {"t", "step", "time", "egos": [{"id", "members", "labels", "coords", '
            '"prob"}], "summary", "latency_ms"}. A frame that cannot be used (malformed, a '
            'repeated or earlier "t") gets {"t", "line", "error"} and changes nothing. See '
            "examples/ros2_bridge.py for a ROS 2 node that drives it."
        ),
    )
    _add_model_args(stream)
    stream.add_argument(
        "--egos", nargs="+", metavar="ID", help="predict for these ids only (default: every agent)"
    )
    stream.add_argument(
        "--max-gap",
        type=float,
        default=0.5,
        help="longest gap between two observations of an agent that is interpolated, in "
        "seconds (default 0.5)",
    )
    stream.add_argument(
        "--strict", action="store_true", help="stop at the first frame that cannot be used"
    )


def _every(text: str) -> int:
    """``--every``: an integer >= 1 (argparse names the flag in its error)."""
    try:
        n = int(text)
    except ValueError:
        n = 0  # refused below, with the flag's rule
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return n


def _finite(positive: bool, unit: str = "seconds") -> Any:
    """The type of a flag that is a finite number >= 0 (``positive``: > 0) of ``unit``: its
    error names the flag (``--start``, ``--threshold``), not the function's argument."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan  # refused below, with the flag's rule
        if not math.isfinite(v) or v < 0 or (positive and v == 0):
            least = "> 0" if positive else ">= 0"
            raise argparse.ArgumentTypeError(
                f"must be a finite number of {unit} {least}, got {text}"
            )
        return v

    return parse


def _add_replay(sub: Any) -> None:
    """The ``masi replay`` command."""
    replay = sub.add_parser(
        "replay",
        help="an animation of a scene with one ego's clusters and predictions (gif/mp4/html)",
        description=(
            "Replay a scene frame by frame through the online predictor: agents and key "
            "objects, the radial cluster of one ego, its true and predicted QTC_C1 relations "
            "and the predicted paths of F^ts and constant velocity. The suffix of --out "
            "chooses the format: .gif (matplotlib + Pillow), .mp4 (needs ffmpeg) or .html (a "
            "self-contained player with a time slider)."
        ),
    )
    replay.add_argument("scene", help="scene file (.npz, .csv, .ndjson, .txt)")
    _add_model_args(replay)
    replay.add_argument("--out", "-o", required=True, help="output .gif, .mp4 or .html")
    replay.add_argument(
        "--ego", help="the ego to follow (default: the robot, else the busiest walking agent)"
    )
    replay.add_argument(
        "--start",
        type=_finite(False),
        default=0.0,
        help="seconds from the scene's start (default 0.0)",
    )
    replay.add_argument(
        "--duration", type=_finite(True), default=60.0, help="seconds to replay (default 60.0)"
    )
    replay.add_argument(
        "--every",
        type=_every,
        help="draw every N-th step of the model (default: about 5 pictures a second)",
    )


#: ``masi simulate``'s options: flag, simulate_cafe's argument, type, default, help.
SIMULATE_OPTIONS = (
    ("--seed", "seed", int, 0, "seed"),
    ("--duration", "duration_s", float, 180.0, "seconds"),
    ("--people", "people", int, 40, "people arriving"),
    ("--warmup", "warmup_s", float, 0.0, "seconds simulated before the scene, not in it"),
    ("--arrivals-until", "arrivals_until", float, 0.6, "arrivals over this share of the time"),
)


def _add_simulate(sub: Any) -> None:
    """The ``masi simulate`` command."""
    sim = sub.add_parser(
        "simulate",
        help="simulate the café scene to a .npz file (needs the 'sim' extra)",
        description="Simulate the built-in café with JuPedSim and save it as a masi scene (.npz).",
    )
    sim.add_argument("output", help="output .npz")
    for flag, dest, kind, default, text in SIMULATE_OPTIONS:
        sim.add_argument(flag, dest=dest, type=kind, default=default, help=f"{text} ({default})")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``masi`` (exposed for tests and docs)."""
    parser = argparse.ArgumentParser(
        prog="masi",
        description="Qualitative prediction of multi-agent spatial interactions (QTC).",
        epilog="Run 'masi CMD --help' for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="CMD")

    _add_demo(sub)

    for name, text in (
        ("preprocess", "load the scene(s) and build the radial-cluster samples"),
        ("train", "train the configured frameworks (resumes an interrupted run)"),
        ("evaluate", "score the trained models and the baselines on the test split"),
        ("report", "write report.md and the plots from metrics.json (evaluate writes metrics.csv)"),
    ):
        p = sub.add_parser(name, help=text, description=text + ". " + EPILOG_CONFIG)
        _add_run_args(p, config_required=name == "preprocess", out_required=name != "evaluate")
        if name == "evaluate":
            p.add_argument(
                "--model",
                "-m",
                help="zero-shot instead: score this run directory or shipped set "
                "('pretrained:<name>') on --scene, every window a test window, beside the "
                "baselines (zero_shot.json into --out when given)",
            )
            p.add_argument(
                "--scene", help="with --model: the scene file (.txt, .csv, .ndjson, .npz)"
            )

    run = sub.add_parser(
        "run", help="preprocess, train, evaluate and report in one go", description=EPILOG_CONFIG
    )
    _add_run_args(run, config_required=True)

    _add_encode(sub)
    _add_stream(sub)
    _add_replay(sub)
    _add_simulate(sub)
    pre = sub.add_parser(
        "pretrained",
        help="list the pretrained models shipped with masi (pretrained:<name>)",
        description=(
            "The pretrained sets shipped in the package: each works wherever a run directory "
            "does (masi stream/replay --model pretrained:<name>, train.init). --verify checks "
            "every file against the set's card."
        ),
    )
    pre.add_argument("--verify", action="store_true", help="check the files' sha256")
    return parser


#: Commands whose work is kept when interrupted (a rerun goes on from there).
_RESUMABLE = ("demo", "preprocess", "train", "evaluate", "report", "run")


def _interrupted(command: str) -> str:
    """What Ctrl-C tells the user: a run resumes, the others simply stopped."""
    if command in _RESUMABLE:
        return "interrupted: rerun the same command to resume where it stopped"
    if command == "stream":
        return "interrupted: the stream stopped (every line answered so far was written)"
    return f"interrupted: masi {command} stopped before it finished (nothing half-written)"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``masi`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return _dispatch(args)
    except KeyboardInterrupt:
        print(f"\n{_interrupted(args.command)}", file=sys.stderr)
        return 130
    except (ValueError, TypeError, FileNotFoundError, ImportError, OSError) as exc:
        # Bad input of any kind (masi_fast raises TypeError for wrong dtypes): one clear line.
        if os.environ.get("MASI_DEBUG"):
            raise
        print(f"masi {args.command}: error: {exc}", file=sys.stderr)
        print("(set MASI_DEBUG=1 for the full traceback)", file=sys.stderr)
        return 1


def _dispatch(args: argparse.Namespace) -> int:
    if getattr(args, "engine", None):
        from .model.fast import set_engine

        set_engine(args.engine)
    if args.command == "encode":
        from .pipeline.encoding import encode_scene

        if not args.chains and (args.no_collapse or not args.validate):
            raise ValueError("--no-collapse and --no-validate are for the chains: add --chains")
        if args.distance_threshold is not None and args.variant != "bc":
            raise ValueError(
                f"--distance-threshold is for --variant bc (got --variant {args.variant}): "
                "drop it or add --variant bc"
            )
        distance = args.distance_threshold
        encode_scene(
            args.scene,
            args.output,
            args.variant,
            args.definition,
            args.threshold,
            distance_threshold=masi_fast.BC_DISTANCE_THRESHOLD if distance is None else distance,
            chains=args.chains,
            validate=args.validate,
            collapse=not args.no_collapse,
        )
        return 0
    if args.command == "simulate":
        from .pipeline.scenes import simulate_scene

        simulate_scene(args.output, **{o[1]: getattr(args, o[1]) for o in SIMULATE_OPTIONS})
        return 0
    if args.command in ("stream", "replay"):
        from .online import online

        if args.command == "replay":
            from .replay.command import check_model_options

            check_model_options(args)  # by the flags' names, before the scene is loaded

        return online(args)
    if args.command == "pretrained":
        from .pretrained import listing

        text, intact = listing(args.verify)
        print(text)
        return 0 if intact else 1

    from . import config as cfgmod
    from . import pipeline, require_torch

    require_torch()  # every remaining command trains or loads a model

    if args.command == "demo":
        cfg = pipeline.demo_config(quick=args.quick, seed=args.seed, overrides=args.config)
        pipeline.run_all(cfg, Path(args.out))
        return 0
    if args.command == "evaluate" and (args.model or args.scene):
        from .pipeline.zero_shot import from_cli

        print(from_cli(args.model, args.scene, args.out, args.config))
        return 0
    if args.out is None:
        raise ValueError("--out is required (or --model and --scene for a zero-shot score)")
    out = Path(args.out)
    cfg = cfgmod.load(args.config) if args.config else pipeline.saved_config(out)
    steps = {
        "preprocess": pipeline.preprocess,
        "train": pipeline.train,
        "evaluate": pipeline.evaluate,
        "report": pipeline.report,
        "run": pipeline.run_all,
    }
    steps[args.command](cfg, out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
