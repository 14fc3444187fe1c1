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
summation order; the RMSE of F^ts is a per-rank square root, so there it is close, not equal.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, Dataset, Subset
from torch.utils.data.distributed import DistributedSampler

from .darnn import DARNN
from .frameworks import Framework, get_framework
from .io import atomic_write, write_json
from .utils import dataset_attr, resolve_device

# Fields that change nothing in the trajectory: a resume may differ in them.
_RESUME_FREE = {
    "epochs",
    "device",
    "num_workers",
    "num_threads",
    "progress",
    "max_time_s",
    "eval_batch_size",
}


@dataclass
class TrainConfig:
    """Hyper-parameters of one training run (defaults: the paper's, for F^QTC; see ``paper``).

    Attributes:
        framework: "QTC-4", "QTC-6" or "ts".
        history, future: T_h and T_f in steps; None = take them from the dataset (checked
            against it otherwise).
        hidden: LSTM size of encoder and decoder (paper: 256).
        embedding_dim: learned embedding of QTC indices (categorical frameworks).
        lr: Adam learning rate (paper: 0.001).
        batch_size: global batch size (paper: 10 for QTC, 5 for ts).
        epochs: maximum epochs (paper: 120 for QTC, 80 for ts).
        seed: seeds the initial weights, the shuffling and teacher forcing.
        device: "auto" (CUDA when present), "cpu", "cuda", "cuda:N".
        teacher_forcing: probability per decoder step of feeding the true previous value
            during training (0 = off, the paper).
        mask_fake: leave fake series out of the loss (off = the paper). QTC: a series whose
            history and future are all impossible; ts: positions with ``y_mask`` False.
        patience: early stopping after this many epochs without a validation improvement
            larger than ``min_delta`` (None = off).
        max_batches_per_epoch: budget: stop each epoch after this many batches (None = all).
        max_time_s: budget: stop training after this many seconds (checked per batch in one
            process, per epoch under DDP); a run cut by time is not bit-reproducible, and
            resuming it (e.g. with a larger budget) continues training.
        num_workers: DataLoader workers.
        grad_clip: clip the gradient norm to this value (None = off).
        eval_batch_size: batch size of the validation pass.
        num_threads: torch CPU threads while training (None = leave torch's setting). On a
            small shared CPU, 1 is often much faster than oversubscribed cores.
        residual: F^ts only: predict per-step displacements added to the previous position
            (see :class:`~masi_model.darnn.DARNN`); off = the paper's direct coordinates.
        deterministic: turn on torch's deterministic algorithms while training.
        progress: tqdm progress bars (rank 0).
    """

    framework: str = "QTC-4"
    history: int | None = None
    future: int | None = None
    hidden: int = 256
    embedding_dim: int = 32
    lr: float = 1e-3
    batch_size: int = 10
    epochs: int = 120
    seed: int = 0
    device: str = "auto"
    teacher_forcing: float = 0.0
    mask_fake: bool = False
    patience: int | None = None
    min_delta: float = 0.0
    max_batches_per_epoch: int | None = None
    max_time_s: float | None = None
    num_workers: int = 0
    grad_clip: float | None = None
    eval_batch_size: int = 64
    num_threads: int | None = None
    residual: bool = False
    deterministic: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        fw = get_framework(self.framework)
        self.framework = fw.name
        ints = {
            "hidden": 1,
            "embedding_dim": 1,
            "batch_size": 1,
            "epochs": 0,
            "num_workers": 0,
            "eval_batch_size": 1,
        }
        for name, low in ints.items():
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"TrainConfig.{name} must be an integer >= {low}, got {v!r}")
        for name, low in (("history", 2), ("future", 1), ("patience", 1), ("num_threads", 1)):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < low):
                raise ValueError(
                    f"TrainConfig.{name} must be None or an integer >= {low}, got {v!r}"
                )
        v = self.max_batches_per_epoch
        if v is not None and (not isinstance(v, int) or v < 1):
            raise ValueError(f"TrainConfig.max_batches_per_epoch must be None or >= 1, got {v!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"TrainConfig.lr must be a finite number > 0, got {self.lr!r}")
        if not 0.0 <= float(self.teacher_forcing) <= 1.0:
            raise ValueError(
                f"TrainConfig.teacher_forcing must be in [0, 1], got {self.teacher_forcing!r}"
            )
        for name in ("max_time_s", "grad_clip"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"TrainConfig.{name} must be None or a number > 0, got {v!r}")
        if not isinstance(self.seed, int):
            raise ValueError(f"TrainConfig.seed must be an integer, got {self.seed!r}")

    @property
    def spec(self) -> Framework:
        """The :class:`~masi_model.frameworks.Framework` of this run."""
        return get_framework(self.framework)

    @classmethod
    def paper(cls, framework: str, **overrides: Any) -> TrainConfig:
        """The paper's hyper-parameters (Sec. IV) for ``framework``, with ``overrides``.

        QTC-4 / QTC-6: T_h = 10, batch 10, 120 epochs; ts: T_h = 5, batch 5, 80 epochs; all:
        Adam, lr 0.001, hidden 256.
        """
        fw = get_framework(framework)
        base = {
            "framework": fw.name,
            "history": fw.history,
            "batch_size": fw.batch_size,
            "epochs": fw.epochs,
            "hidden": 256,
            "lr": 1e-3,
        }
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(
                f"unknown TrainConfig field(s) {sorted(unknown)}; valid: "
                f"{', '.join(f.name for f in fields(cls))}"
            )
        base.update(overrides)
        return cls(**base)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-able)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise a ValueError naming them."""
        valid = {f.name for f in fields(cls)}
        unknown = set(d) - valid
        if unknown:
            raise ValueError(
                f"unknown TrainConfig key(s) {sorted(unknown)}; valid: {sorted(valid)}"
            )
        return cls(**d)


@dataclass
class TrainResult:
    """What :func:`fit` returns."""

    model: DARNN  # weights of the best validation epoch (the last one without validation)
    history: list[dict[str, Any]]  # one dict per epoch
    best_checkpoint: Path
    last_checkpoint: Path
    train_time_s: float  # training + validation wall time, summed over resumed runs
    best_epoch: int
    best_val_loss: float | None
    stopped_early: bool = False  # stopped before cfg.epochs (patience or time budget)
    stop_reason: str | None = None  # "patience", "time" or None
    out_dir: Path = field(default_factory=Path)


# --- helpers -------------------------------------------------------------------------------


def _attr(ds: Dataset, name: str) -> Any:
    return dataset_attr(ds, name, "the dataset")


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


def _check_dataset(cfg: TrainConfig, ds: Dataset, name: str) -> tuple[int, int, int]:
    """(n_series, history, future) of ``ds`` after checking it fits ``cfg``."""
    fw = cfg.spec
    key = _attr(ds, "framework")
    if key != fw.key:
        raise ValueError(
            f"TrainConfig.framework {fw.name!r} needs a {fw.key!r} dataset, {name} is {key!r}"
        )
    history, future = int(_attr(ds, "history")), int(_attr(ds, "future"))
    for field_name, want, got in (
        ("history", cfg.history, history),
        ("future", cfg.future, future),
    ):
        if want is not None and want != got:
            raise ValueError(
                f"TrainConfig.{field_name} = {want} but {name} has {field_name} = {got}"
            )
    return int(_attr(ds, "n_series")), history, future


def build_model(cfg: TrainConfig, ds: Dataset) -> DARNN:
    """A fresh DA-RNN for ``cfg`` shaped after ``ds`` (seeded with ``cfg.seed``)."""
    fw = cfg.spec
    n_series, history, future = _check_dataset(cfg, ds, "the dataset")
    torch.manual_seed(cfg.seed)
    return DARNN(
        n_series,
        history,
        future,
        n_classes=fw.n_classes,
        hidden=cfg.hidden,
        embedding_dim=cfg.embedding_dim,
        residual=cfg.residual and not fw.categorical,
    )


def loss_terms(
    model: torch.nn.Module,
    batch: dict[str, torch.Tensor],
    spec: Framework,
    *,
    mask_fake: bool = False,
    teacher_forcing: float = 0.0,
    generator: torch.Generator | None = None,
    device: torch.device | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(sum of per-element losses, element count) of one batch.

    Cross-entropy over the dictionary for QTC (per label), squared error per coordinate for ts
    (the RMSE is sqrt(sum / count)).
    """
    dev = device or torch.device("cpu")
    x = batch["x"].to(dev)
    y = batch["y"].to(dev)
    out = model(x, y=y, teacher_forcing=teacher_forcing, generator=generator)
    if spec.categorical:
        c = out.shape[-1]
        ce = F.cross_entropy(out.reshape(-1, c), y.reshape(-1), reduction="none").view(y.shape)
        if mask_fake:
            imp = spec.n_classes - 1
            real = ~((x == imp).all(dim=1) & (y == imp).all(dim=1))  # (B, n)
            w = real.unsqueeze(1).expand_as(y).to(ce.dtype)
            return (ce * w).sum(), w.sum()
        return ce.sum(), torch.tensor(float(ce.numel()), device=dev)
    se = (out - y) ** 2
    if mask_fake:
        w = batch["y_mask"].to(dev).unsqueeze(-1).expand_as(se).to(se.dtype)
        return (se * w).sum(), w.sum()
    return se.sum(), torch.tensor(float(se.numel()), device=dev)


def _batch_loss(total: torch.Tensor, count: torch.Tensor, spec: Framework) -> torch.Tensor:
    mean = total / count.clamp_min(1.0)
    return torch.sqrt(mean + 1e-12) if spec.loss == "rmse" else mean


def _tqdm(iterable: Any, enabled: bool, **kw: Any) -> Any:
    if not enabled:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return iterable
    return tqdm(iterable, **kw)


def save_checkpoint(path: Path, state: dict[str, Any]) -> Path:
    """Atomically torch.save ``state`` to ``path``."""
    buf = io.BytesIO()
    torch.save(state, buf)
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()), binary=True)


def load_checkpoint(path: str | os.PathLike, device: str | torch.device = "cpu") -> dict[str, Any]:
    """The checkpoint dict at ``path`` (``torch.load(weights_only=True)``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no checkpoint at {p}")
    return torch.load(p, map_location=resolve_device(device), weights_only=True)


def load_model(path: str | os.PathLike, device: str | torch.device = "cpu") -> DARNN:
    """Rebuild the DA-RNN saved in a checkpoint (``best.pt`` / ``last.pt``), in eval mode."""
    ck = load_checkpoint(path, device)
    model = DARNN(**ck["model_args"])
    model.load_state_dict(ck["model"])
    return model.to(resolve_device(device)).eval()


def _write_metrics(out: Path, history: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    cols = list(history[0].keys()) if history else ["epoch"]

    def write_csv(fh: Any) -> None:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for row in history:
            w.writerow(row)

    atomic_write(out / "train_metrics.csv", write_csv)
    write_json(out / "train_metrics.json", {"summary": summary, "epochs": history})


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
            match except for epochs/device/workers/progress/time budget); False starts over.

    Returns:
        :class:`TrainResult` with the best-validation model.
    """
    if not isinstance(cfg, TrainConfig):
        raise TypeError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    if len(train_ds) == 0:
        raise ValueError("train_ds is empty: nothing to train on")
    spec = cfg.spec
    out = Path(out_dir)
    ckdir = out / "checkpoints"
    last_path, best_path = ckdir / "last.pt", ckdir / "best.pt"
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
        return _fit(
            cfg, spec, train_ds, val_ds, out, last_path, best_path, resume, rank, world, device
        )
    finally:
        torch.use_deterministic_algorithms(prev_det)
        torch.set_num_threads(prev_threads)
        if own_group:
            import torch.distributed as dist

            dist.destroy_process_group()


def _fit(
    cfg: TrainConfig,
    spec: Framework,
    train_ds: Dataset,
    val_ds: Dataset | None,
    out: Path,
    last_path: Path,
    best_path: Path,
    resume: bool,
    rank: int,
    world: int,
    device: torch.device,
) -> TrainResult:
    import torch.distributed as dist

    if val_ds is not None:
        shapes = (_check_dataset(cfg, train_ds, "train_ds"), _check_dataset(cfg, val_ds, "val_ds"))
        if shapes[0] != shapes[1]:
            raise ValueError(
                f"train_ds and val_ds differ in (n_series, history, future): {shapes[0]} vs "
                f"{shapes[1]}"
            )
    model = build_model(cfg, train_ds).to(device)
    if not resume and rank == 0:
        for stale in (last_path, best_path):  # a fresh start never resumes an older run
            stale.unlink(missing_ok=True)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    history: list[dict[str, Any]] = []
    start_epoch, best_val, best_epoch, bad_epochs = 0, math.inf, -1, 0
    train_time, stopped, reason = 0.0, False, None
    if resume and last_path.is_file():
        ck = load_checkpoint(last_path, device)
        saved = {k: v for k, v in ck["config"].items() if k not in _RESUME_FREE}
        now = {k: v for k, v in cfg.to_dict().items() if k not in _RESUME_FREE}
        diff = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
        if diff:
            raise ValueError(
                f"{last_path} was written with a different config ({', '.join(diff)} differ); "
                "use another out_dir or resume=False to start over"
            )
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        start_epoch = int(ck["epoch"]) + 1
        history = list(ck["history"])
        best_val = float(ck["best_val"])
        best_epoch, bad_epochs = int(ck["best_epoch"]), int(ck["bad_epochs"])
        train_time, stopped = float(ck["train_time_s"]), bool(ck["stopped"])
        reason = ck.get("stop_reason") or None
        if reason == "time" and (cfg.max_time_s is None or train_time < cfg.max_time_s):
            stopped, reason = False, None  # a larger (or no) time budget: training goes on
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        write_json(
            out / "config.json",
            {
                "train": cfg.to_dict(),
                "model": model.init_args,
                "train_samples": len(train_ds),
                "val_samples": len(val_ds) if val_ds is not None else 0,
                "world_size": world,
                "device": str(device),
            },
        )
    net: torch.nn.Module = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    sampler = DistributedSampler(
        train_ds, num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed, drop_last=False
    )
    loader = DataLoader(
        train_ds,
        batch_size=cfg.batch_size // world,
        sampler=sampler,
        num_workers=cfg.num_workers,
        pin_memory=device.type == "cuda",
    )
    val_loader = None
    if val_ds is not None and len(val_ds) > 0:
        part = Subset(val_ds, list(range(rank, len(val_ds), world)))
        val_loader = DataLoader(
            part, batch_size=cfg.eval_batch_size, shuffle=False, num_workers=cfg.num_workers
        )
    show = cfg.progress and rank == 0
    for epoch in range(start_epoch, cfg.epochs):
        if stopped:
            break
        t0 = time.perf_counter()
        sampler.set_epoch(epoch)
        gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch)
        net.train()
        loss_sum, n_batches, n_samples = 0.0, 0, 0
        n_planned = len(loader)
        if cfg.max_batches_per_epoch is not None:
            n_planned = min(n_planned, cfg.max_batches_per_epoch)  # the bar ends where we stop
        bar = _tqdm(
            loader,
            show,
            desc=f"{spec.name} epoch {epoch + 1}/{cfg.epochs}",
            leave=False,
            total=n_planned,
        )
        for batch in bar:
            total, count = loss_terms(
                net,
                batch,
                spec,
                mask_fake=cfg.mask_fake,
                teacher_forcing=cfg.teacher_forcing,
                generator=gen,
                device=device,
            )
            loss = _batch_loss(total, count, spec)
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
                and train_time + time.perf_counter() - t0 > cfg.max_time_s
            ):
                stopped, reason = True, "time"
                break
        stats = torch.tensor([loss_sum, float(n_batches), float(n_samples)], dtype=torch.float64)
        if world > 1:
            dist.all_reduce(stats)
        train_loss = float(stats[0] / max(float(stats[1]), 1.0))
        val_loss = _validate(net, val_loader, spec, cfg, device, world)
        dt = time.perf_counter() - t0
        train_time += dt
        improved = val_loss is None or val_loss < best_val - cfg.min_delta
        if improved:
            best_val = val_loss if val_loss is not None else math.inf
            best_epoch, bad_epochs = epoch, 0
        else:
            bad_epochs += 1
        row = {
            "epoch": epoch + 1,
            "train_loss": train_loss,
            "val_loss": val_loss,
            "lr": cfg.lr,
            "batches": int(stats[1]),
            "samples": int(stats[2]),
            "epoch_time_s": dt,
            "samples_per_s": float(stats[2]) / dt if dt > 0 else None,
            "best": improved,
        }
        history.append(row)
        if cfg.patience is not None and bad_epochs >= cfg.patience:
            stopped, reason = True, "patience"
        if world > 1 and cfg.max_time_s is not None:
            flag = torch.tensor([1.0 if train_time > cfg.max_time_s else 0.0])
            dist.broadcast(flag, 0)
            if flag.item() and not stopped:
                stopped, reason = True, "time"
        if rank == 0:
            state = {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "model_args": model.init_args,
                "config": cfg.to_dict(),
                "epoch": epoch,
                "history": history,
                "best_val": best_val,
                "best_epoch": best_epoch,
                "bad_epochs": bad_epochs,
                "train_time_s": train_time,
                "stopped": stopped,
                "stop_reason": reason or "",
            }
            save_checkpoint(last_path, state)
            if improved:
                save_checkpoint(best_path, state)
            summary = {
                "framework": spec.name,
                "epochs_done": len(history),
                "best_epoch": best_epoch + 1,
                "best_val_loss": None if math.isinf(best_val) else best_val,
                "train_time_s": train_time,
                "stopped_early": stopped,
                "stop_reason": reason,
            }
            _write_metrics(out, history, summary)
        if world > 1:
            dist.barrier()
    if world > 1:
        dist.barrier()
    final = model
    if best_path.is_file():
        final = load_model(best_path, device).to(device)
    return TrainResult(
        model=final,
        history=history,
        best_checkpoint=best_path,
        last_checkpoint=last_path,
        train_time_s=train_time,
        best_epoch=best_epoch + 1,
        best_val_loss=None if math.isinf(best_val) else best_val,
        stopped_early=stopped,
        stop_reason=reason,
        out_dir=out,
    )


def _validate(
    net: torch.nn.Module,
    loader: DataLoader | None,
    spec: Framework,
    cfg: TrainConfig,
    device: torch.device,
    world: int,
) -> float | None:
    if loader is None:
        return None
    import torch.distributed as dist

    net.eval()
    module = net.module if hasattr(net, "module") else net
    sums = torch.zeros(2, dtype=torch.float64)
    with torch.no_grad():
        for batch in loader:
            total, count = loss_terms(module, batch, spec, mask_fake=cfg.mask_fake, device=device)
            sums += torch.tensor([float(total), float(count)], dtype=torch.float64)
    if world > 1:
        dist.all_reduce(sums)
    mean = float(sums[0] / max(float(sums[1]), 1.0))
    return math.sqrt(mean) if spec.loss == "rmse" else mean


__all__ = [
    "TrainConfig",
    "TrainResult",
    "build_model",
    "fit",
    "load_checkpoint",
    "load_model",
    "loss_terms",
    "save_checkpoint",
]
