"""The Rust prediction path of a trained DA-RNN (``rust/src/darnn/``).

Used through :mod:`masi_model.model.fast`, which exports a torch model's weights into a
:class:`DarnnKernel` and makes its inputs; this module is the extension's public face for
that: the kernel class, the factored QTC output's decoding, the kernels' thread count and
their vector instruction set.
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


#: The vector instruction sets of the DA-RNN kernel, from none to the widest.
INSTRUCTION_SETS = ("plain", "avx2", "avx512")


def instruction_set() -> str:
    """The vector instructions the DA-RNN kernel runs with now: "plain", "avx2" (AVX2 and FMA)
    or "avx512" (AVX-512F too): the widest the CPU has, unless lowered by
    :func:`limit_instruction_set`. On one machine every level gives the same bits (the same
    operations in the same order, more lanes at once), but for a NaN's sign bit."""
    return _masi_fast.instruction_set()


def limit_instruction_set(widest: str) -> str:
    """Keep the DA-RNN kernel to at most ``widest`` (one of :data:`INSTRUCTION_SETS`) for the
    whole process, e.g. to compare the levels or to keep a CPU whose clock drops under 512-bit
    vectors on 256; the level now used (the CPU's own limit still holds). ``"avx512"`` lifts
    the limit."""
    if not isinstance(widest, str):
        raise TypeError(
            f"widest must be a str, one of {INSTRUCTION_SETS}, got {type(widest).__name__}"
        )
    if widest not in INSTRUCTION_SETS:
        raise ValueError(f"widest must be one of {INSTRUCTION_SETS}, got {widest!r}")
    return _masi_fast.limit_instruction_set(widest)


__all__ = [
    "INSTRUCTION_SETS",
    "RULES",
    "DarnnKernel",
    "decode_factored",
    "instruction_set",
    "limit_instruction_set",
    "thread_count",
]
