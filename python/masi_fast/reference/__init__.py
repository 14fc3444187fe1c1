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

# The frame transforms and the clusters / windows are the modules ``reference.transform`` and
# ``reference.cluster`` (imported by name: their functions share names with masi_fast's).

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
