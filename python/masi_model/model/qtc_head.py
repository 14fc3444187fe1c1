"""The factored input embedding and output layer of the categorical frameworks.

masi's dictionaries are the full lattices of QTC states (3^m states + "impossible"), so a
state is a choice of one value in {-, 0, +} per symbol, or the impossible state. The factored
layers use that structure (``output = "factored"``); the paper's layers (``"dictionary"``)
treat the C indices as unrelated classes:

- embedding: the vector of a state is the sum of one learned vector per (symbol, value) --
  and one for "impossible" -- instead of a free row per index;
- output: the network emits K = 3m + 1 scores theta per series and step, and the logit of a
  state is the sum of the scores of its symbols' values (theta_imp for the impossible state),
  i.e. the output layer V_y constrained to V' M^T with M (C, K) the states' one-hot symbol
  values. The distribution over the dictionary is still a softmax over all C states, and the
  loss is still the cross-entropy of the true index, but its normaliser has a closed form,
  log Z = logsumexp(sum_i logsumexp_v theta_(i,v), theta_imp),
  so nothing of size C is computed in the decoder loop. 730-way F^QTC-6 then costs about
  what 82-way F^QTC-4 does.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

import masi_fast

OUTPUTS = ("dictionary", "factored")
_VALUES = (-1, 0, 1)


def symbol_onehots(variant: str) -> np.ndarray:
    """(C, 3m + 1) float32: column 3i + v of a real state is 1 where symbol i has value
    (-1, 0, +1)[v]; the last column marks the impossible state."""
    states = np.asarray(masi_fast.dictionary(variant), dtype=np.int64)  # (C, m)
    c, m = states.shape
    out = np.zeros((c, 3 * m + 1), dtype=np.float32)
    real = states[:, 0] != masi_fast.IMPOSSIBLE
    for i in range(m):
        for v, value in enumerate(_VALUES):
            out[:, 3 * i + v] = real & (states[:, i] == value)
    out[~real, -1] = 1.0
    if not (out.sum(axis=1) == np.where(real, m, 1)).all():
        raise ValueError(f"the {variant!r} dictionary is not a full lattice of -, 0, +")
    return out


class FactoredHead(nn.Module):
    """Embedding and output scores of QTC states through their symbols (module docstring).

    Args:
        variant: "c1" or "c2" (or "b").
        embedding_dim: size of a state's embedding.
    """

    def __init__(self, variant: str, embedding_dim: int) -> None:
        super().__init__()
        onehots = torch.from_numpy(symbol_onehots(variant))
        self.variant = variant
        self.register_buffer("onehots", onehots, persistent=False)
        self.n_classes, self.n_scores = onehots.shape
        self.m = (self.n_scores - 1) // 3
        self.vectors = nn.Parameter(torch.randn(self.n_scores, embedding_dim) / self.m**0.5)

    def embed(self, indices: torch.Tensor) -> torch.Tensor:
        """(...) state indices -> (..., E) embeddings."""
        return self.onehots[indices.long()] @ self.vectors

    def skip(self, indices: torch.Tensor) -> torch.Tensor:
        """(...) indices -> (..., K) one-hots of their symbol values (for the persistence
        skip: add w times this to the scores)."""
        return self.onehots[indices.long()]

    def _parts(self, scores: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(per-symbol log-softmax (..., m, 3), log p(real), log p(impossible))."""
        sym = scores[..., :-1].unflatten(-1, (self.m, 3))
        lse = torch.logsumexp(sym, dim=-1)  # (..., m)
        real = lse.sum(dim=-1)
        imp = scores[..., -1]
        log_z = torch.logaddexp(real, imp)
        return sym - lse.unsqueeze(-1), real - log_z, imp - log_z

    def expected_embedding(self, scores: torch.Tensor) -> torch.Tensor:
        """The expected embedding softmax(logits) @ embeddings, from (..., K) scores."""
        log_sym, log_real, log_imp = self._parts(scores)
        marg = torch.exp(log_sym + log_real[..., None, None]).flatten(-2)  # (..., 3m)
        probs = torch.cat([marg, torch.exp(log_imp).unsqueeze(-1)], dim=-1)
        return probs @ self.vectors

    def logits(self, scores: torch.Tensor) -> torch.Tensor:
        """(..., C) logits over the dictionary (softmax = the factored distribution)."""
        return scores @ self.onehots.T

    def nll(self, scores: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """-log p(target) (...) from (..., K) scores: ``cross_entropy(logits(scores),
        target)`` without the C-wide softmax."""
        log_sym, log_real, log_imp = self._parts(scores)
        hot = self.onehots[target.long()]  # (..., K)
        real_lp = (log_sym.flatten(-2) * hot[..., :-1]).sum(dim=-1) + log_real
        is_imp = hot[..., -1] > 0
        return -torch.where(is_imp, log_imp, real_lp)

    def decode(self, scores: torch.Tensor, rule: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(states (...) int64, log p(state) (...)) of (..., K) scores by ``rule``, without
        the C logits: the dictionary is the full lattice of symbol values, so the most
        probable state ("argmax") and the state of least expected d_QTC ("min_distance",
        d_QTC a sum over symbols) are chosen symbol by symbol and then compared with
        "impossible". Ties go to the lower dictionary index, as argmax / argmin over the
        dictionary do (the dictionary is lexicographic in (-, 0, +), impossible last)."""
        log_sym, log_real, log_imp = self._parts(scores)
        sym = scores[..., :-1].unflatten(-1, (self.m, 3))
        if rule == "argmax":
            best = sym.argmax(dim=-1)  # (..., m)
            impossible = scores[..., -1] > sym.amax(dim=-1).sum(dim=-1)
        elif rule == "min_distance":
            best, impossible = self._least_distance(log_sym, log_real, log_imp)
        else:
            raise ValueError(f"rule must be 'argmax' or 'min_distance', got {rule!r}")
        chosen = log_sym.gather(-1, best.unsqueeze(-1)).squeeze(-1).sum(dim=-1) + log_real
        values = torch.tensor(_VALUES, dtype=torch.int8, device=scores.device)[best]
        index = masi_fast.qtc_index(values.cpu().numpy(), self.variant).astype(np.int64)
        states = torch.from_numpy(index).to(scores.device)
        states = torch.where(impossible, torch.full_like(states, self.n_classes - 1), states)
        return states, torch.where(impossible, log_imp, chosen)

    @staticmethod
    def _least_distance(
        log_sym: torch.Tensor, log_real: torch.Tensor, log_imp: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per symbol the value u of least E|q - u| (q = 10 when the state is impossible),
        and whether "impossible" costs less than the real state they make."""
        p_sym = log_sym.exp()  # (..., m, 3)
        p_real, p_imp = log_real.exp()[..., None, None], log_imp.exp()[..., None, None]
        values = torch.tensor(_VALUES, dtype=p_sym.dtype, device=p_sym.device)
        gap = (values[:, None] - values[None, :]).abs()  # |v - u|
        far = (masi_fast.IMPOSSIBLE - values).abs()  # |10 - u|
        flat = p_sym.reshape(-1, 3)  # one 2-D product (a batch of 3 x 3 products is slow)
        spread = (flat @ gap).view(p_sym.shape)
        cost = p_real * spread + p_imp * far  # (..., m, 3): expected cost of u
        best = cost.argmin(dim=-1)
        real_cost = cost.amin(dim=-1).sum(dim=-1)
        imp_cost = p_real[..., 0, 0] * (flat @ far).view(p_sym.shape[:-1]).sum(dim=-1)
        return best, imp_cost < real_cost


__all__ = ["OUTPUTS", "FactoredHead", "symbol_onehots"]
