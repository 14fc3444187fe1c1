"""The Rust prediction path of a trained DA-RNN (``rust/src/darnn/``).

Used through :mod:`masi_model.model.fast`, which exports a torch model's weights into a
:class:`DarnnKernel` and makes its inputs; this module is the extension's public face for
that: the kernel class, the factored QTC output's decoding and the kernels' thread count.
"""

from __future__ import annotations

import numpy as np

from . import _masi_fast
from ._masi_fast import DarnnKernel

RULES = ("argmax", "min_distance")


def decode_factored(scores: np.ndarray, rule: str) -> tuple[np.ndarray, np.ndarray]:
    """(states (N,) int64, log p(state) (N,) float32) of a factored QTC output's ``scores``
    (N, 3m + 1) by ``rule`` ("argmax" or "min_distance"): the symbol-by-symbol decoding of
    ``masi_model.model.qtc_head.FactoredHead.decode``, ties to the lower dictionary index."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    arr = np.asarray(scores)
    if arr.ndim != 2:
        raise ValueError(f"scores must have shape (N, 3m + 1), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(f"scores must hold floats, got dtype {arr.dtype}")
    return _masi_fast.decode_factored(np.ascontiguousarray(arr, dtype=np.float32), rule)


def thread_count() -> int:
    """How many threads the kernels split their work over (rayon's pool: the cores, or
    ``RAYON_NUM_THREADS``)."""
    return _masi_fast.thread_count()


__all__ = ["RULES", "DarnnKernel", "decode_factored", "thread_count"]
