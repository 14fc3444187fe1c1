"""From the categorical frameworks' class probabilities to predicted QTC states.

``"argmax"`` takes the most probable state (the paper). ``"min_distance"`` takes the state
with the smallest *expected* conceptual distance to the truth under the predicted
distribution, i.e. the minimum-risk choice for the metric the frameworks are scored with:

    choice = argmin_j  sum_c p(c) d_QTC(c, j)

d_QTC is a sum over symbols of |q_i(c) - q_i(j)| (the impossible state's symbols taken as 10),
so the (C, C) distance matrix factorises as M @ A with M (C, 4m) the one-hot symbol values of
each state and A (4m, C) the per-symbol distances; the expected cost of every candidate is
(p @ M) @ A, cheap even for the 730 states of QTC_C2. When "+" and "-" are about equally
likely it answers "0", which is near both; when unsure whether a member stays in the cluster
it weighs the large distance of the impossible state against the others.
"""

from __future__ import annotations

import numpy as np
import torch

import masi_fast

RULES = ("argmax", "min_distance")
_VALUES = (-1, 0, 1, masi_fast.IMPOSSIBLE)


def variant_of(n_classes: int) -> str:
    """The QTC variant whose dictionary has ``n_classes`` states."""
    for variant in masi_fast.VARIANTS:
        if masi_fast.dictionary_size(variant) == n_classes:
            return variant
    raise ValueError(f"no QTC dictionary has {n_classes} states")


def distance_factors(variant: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(M, A) with M @ A the (C, C) conceptual-distance matrix of ``variant``'s dictionary."""
    states = np.asarray(masi_fast.dictionary(variant), dtype=np.int64)  # (C, m)
    values = np.asarray(_VALUES, dtype=np.int64)
    onehot = states[:, :, None] == values[None, None, :]  # (C, m, 4)
    if not onehot.any(axis=2).all():
        raise ValueError(f"min_distance decoding supports 'b', 'c1' and 'c2', not {variant!r}")
    m = onehot.reshape(states.shape[0], -1).astype(np.float32)
    per_symbol = np.abs(values[None, :, None] - states.T[:, None, :])  # (m, 4, C)
    a = per_symbol.reshape(-1, states.shape[0]).astype(np.float32)
    return torch.from_numpy(m), torch.from_numpy(a)


def decode(logits: torch.Tensor, rule: str, factors: tuple[torch.Tensor, torch.Tensor] | None):
    """Predicted indices (...,) int64 of ``logits`` (..., C) by ``rule``."""
    if rule == "argmax":
        return logits.argmax(dim=-1)
    if factors is None:
        raise ValueError("the 'min_distance' rule needs the distance factors")
    m, a = factors
    probs = torch.softmax(logits.float(), dim=-1)
    cost = (probs @ m.to(probs.device)) @ a.to(probs.device)
    return cost.argmin(dim=-1)


__all__ = ["RULES", "decode", "distance_factors", "variant_of"]
