"""The bodies of the ``masi stream`` and ``masi replay`` commands: the predictor that
``--model`` and its options name, fed by stdin's JSON-lines frames or by a recorded scene."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _predictor(args: argparse.Namespace, **options: object) -> object:
    """The predictor ``--model`` and its options name."""
    import torch

    from .stream import Predictor

    if args.threads < 1:
        raise ValueError(f"--threads must be >= 1, got {args.threads}")
    torch.set_num_threads(args.threads)
    if args.model == "cv":
        if args.fps is None or args.radius is None:
            raise ValueError("--model cv needs --fps and --radius (no run to read them from)")
        return Predictor.constant_velocity(
            fps=args.fps,
            radius=args.radius,
            horizon_s=3.2 if args.horizon is None else args.horizon,
            **options,
        )
    return Predictor.load(
        args.model,
        framework=args.framework,
        radius=args.radius,
        horizon_s=args.horizon,
        fps=args.fps,
        **options,
    )


def _largest_radius(run_dir: Path) -> float | None:
    from .rundir import RunDir

    record = RunDir(run_dir).preprocess_record()
    radii = [float(e["radius_m"]) for e in (record or {}).get("experiments", [])]
    return max(radii) if radii else None


def online(args: argparse.Namespace) -> int:
    """``masi stream`` (JSON-lines frames in, predictions out) and ``masi replay``."""
    from . import require_torch

    require_torch()
    if args.command == "replay":
        from .pipeline.scenes import load_scene_file
        from .replay.animation import cv_beside, replay

        scene = load_scene_file(args.scene)
        from .pretrained import resolve

        run_dir = resolve(args.model)
        if args.radius is None and run_dir.is_dir():
            args.radius = _largest_radius(run_dir)  # the bigger clusters show more
        models = [_predictor(args)]
        if models[0].framework != "cv":  # a checkpoint has no cv of its own: its window's
            cv = argparse.Namespace(**{**vars(args), "framework": "cv"})
            models.append(cv_beside(models[0]) if run_dir.is_file() else _predictor(cv))
        out = replay(
            scene,
            models,
            args.out,
            ego=args.ego,
            start_s=args.start,
            duration_s=args.duration,
            every=args.every,
        )
        print(f"replay: {out.path} ({out.frames} frames, ego {out.ego})", file=sys.stderr)
        return 0
    from .stream import stream_lines

    predictor = _predictor(args, egos=args.egos, max_gap_s=args.max_gap)
    print(f"stream: {predictor!r}; reading frames on stdin", file=sys.stderr)
    stream_lines(predictor, sys.stdin, sys.stdout, strict=args.strict)
    return 0
