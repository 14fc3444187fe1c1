"""Sums and broadcasts of small CPU tensors across the training processes, on the device the
process group's backend needs (NCCL takes CUDA tensors only, gloo CPU ones)."""

from __future__ import annotations

import torch


def _device() -> torch.device:
    import torch.distributed as dist

    if dist.is_initialized() and dist.get_backend() == "nccl":
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device("cpu")


def summed(t: torch.Tensor) -> torch.Tensor:
    """``t`` summed over the processes (a new CPU tensor)."""
    import torch.distributed as dist

    x = t.to(_device())
    dist.all_reduce(x)
    return x.cpu()


def from_rank0(t: torch.Tensor) -> torch.Tensor:
    """Process 0's ``t`` (a new CPU tensor)."""
    import torch.distributed as dist

    x = t.to(_device())
    dist.broadcast(x, 0)
    return x.cpu()
