"""The training data: datasets checked against a :class:`TrainConfig`, and the seeded loaders
that feed the loop (whole batches where the dataset can give them)."""

from __future__ import annotations

from typing import Any

import torch
from torch.utils.data import BatchSampler, DataLoader, Dataset, Subset
from torch.utils.data.distributed import DistributedSampler

from ..windows.dataset import dataset_attr
from .settings import TrainConfig


def _attr(ds: Dataset, name: str) -> Any:
    return dataset_attr(ds, name, "the dataset")


def check_dataset(cfg: TrainConfig, ds: Dataset, name: str) -> tuple[int, int, int]:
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
    carries_prior = getattr(base_dataset(ds), "velocity_prior", False)  # through Subsets
    if fw.categorical and cfg.velocity_skip and not carries_prior:
        raise ValueError(
            f"TrainConfig.velocity_skip needs the constant-velocity states in the batches: "
            f"build {name} with velocity_prior=True (ClusterDataset / cluster_dataset), or "
            "set velocity_skip=False"
        )
    return int(_attr(ds, "n_series")), history, future


def base_dataset(ds: Any) -> Any:
    """The dataset under any Subsets of it."""
    while isinstance(ds, Subset):
        ds = ds.dataset
    return ds


def make_loaders(
    cfg: TrainConfig,
    train_ds: Dataset,
    val_ds: Dataset | None,
    rank: int,
    world: int,
    device: torch.device,
) -> tuple[DistributedSampler, DataLoader, DataLoader | None]:
    """The seeded sampler (the same order in one process and under DDP) and both loaders.

    Datasets with ``get_batch`` (ClusterDataset, ClusterConcat, Subsets of them) are fed whole
    batches: a ``BatchSampler`` hands the list of a batch's positions to ``ds[list]``, one
    kernel call instead of split items and a re-stack. Others are collated item by item. Both
    group the sampler's order into the same batches, so the batches are the same.
    """
    sampler = DistributedSampler(
        train_ds, num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed, drop_last=False
    )
    pin = device.type == "cuda"
    loader = _batch_loader(train_ds, sampler, cfg.batch_size // world, cfg.num_workers, pin)
    val_loader = None
    if val_ds is not None and len(val_ds) > 0:
        mine = range(rank, len(val_ds), world)
        val_loader = _batch_loader(val_ds, mine, cfg.eval_batch_size, cfg.num_workers, False)
    return sampler, loader, val_loader


def _batch_loader(
    ds: Dataset, order: Any, batch_size: int, num_workers: int, pin_memory: bool
) -> DataLoader:
    """A loader of ``ds`` in the batches of ``order`` (a sampler or a sequence of positions).

    Workers are spawned, not forked: a process forked after the Rust kernels ran (rayon's
    thread pool) hangs at its first kernel call. They persist across epochs, so the start-up
    is paid once.
    """
    workers: dict[str, Any] = {"num_workers": num_workers, "pin_memory": pin_memory}
    if num_workers > 0:
        workers.update(multiprocessing_context="spawn", persistent_workers=True)
    if _fetches_batches(ds):
        batches = BatchSampler(order, batch_size, drop_last=False)
        return DataLoader(ds, sampler=batches, batch_size=None, **workers)
    return DataLoader(ds, batch_size=batch_size, sampler=order, **workers)


def _fetches_batches(ds: Dataset) -> bool:
    """Whether ``ds[list]`` gives a batched dict (its class, or a Subset's base, has get_batch)."""
    return callable(getattr(type(base_dataset(ds)), "get_batch", None))


__all__ = ["base_dataset", "check_dataset", "make_loaders"]
