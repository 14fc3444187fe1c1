"""Training: deterministic, resumable, early-stopping, DDP-ready loop for the three frameworks.

``fit(cfg, train_ds, val_ds, out_dir)`` writes into ``out_dir`` (all atomically, rank 0 only):

- ``config.json``: the :class:`TrainConfig`, the model's constructor arguments, dataset sizes;
- ``checkpoints/last.pt`` every epoch and ``checkpoints/best.pt`` (best validation loss) --
  model, optimizer, epoch, history, early-stopping state -- loaded with
  ``torch.load(weights_only=True)``;
- ``train_metrics.csv`` and ``train_metrics.json``: one row per epoch (train/val loss, time,
  samples per second).

Determinism and resume: the model is initialised from ``cfg.seed``; the shuffling of every
epoch is a ``DistributedSampler`` permutation seeded with (seed, epoch), and teacher-forcing
draws use a generator seeded with (seed, epoch), so an interrupted run resumed from
``last.pt`` continues exactly as the uninterrupted run would (the optimizer state is saved).
``torch.use_deterministic_algorithms(True, warn_only=True)`` is on while training.

DDP: under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) or when a process group is
already initialised, the model is wrapped in ``DistributedDataParallel``; ``cfg.batch_size`` is
the *global* batch, split evenly over the ranks (the same sampler order as one process, so the
same batches); losses are averaged over ranks; only rank 0 writes. With the categorical
(cross-entropy) loss one process and N processes follow the same trajectory up to float
summation order, without augmentation or ``mask_fake`` (each rank draws its flips from the same
seed; the masked mean is per rank); the RMSE of F^ts is a per-rank square root: close, not equal.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset

from masi_fast.atomic import write_json

from ..model import fast
from ..model.darnn import DARNN
from ..model.devices import resolve_device
from .augment import augment
from .checkpoints import (
    Progress,
    ResumeMismatch,
    load_checkpoint,
    load_init,
    load_model,
    resume_into,
    save_checkpoint,
    save_epoch,
)
from .collective import from_rank0, summed
from .loaders import base_dataset, check_dataset, make_loaders
from .losses import loss_terms, objective, validation_loss
from .selection import epoch_scores, first_candidates, uses_metric
from .settings import TrainConfig
from .threads import starvation_warning


@dataclass
class TrainResult:
    """What :func:`fit` returns."""

    model: DARNN  # the kept weights (the last epoch's without validation; see ``shrink``)
    history: list[dict[str, Any]]  # one dict per epoch
    best_checkpoint: Path
    last_checkpoint: Path
    train_time_s: float  # training + validation wall time, summed over resumed runs
    best_epoch: int
    best_val_loss: float | None
    stopped_early: bool = False  # stopped before cfg.epochs (patience or time budget)
    stop_reason: str | None = None  # "patience", "time" or None
    out_dir: Path = field(default_factory=Path)
    # select = "metric": validation scores of the untrained model and of the kept weights
    # (best_epoch 0: the untrained baseline or the init checkpoint was kept, see ``kept``)
    start_scores: dict[str, float] | None = None
    best_scores: dict[str, float] | None = None
    kept: str = "trained"  # "baseline", "velocity", "init" or "trained"
    shrink: float = 1.0  # F^ts: the kept weights are the epoch's with v_y scaled by this


# --- helpers -------------------------------------------------------------------------------


def _dist() -> tuple[int, int, bool]:
    """(rank, world size, whether this call initialised the process group)."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size(), False
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        if not dist.is_available():
            raise RuntimeError("WORLD_SIZE > 1 but torch.distributed is not available")
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend)
        return dist.get_rank(), dist.get_world_size(), True
    return 0, 1, False


def build_model(cfg: TrainConfig, ds: Dataset) -> DARNN:
    """A fresh DA-RNN for ``cfg`` shaped after ``ds`` (seeded with ``cfg.seed``); the options
    of the other kind of framework (coordinates vs QTC indices) are not used."""
    fw = cfg.spec
    n_series, history, future = check_dataset(cfg, ds, "the dataset")
    torch.manual_seed(cfg.seed)
    if fw.categorical:
        options = {
            "persistence_skip": cfg.persistence_skip,
            "velocity_skip": cfg.velocity_skip,
            "decode": cfg.decode,
            "output": cfg.output,
        }
    else:
        options = {
            "residual": cfg.residual,
            "coord_features": cfg.coord_features,
            "heading_frame": cfg.heading_frame,
            "own_frame": cfg.own_frame,
        }
    return DARNN(
        n_series,
        history,
        future,
        n_classes=fw.n_classes,
        hidden=cfg.hidden,
        embedding_dim=cfg.embedding_dim,
        **options,
    )


def learning_rate(cfg: TrainConfig, epoch: int, batch: int, batches: int) -> float:
    """The learning rate of batch ``batch`` (of ``batches``) of epoch ``epoch`` (0-based):
    ``cfg.lr`` ("constant"), or a linear warm-up over the first epoch and a cosine decay to 0
    at the end of ``cfg.epochs`` ("cosine"). A function of the position only, so a resumed
    run follows the uninterrupted run's schedule."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    total = max(cfg.epochs * batches, 1)
    step = epoch * batches + batch
    warm = min(1.0, (step + 1) / max(batches, 1))
    return cfg.lr * warm * 0.5 * (1.0 + math.cos(math.pi * min(step, total) / total))


def _tqdm(iterable: Any, enabled: bool, **kw: Any) -> Any:
    if not enabled:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return iterable
    return tqdm(iterable, **kw)


def _write(line: str) -> None:
    """A line beside the progress bars (which it does not break)."""
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        print(line, flush=True)
        return
    tqdm.write(line)


# --- the loop ------------------------------------------------------------------------------


def fit(
    cfg: TrainConfig,
    train_ds: Dataset,
    val_ds: Dataset | None,
    out_dir: str | os.PathLike,
    *,
    resume: bool = True,
) -> TrainResult:
    """Train a DA-RNN for ``cfg`` on ``train_ds``, validating on ``val_ds`` every epoch.

    Args:
        cfg: the run's :class:`TrainConfig`.
        train_ds, val_ds: ``ClusterDataset``-like datasets of ``cfg.framework`` (val may be
            None: then "best" is the last epoch).
        out_dir: run directory (created); see the module docstring for what it holds.
        resume: continue from ``out_dir/checkpoints/last.pt`` when it exists (its config must
            match except for epochs/device/workers/progress/time budget, else
            :class:`ResumeMismatch`, a ValueError naming the fields); False starts over.

    Returns:
        :class:`TrainResult` with the best-validation model.
    """
    if not isinstance(cfg, TrainConfig):
        raise TypeError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    if len(train_ds) == 0:
        raise ValueError("train_ds is empty: nothing to train on")
    out = Path(out_dir)
    rank, world, own_group = _dist()
    if cfg.batch_size % world:
        raise ValueError(
            f"TrainConfig.batch_size = {cfg.batch_size} (global) must be divisible by the "
            f"{world} DDP processes"
        )
    device = resolve_device(cfg.device)
    if world > 1 and device.type == "cuda":
        local = int(os.environ.get("LOCAL_RANK", rank % max(torch.cuda.device_count(), 1)))
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)
    prev_det = torch.are_deterministic_algorithms_enabled()
    prev_threads = torch.get_num_threads()
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
    if cfg.deterministic:
        if device.type == "cuda":
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        return _fit(cfg, train_ds, val_ds, out, resume, rank, world, device)
    finally:
        torch.use_deterministic_algorithms(prev_det)
        torch.set_num_threads(prev_threads)
        if own_group:
            import torch.distributed as dist

            dist.destroy_process_group()


def _fit(
    cfg: TrainConfig,
    train_ds: Dataset,
    val_ds: Dataset | None,
    out: Path,
    resume: bool,
    rank: int,
    world: int,
    device: torch.device,
) -> TrainResult:
    import torch.distributed as dist

    spec = cfg.spec
    last_path, best_path = out / "checkpoints" / "last.pt", out / "checkpoints" / "best.pt"
    _check_pair(cfg, train_ds, val_ds)
    model = build_model(cfg, train_ds).to(device)
    init = load_init(cfg, model, device) if cfg.init else None
    if not resume and rank == 0:
        for stale in (last_path, best_path):  # a fresh start never resumes an older run
            stale.unlink(missing_ok=True)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    progress = Progress()
    if resume and last_path.is_file():
        progress = resume_into(last_path, cfg, model, opt, device)
    if rank == 0:
        _write_run_config(out, cfg, model, train_ds, val_ds, world, device, init)
    by_metric = uses_metric(cfg, val_ds)
    if by_metric and progress.start_parts is None:
        first_candidates(cfg, model, val_ds, device, progress, out, rank)
    net: torch.nn.Module = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    sampler, loader, val_loader = make_loaders(cfg, train_ds, val_ds, rank, world, device)
    for epoch in range(progress.start_epoch, cfg.epochs):
        if progress.stopped:
            break
        t0 = time.perf_counter()
        sampler.set_epoch(epoch)
        stats = _train_epoch(net, model, opt, loader, cfg, epoch, device, world, progress, rank, t0)
        fast.forget(model)  # a step that bumps no version counter (fused Adam) is seen too
        cand, factor = model, 1.0  # the epoch's candidate for best.pt (F^ts: maybe shrunk)
        if by_metric:  # the scores decide: no second validation pass for the loss
            val_loss = None
            scores, value, cand, factor = epoch_scores(model, val_ds, cfg, device, progress)
        else:
            val_loss = validation_loss(net, val_loader, spec, cfg, device, world)
            scores, value = None, val_loss
        improved = progress.end_epoch(
            cfg, epoch, stats, val_loss, scores, value, time.perf_counter() - t0, factor
        )
        if cfg.max_time_s is not None:  # validation counts too: no epoch starts past it
            over = torch.tensor([1.0 if progress.train_time > cfg.max_time_s else 0.0])
            if (from_rank0(over) if world > 1 else over).item() and not progress.stopped:
                progress.stopped, progress.reason = True, "time"
        if rank == 0:
            save_epoch(out, cfg, model, opt, epoch, progress, improved, best=cand)
        if world > 1:
            dist.barrier()
    if world > 1:
        dist.barrier()
    final = model
    if best_path.is_file():
        final = load_model(best_path, device).to(device)
    return _result(final, progress, best_path, last_path, out)


def _check_pair(cfg: TrainConfig, train_ds: Dataset, val_ds: Dataset | None) -> None:
    if val_ds is not None:
        shapes = (check_dataset(cfg, train_ds, "train_ds"), check_dataset(cfg, val_ds, "val_ds"))
        if shapes[0] != shapes[1]:
            raise ValueError(
                f"train_ds and val_ds differ in (n_series, history, future): {shapes[0]} vs "
                f"{shapes[1]}"
            )


def _result(
    final: DARNN, progress: Progress, best_path: Path, last_path: Path, out: Path
) -> TrainResult:
    return TrainResult(
        model=final,
        history=progress.history,
        best_checkpoint=best_path,
        last_checkpoint=last_path,
        train_time_s=progress.train_time,
        best_epoch=progress.best_epoch + 1,
        best_val_loss=progress.best_val_loss,
        stopped_early=progress.stopped,
        stop_reason=progress.reason,
        out_dir=out,
        start_scores=progress.start_scores,
        best_scores=progress.best_scores,
        kept=progress.kept,
        shrink=progress.shrink,
    )


def _write_run_config(
    out: Path,
    cfg: TrainConfig,
    model: DARNN,
    train_ds: Dataset,
    val_ds: Dataset | None,
    world: int,
    device: torch.device,
    init: dict[str, Any] | None,
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "config.json",
        {
            "train": cfg.to_dict(),
            "model": model.init_args,
            "init": init,
            "train_samples": len(train_ds),
            "val_samples": len(val_ds) if val_ds is not None else 0,
            "world_size": world,
            "device": str(device),
        },
    )


def _train_epoch(
    net: torch.nn.Module,
    model: DARNN,
    opt: torch.optim.Optimizer,
    loader: DataLoader,
    cfg: TrainConfig,
    epoch: int,
    device: torch.device,
    world: int,
    progress: Progress,
    rank: int,
    t0: float,
) -> torch.Tensor:
    """One pass over the training batches (within the budgets); the (loss sum, batches,
    samples) of all processes and the last learning rate."""

    spec = cfg.spec
    show = cfg.progress and rank == 0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch)
    net.train()
    loss_sum, n_batches, n_samples = 0.0, 0, 0
    n_planned = len(loader)
    if cfg.max_batches_per_epoch is not None:
        n_planned = min(n_planned, cfg.max_batches_per_epoch)  # the bar ends where we stop
    desc = f"{spec.name} epoch {epoch + 1}/{cfg.epochs}"
    bar = _tqdm(loader, show, desc=desc, leave=False, total=n_planned)
    radius = getattr(base_dataset(loader.dataset), "radius", None)
    for batch in bar:
        for group in opt.param_groups:
            group["lr"] = learning_rate(cfg, epoch, n_batches, n_planned)
        batch = augment(
            batch,
            spec.key,
            mirror=cfg.augment_mirror,
            rotate=cfg.augment_rotate and not spec.categorical,
            generator=gen,
        )
        loss, _ = objective(net, batch, cfg, radius=radius, generator=gen, device=device)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        loss_sum += float(loss.detach())
        n_batches += 1
        n_samples += int(batch["x"].shape[0])
        if show and hasattr(bar, "set_postfix"):
            bar.set_postfix(loss=f"{loss_sum / n_batches:.4f}")
        if cfg.max_batches_per_epoch is not None and n_batches >= cfg.max_batches_per_epoch:
            break
        if (
            world == 1
            and cfg.max_time_s is not None
            and progress.train_time + time.perf_counter() - t0 > cfg.max_time_s
        ):
            progress.stopped, progress.reason = True, "time"
            break
    if show and device.type == "cpu" and cfg.num_workers == 0:  # workers' CPU is not counted
        warning = starvation_warning(
            time.perf_counter() - wall0, time.process_time() - cpu0, torch.get_num_threads()
        )
        if warning:
            _write(f"{desc}: {warning}")
    stats = torch.tensor([loss_sum, float(n_batches), float(n_samples)], dtype=torch.float64)
    if world > 1:
        stats = summed(stats)
    last_lr = float(opt.param_groups[0]["lr"])
    return torch.cat([stats, torch.tensor([last_lr], dtype=torch.float64)])


__all__ = [
    "ResumeMismatch",
    "TrainConfig",
    "TrainResult",
    "build_model",
    "fit",
    "load_checkpoint",
    "load_model",
    "loss_terms",
    "save_checkpoint",
]
