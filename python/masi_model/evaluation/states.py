"""What a categorical model's output becomes: its predicted QTC states, their probabilities,
and the rule for fake series (:func:`masi_model.evaluation.scoring.predict_batch` calls it)."""

from __future__ import annotations

import numpy as np
import torch

from ..model import fast
from ..model.darnn import DARNN


def states(
    model: DARNN, x: torch.Tensor, engine: str | None, with_probs: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(predicted states (B, T_f, n) int64, their probabilities float32, the softmax over
    the dictionary (B, T_f, n, C) float32 when asked for) of a categorical model. The
    factored output is decoded from its symbol scores (:meth:`FactoredHead.decode`, or its
    Rust twin with the Rust engine), never through the C logits unless ``with_probs``."""
    engine = "rust" if fast.uses_kernel(model, x, engine) else "torch"
    with torch.no_grad():
        if model.head is not None:
            scores = fast.forward(model, x, engine=engine, raw=True)
            if engine == "rust":  # masi_fast's decoding, the same rule
                pred, log_p = fast.decode_factored(scores, model.decode_rule)
            else:
                pred, log_p = model.head.decode(scores, model.decode_rule)
            logits = model.head.logits(scores) if with_probs else None
        else:
            logits = fast.forward(model, x, engine=engine)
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
) -> None:
    """A series impossible over the whole history (a fake series: no member there) is
    predicted impossible over the horizon, as the labels of F^ts rule a series missing at the
    last observed step absent: the network learns nothing about such series (``mask_fake``
    leaves them out of the loss), and persistence says the same. ``pred`` (B, T_f, n), the
    predicted states' probabilities ``chosen`` (B, T_f, n) and ``probs`` (B, T_f, n, C) are
    changed in place."""
    fake = (x == impossible).all(axis=1)  # (B, n)
    if not fake.any():
        return
    b, j = fake.nonzero()
    pred[b, :, j] = impossible
    chosen[b, :, j] = 1.0
    if probs is not None:
        probs[b, :, j] = 0.0
        probs[b, :, j, impossible] = 1.0


__all__ = ["fake_series_absent", "states"]
