"""The network: the DA-RNN (input-attention encoder, temporal-attention decoder), its option
checks, the folded decoder for prediction, the factored QTC output, the coordinate frames and
residual rules of F^ts, the decoding of QTC logits, and where a model runs."""

from __future__ import annotations

from .. import require_torch

require_torch()

from .darnn import DARNN  # noqa: E402  (after the torch check)

__all__ = ["DARNN"]
