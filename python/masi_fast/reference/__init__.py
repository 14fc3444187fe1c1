"""Pure-Python/numpy reference implementations, written straight from the definitions.

Readable rather than fast: the oracle that the Rust kernels are tested against.
"""

from __future__ import annotations

# --- qtc -----------------------------------------------------------------------------------
from . import chains, qtc
from .qtc import (
    DistanceStats,
    conceptual_distance,
    distance_stats,
    encode_qtc,
    encode_qtc_indices,
    pair_state,
    qtc_index,
    qtc_symbols,
)

# --- scenes, loaders, transforms (issue: scenes) -------------------------------------------

# --- clusters and samples (issue: clusters) ------------------------------------------------

__all__ = [
    "DistanceStats",
    "chains",
    "conceptual_distance",
    "distance_stats",
    "encode_qtc",
    "encode_qtc_indices",
    "pair_state",
    "qtc",
    "qtc_index",
    "qtc_symbols",
]
