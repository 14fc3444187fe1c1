"""What ``masi replay`` checks of its ``--model`` options before any work, so that its errors
name the flags (--radius, --fps) rather than :meth:`Predictor.load`'s arguments."""

from __future__ import annotations

import argparse

from ..pretrained import resolve
from ..rundir import RunDir
from ..stream.runs import checkpoint_in_run


def check_model_options(args: argparse.Namespace) -> None:
    """``--radius`` and ``--fps`` as ``masi replay --model`` takes them, refused by their flag
    names: a bare checkpoint needs both; a run's models (a run directory, a shipped set or a
    checkpoint inside a run) predict at the run's rate, which --fps would re-time."""
    if args.model == "cv":
        return  # online() asks for --fps and --radius by these names
    path = resolve(args.model)
    if path.is_file():
        found = checkpoint_in_run(path, None)
        record = None if found is None else found[2]
        missing = [f for f, v in (("--radius", args.radius), ("--fps", args.fps)) if v is None]
        if record is None and missing:
            raise ValueError(
                f"--model {args.model} is a checkpoint outside a run directory: give "
                f"{' and '.join(missing)} (the cluster radius in m and the frame rate it was "
                "trained with)"
            )
    else:  # a run directory or a shipped set; anything else online() refuses
        record = RunDir(path).preprocess_record() if path.is_dir() else None
    if record is not None and args.fps is not None:
        raise ValueError(
            f"--fps applies only to --model cv or a bare checkpoint; the models of a run (here "
            f"{args.model}) predict at its own rate ({float(record['fps']):g} fps; the scene is "
            "resampled to it): leave --fps out"
        )


__all__ = ["check_model_options"]
