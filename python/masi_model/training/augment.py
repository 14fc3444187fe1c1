"""Training-time augmentation of cluster batches: mirror images and rotations.

QTC is invariant under rotations of the plane, and a mirror image swaps left and right: the
symbols q3 and q4 change sign, the others (towards/away, relative speed, absolute angles)
stay. So a mirrored F^QTC sample is the same sample with every index relabelled through
:func:`mirror_table`, and a mirrored or rotated F^ts sample is its coordinates transformed
(with its QTC labels relabelled, resp. unchanged). Draws come from the training loop's seeded
generator, so an augmented run stays reproducible and resumable.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import torch

import masi_fast

_COORDS = ("x", "y", "anchor")


@cache
def _table(variant: str) -> np.ndarray:
    states = np.asarray(masi_fast.dictionary(variant), dtype=np.int8).copy()
    real = states[:, 0] != masi_fast.IMPOSSIBLE
    if states.shape[1] >= 4:
        states[real, 2:4] *= -1
    return np.asarray(masi_fast.qtc_index(states), dtype=np.int64)


def mirror_table(variant: str) -> torch.Tensor:
    """int64 (C,): the index of the mirror image of every state of ``variant``'s dictionary
    (q3 and q4 negated; QTC_B has no left/right symbols and maps to itself)."""
    return torch.from_numpy(_table(variant))


def _mirror_points(t: torch.Tensor, flip: torch.Tensor) -> torch.Tensor:
    sign = torch.where(flip, -1.0, 1.0).to(t.dtype).view((-1,) + (1,) * (t.dim() - 1))
    return torch.stack([t[..., 0], t[..., 1] * sign[..., 0]], dim=-1)


def augment(
    batch: dict[str, torch.Tensor],
    framework: str,
    *,
    mirror: bool,
    rotate: bool,
    generator: torch.Generator,
) -> dict[str, torch.Tensor]:
    """A copy of ``batch`` (a ``ClusterDataset`` batch of ``framework`` "qtc4"/"qtc6"/"ts")
    with each sample mirrored with probability 1/2 (``mirror``) and, for coordinates, rotated
    by a uniform angle (``rotate``)."""
    if not (mirror or rotate):
        return batch
    out = dict(batch)
    b = batch["x"].shape[0]
    flip = torch.rand(b, generator=generator) < 0.5 if mirror else torch.zeros(b, dtype=torch.bool)
    if framework in ("qtc4", "qtc6"):
        if mirror:
            table = mirror_table("c1" if framework == "qtc4" else "c2")
            for key in ("x", "y", "prior"):
                if key in batch:
                    out[key] = torch.where(flip.view(-1, 1, 1), table[batch[key]], batch[key])
        return out
    angle = (
        torch.rand(b, generator=generator, dtype=torch.float64) * (2 * math.pi) if rotate else None
    )
    from ..model.motion import rotate as turn

    for key in _COORDS:
        t = batch[key]
        if mirror:
            t = _mirror_points(t, flip)
        if angle is not None:
            t = turn(t, angle.to(t.dtype))
        out[key] = t
    if mirror:
        for key, variant in (("y_qtc1", "c1"), ("y_qtc2", "c2")):
            if key in batch:
                table = mirror_table(variant)
                out[key] = torch.where(flip.view(-1, 1, 1), table[batch[key]], batch[key])
    return out


__all__ = ["augment", "mirror_table"]
