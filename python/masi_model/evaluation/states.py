"""What a categorical model's output becomes: its predicted QTC states, their probabilities,
and the rule for fake series (:func:`masi_model.evaluation.scoring.predict_batch` calls it)."""

from __future__ import annotations

import numpy as np
import torch

from ..model import fast
from ..model.darnn import DARNN


def states(
    model: DARNN,
    x: torch.Tensor,
    engine: str | None,
    with_probs: bool,
    prior: torch.Tensor | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(predicted states (B, T_f, n) int64, their probabilities float32, the softmax over
    the dictionary (B, T_f, n, C) float32 when asked for) of a categorical model. The
    factored output is decoded from its symbol scores (:meth:`FactoredHead.decode`, or its
    Rust twin with the Rust engine), never through the C logits unless ``with_probs``.
    ``prior``: the velocity skip's states (B, T_f, n), for a model that has it."""
    engine = "rust" if fast.uses_kernel(model, x, engine) else "torch"
    with torch.no_grad():
        if model.head is not None:
            if engine == "rust":  # masi_fast's decoding, the same rule, in the kernel's call
                scores, pred, log_p = fast.forward_decoded(model, x, prior)
            else:
                scores = fast.forward(model, x, engine=engine, raw=True, prior=prior)
                pred, log_p = model.head.decode(scores, model.decode_rule)
            logits = model.head.logits(scores) if with_probs else None
        else:
            logits = fast.forward(model, x, engine=engine, prior=prior)
            pred = model.decode(logits)
            log_p = torch.log_softmax(logits, dim=-1).gather(-1, pred[..., None])[..., 0]
        probs = torch.softmax(logits.float(), dim=-1).cpu().numpy() if with_probs else None
        chosen = log_p.exp().float().cpu().numpy()
    return pred.cpu().numpy(), chosen, probs


def fake_series_absent(
    x: np.ndarray,
    impossible: int,
    pred: np.ndarray,
    probs: np.ndarray | None,
    chosen: np.ndarray,
    prior: np.ndarray | None = None,
) -> None:
    """A series impossible over the whole history (a fake series: no member there) is
    predicted impossible over the horizon, as the labels of F^ts rule a series missing at the
    last observed step absent: the network learns nothing about such series (``mask_fake``
    leaves them out of the loss), and persistence says the same. ``pred`` (B, T_f, n), the
    predicted states' probabilities ``chosen`` (B, T_f, n) and ``probs`` (B, T_f, n, C) are
    changed in place. With the velocity skip's ``prior`` (B, T_f, n), a series is fake only
    where constant velocity has it absent too (a member who has just come within R has no
    real QTC state yet, but a position the prior extrapolates): a zero output layer is then
    exactly the prior."""
    fake = (x == impossible).all(axis=1)  # (B, n)
    if prior is not None:
        fake &= (prior == impossible).all(axis=1)
    if not fake.any():
        return
    b, j = fake.nonzero()
    pred[b, :, j] = impossible
    chosen[b, :, j] = 1.0
    if probs is not None:
        probs[b, :, j] = 0.0
        probs[b, :, j, impossible] = 1.0


__all__ = ["fake_series_absent", "states"]
