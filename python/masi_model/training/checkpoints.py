"""What a training run writes and reads back: checkpoints (atomic, ``weights_only`` loads), the
per-epoch metrics, and the check that a checkpoint may be resumed with a config."""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from masi_fast.atomic import atomic_write, write_json

from ..model.darnn import DARNN
from ..model.devices import resolve_device
from .settings import TrainConfig


class ResumeMismatch(ValueError):
    """A checkpoint written with other training settings than the run that would resume it.

    Attributes:
        path: the checkpoint.
        fields: the :class:`TrainConfig` fields that differ (sorted).
    """

    def __init__(self, path: Path, fields: list[str]) -> None:
        self.path = Path(path)
        self.fields = tuple(fields)
        super().__init__(
            f"{path} was written with a different config ({', '.join(fields)} differ); "
            "use another out_dir or resume=False to start over"
        )


#: The network's sizes that come from the dataset, not from TrainConfig.
_FROM_DATA = ("history", "future", "n_series", "n_classes")


def check_resumable(
    path: Path, checkpoint: dict[str, Any], cfg: TrainConfig, model_args: dict | None = None
) -> None:
    """Refuse (:class:`ResumeMismatch`) to resume ``checkpoint`` with ``cfg`` when they differ
    in anything but the budget-like fields, or its network (``model_args``: T_f and n* come
    from the dataset, and no weight depends on T_f) is not the one ``cfg`` would build."""
    diff = cfg.resume_differences(checkpoint["config"])
    saved = checkpoint.get("model_args") or {}
    if model_args is not None:  # the network's other sizes are cfg's (above)
        now = {k: model_args[k] for k in _FROM_DATA if k in model_args}
        diff += [f"model.{k}" for k, v in now.items() if saved.get(k, v) != v]
    if diff:
        raise ResumeMismatch(path, diff)
    then = checkpoint["config"].get("epochs")
    if cfg.lr_schedule == "cosine" and then is not None and then != cfg.epochs:
        import warnings

        warnings.warn(
            f"{path}: resumed with epochs = {cfg.epochs} (it was trained for {then}) under the "
            "cosine learning-rate schedule, which decays over all the epochs: the rate jumps "
            "to the new schedule's, so this is not the run an uninterrupted "
            f"{cfg.epochs}-epoch training would give",
            stacklevel=3,
        )


def save_checkpoint(path: Path, state: dict[str, Any]) -> Path:
    """Atomically torch.save ``state`` to ``path``."""
    buf = io.BytesIO()
    torch.save(state, buf)
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()), binary=True)


def run_layout(path: Path) -> tuple[Path, Path] | None:
    """(run directory, experiment folder) when ``path`` is a run's checkpoint
    (RUN/train/<key>/checkpoints/<file>.pt), else None: only then is the folder ours to
    name for deletion."""
    up = Path(path).absolute().parents
    if Path(path).suffix == ".pt" and len(up) > 3 and up[0].name == "checkpoints":
        if up[2].name == "train":
            return up[3], up[1]
    return None


class DamagedCheckpoint(ValueError):
    """A file that is not a readable masi checkpoint (truncated, empty, another format).

    Attributes:
        path: the file.
        why: what is wrong with it.
    """

    def __init__(self, path: Path, why: str, setting: str | None = None) -> None:
        self.path, self.why = Path(path), why
        text = f"{path} is damaged or not a masi checkpoint ({why}); it was not loaded"
        layout = run_layout(self.path)
        if layout is None:  # not a run's file: any folder around it may be the user's
            text += " (masi checkpoints are the best.pt / last.pt that 'masi train' writes)"
        else:
            text += (
                f". Retrain it: delete {layout[1]} (the experiment's folder) and run 'masi "
                f"train --out {layout[0]}' again, which trains the missing experiments"
            )
        super().__init__(f"{setting}: {text}" if setting else text)


def load_checkpoint(path: str | os.PathLike, device: str | torch.device = "cpu") -> dict[str, Any]:
    """The checkpoint dict at ``path`` (``torch.load(weights_only=True)``: a pickled object
    is never run). A file that cannot be read as one raises :class:`DamagedCheckpoint`."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no checkpoint at {p}")
    dev = resolve_device(device)
    try:
        ck = torch.load(p, map_location=dev, weights_only=True)
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - torch's errors for a bad file are of any type
        kind = "empty file" if p.stat().st_size == 0 else f"unreadable: {type(exc).__name__}"
        raise DamagedCheckpoint(p, kind) from None
    missing = [k for k in ("model", "model_args") if not isinstance(ck, dict) or k not in ck]
    if missing:
        raise DamagedCheckpoint(p, f"no {' and no '.join(missing)} entry")
    return ck


#: Every entry that resuming reads from last.pt (:meth:`Progress.resumed`, the states).
RESUME_KEYS = (
    *("model", "model_args", "optimizer", "config", "epoch", "history", "best_val"),
    *("best_epoch", "bad_epochs", "train_time_s", "stopped"),
)


def load_last(
    path: Path, cfg: TrainConfig, device: str | torch.device = "cpu"
) -> tuple[dict[str, Any], Progress]:
    """``last.pt`` and its :class:`Progress` under ``cfg``. Refused: a file without an entry
    that resuming reads (:class:`DamagedCheckpoint`; a best.pt copied over it has no
    optimizer), or whose best.pt is gone (FileNotFoundError: last.pt holds the last epoch's
    weights, not the kept ones, so a resumed run would keep none or the wrong ones)."""
    ck = load_checkpoint(path, device)
    missing = [k for k in RESUME_KEYS if k not in ck]
    if missing:
        raise DamagedCheckpoint(path, f"not a resumable last.pt: no {', '.join(missing)} entry")
    try:
        if not isinstance(ck["config"], dict) or not isinstance(ck["optimizer"], dict):
            raise TypeError("its config or optimizer is not a dict")
        progress = Progress.resumed(ck, cfg)
    except (TypeError, ValueError) as exc:
        raise DamagedCheckpoint(path, f"not a resumable last.pt: {exc}") from None
    best = Path(path).parent / "best.pt"
    # a best epoch (or the untrained candidates of select = "metric") means best.pt was written
    if (progress.best_epoch >= 0 or progress.start_parts is not None) and not best.is_file():
        layout = run_layout(best)
        how = (
            "train into a new out_dir, or pass resume=False to start this training over"
            if layout is None
            else f"delete {layout[1]} (the experiment's folder) and run 'masi train --out "
            f"{layout[0]}' again, which trains the missing experiments"
        )
        raise FileNotFoundError(
            f"{best} is missing, but {path} says it was written: it held the kept weights, "
            f"which last.pt cannot give back. To retrain, {how}"
        )
    return ck, progress


def resume_into(
    path: Path, cfg: TrainConfig, model: DARNN, opt: torch.optim.Optimizer, device: Any
) -> Progress:
    """Load ``last.pt`` (:func:`load_last`, checked against ``cfg``) into ``model`` and
    ``opt``; the progress it holds."""
    ck, progress = load_last(path, cfg, device)
    check_resumable(path, ck, cfg, model.init_args)
    try:
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise DamagedCheckpoint(path, f"its states do not fit its model: {exc}") from None
    return progress


def load_model(path: str | os.PathLike, device: str | torch.device = "cpu") -> DARNN:
    """Rebuild the DA-RNN saved in a checkpoint (``best.pt`` / ``last.pt``), in eval mode."""
    ck = load_checkpoint(path, device)
    try:
        model = DARNN(**ck["model_args"])
        model.load_state_dict(ck["model"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise DamagedCheckpoint(Path(path), f"its weights do not fit its model: {exc}") from None
    return model.to(resolve_device(device)).eval()


def write_metrics(out: Path, history: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    """``train_metrics.csv`` (one row per epoch) and ``train_metrics.json`` (summary, epochs)."""
    # every row's keys: a run resumed across a version that added a column has both kinds
    cols = list(dict.fromkeys(k for row in history for k in row)) or ["epoch"]

    def write_csv(fh: Any) -> None:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for row in history:
            w.writerow(row)

    atomic_write(out / "train_metrics.csv", write_csv)
    write_json(out / "train_metrics.json", {"summary": summary, "epochs": history})


@dataclass
class Progress:
    """Where a training run stands; saved in every checkpoint, so that a resumed run goes on
    exactly as the uninterrupted one would."""

    history: list[dict[str, Any]] = field(default_factory=list)
    start_epoch: int = 0
    best_val: float = math.inf
    best_epoch: int = -1
    bad_epochs: int = 0
    train_time: float = 0.0
    stopped: bool = False
    reason: str | None = None
    # select = "metric": the untrained model's per-window validation scores, the kept
    # epoch's scores and what was kept
    start_parts: dict[str, Any] | None = None
    best_scores: dict[str, float] | None = None
    kept: str = "trained"  # "baseline" / "velocity" (untrained models), "init" or "trained"
    start: str = "baseline"  # the untrained model a candidate must beat: "baseline" / "velocity"
    shrink: float = 1.0  # the kept epoch's output layer scaled by this (TrainConfig.shrink)

    @property
    def start_scores(self) -> dict[str, float] | None:
        """The untrained model's validation scores (None before they are measured)."""
        if self.start_parts is None:
            return None
        from .selection import parts_from_lists, scores_of

        return scores_of(parts_from_lists(self.start_parts))

    @classmethod
    def resumed(cls, ck: dict[str, Any], cfg: TrainConfig) -> Progress:
        progress = cls(
            history=list(ck["history"]),
            start_epoch=int(ck["epoch"]) + 1,
            best_val=float(ck["best_val"]),
            best_epoch=int(ck["best_epoch"]),
            bad_epochs=int(ck["bad_epochs"]),
            train_time=float(ck["train_time_s"]),
            stopped=bool(ck["stopped"]),
            reason=ck.get("stop_reason") or None,
            best_scores=ck.get("best_scores") or None,
            kept=ck.get("kept") or "trained",
            start=ck.get("start") or "baseline",
            start_parts=ck.get("start_parts") or None,
            shrink=float(ck.get("shrink", 1.0)),
        )
        spent = cfg.max_time_s is not None and progress.train_time >= cfg.max_time_s
        if progress.reason == "time" and not spent:
            progress.stopped, progress.reason = False, None  # a larger (or no) time budget
        elif spent and not progress.stopped and progress.start_epoch < cfg.epochs:
            progress.stopped, progress.reason = True, "time"  # no epoch starts past it
        return progress

    def checkpoint(self, epoch: int) -> dict[str, Any]:
        """The progress fields of a checkpoint written at the end of ``epoch``."""
        return {
            "epoch": epoch,
            "history": self.history,
            "best_val": self.best_val,
            "best_epoch": self.best_epoch,
            "bad_epochs": self.bad_epochs,
            "train_time_s": self.train_time,
            "stopped": self.stopped,
            "stop_reason": self.reason or "",
            "best_scores": self.best_scores or {},
            "kept": self.kept,
            "start": self.start,
            "start_parts": self.start_parts or {},
            "shrink": self.shrink,
        }

    def end_epoch(
        self,
        cfg: TrainConfig,
        epoch: int,
        stats: torch.Tensor,
        val_loss: float | None,
        scores: dict[str, float] | None,
        value: float | None,
        dt: float,
        shrink: float = 1.0,
    ) -> bool:
        """Record an epoch's row, its improvement (of ``value``: the validation loss, or the
        :func:`~masi_model.training.selection.relative_score` of the validation ``scores`` of
        the epoch's weights scaled by ``shrink``) and early stopping; whether it improved."""
        self.train_time += dt
        improved = value is None or value < self.best_val - cfg.min_delta
        if improved:
            self.best_val = value if value is not None else math.inf
            self.best_epoch, self.bad_epochs = epoch, 0
            self.best_scores, self.kept, self.shrink = scores, "trained", shrink
        else:
            self.bad_epochs += 1
        row_scores = {} if scores is None else {f"val {k}": v for k, v in scores.items()}
        if scores is not None:
            row_scores.update(val_score=value, val_shrink=shrink)
        self.history.append(
            {
                "epoch": epoch + 1,
                "train_loss": float(stats[0] / max(float(stats[1]), 1.0)),
                "val_loss": val_loss,
                **row_scores,
                "lr": float(stats[3]),
                "batches": int(stats[1]),
                "samples": int(stats[2]),
                "epoch_time_s": dt,
                "samples_per_s": float(stats[2]) / dt if dt > 0 else None,
                "best": improved,
            }
        )
        if cfg.patience is not None and self.bad_epochs >= cfg.patience:
            self.stopped, self.reason = True, "patience"
        return improved

    @property
    def best_val_loss(self) -> float | None:
        """The validation loss of the kept epoch (None: none, or the untrained model)."""
        if self.start_parts is not None:  # best_val is the selection score then
            rows = [r for r in self.history if r["epoch"] == self.best_epoch + 1]
            return rows[0]["val_loss"] if rows else None
        return None if math.isinf(self.best_val) else self.best_val


def save_epoch(
    out: Path,
    cfg: TrainConfig,
    model: DARNN,
    opt: torch.optim.Optimizer,
    epoch: int,
    progress: Progress,
    improved: bool,
    best: DARNN | None = None,
) -> None:
    """``last.pt`` (and ``best.pt`` when the epoch improved: ``best``'s weights, the epoch's
    candidate, by default ``model``) and the metrics files."""
    state = {
        "model": model.state_dict(),
        "optimizer": opt.state_dict(),
        "model_args": model.init_args,
        "config": cfg.to_dict(),
        **progress.checkpoint(epoch),
    }
    # best.pt and the metrics before last.pt: a crash between them resumes from the epoch
    # before and writes all three again (the other order left an older best.pt for good)
    if improved:
        kept = state if best is None or best is model else {**state, "model": best.state_dict()}
        save_checkpoint(out / "checkpoints" / "best.pt", kept)
    summary = {
        "framework": cfg.spec.name,
        "epochs_done": len(progress.history),
        "best_epoch": progress.best_epoch + 1,
        "best_val_loss": progress.best_val_loss,
        "train_time_s": progress.train_time,
        "stopped_early": progress.stopped,
        "stop_reason": progress.reason,
        "select": cfg.select,
        "start": progress.start,
        "start_scores": progress.start_scores,
        "best_scores": progress.best_scores,
        "kept": progress.kept,
        "shrink": progress.shrink,
    }
    write_metrics(out, progress.history, summary)
    save_checkpoint(out / "checkpoints" / "last.pt", state)


def save_start(out: Path, cfg: TrainConfig, model: DARNN, progress: Progress) -> None:
    """``best.pt`` of the untrained model (the first candidate of ``select = "metric"``)."""
    state = {
        "model": model.state_dict(),
        "model_args": model.init_args,
        "config": cfg.to_dict(),
        **progress.checkpoint(-1),
    }
    save_checkpoint(out / "checkpoints" / "best.pt", state)


def load_init(cfg: TrainConfig, model: DARNN, device: torch.device) -> dict[str, Any]:
    """Load ``cfg.init``'s weights into ``model``; what the run records of where it started."""
    import hashlib

    from ..pretrained import resolve

    path = resolve(str(cfg.init))  # a path, or pretrained:<set>/<file in it>
    setting = f"TrainConfig.init = {str(cfg.init)!r}"
    try:
        ck = load_checkpoint(path, device)
    except DamagedCheckpoint as exc:
        raise DamagedCheckpoint(path, exc.why, setting) from None
    try:  # the checkpoint's arguments with today's defaults (options added since it was made)
        theirs = DARNN(**ck["model_args"]).init_args
    except (TypeError, ValueError) as exc:
        raise DamagedCheckpoint(path, f"its model cannot be rebuilt: {exc}", setting) from None
    ours = model.init_args
    # own_frame decides how predictions are scored, not which weights the network has
    diff = sorted(k for k in ours if k != "own_frame" and theirs.get(k) != ours[k])
    if diff:
        raise ValueError(
            f"TrainConfig.init = {path}: that model differs from this run's in {', '.join(diff)}"
            " (it must be trained on the same experiment: framework, R, T_h, T_f, n*, options;"
            " a checkpoint made before the velocity skip needs train.velocity_skip = false)"
        )
    model.load_state_dict(ck["model"])
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"checkpoint": str(path), "sha256": digest, "epoch": int(ck.get("epoch", -1)) + 1}
