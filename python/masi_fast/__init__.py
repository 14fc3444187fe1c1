"""masi_fast: Rust-accelerated qualitative spatial interactions (QTC) for crowded scenes.

The public API: QTC encoding and dictionaries (:mod:`masi_fast.qtc`), QSRlib-style state chains
(:mod:`masi_fast.chains`), scenes, loaders and frame transforms, radial clusters and training
samples. ``masi_fast.reference`` holds a plain Python/numpy implementation of every kernel,
used as the oracle of the tests.

Errors: an array argument of the wrong shape raises :class:`ShapeError` (a ``ValueError``), one
of the wrong dtype :class:`DTypeError` (a ``TypeError``), from the public functions' checks
(they convert every array before the Rust call) and the kernels' own checks alike; other bad
values raise ``ValueError``, an output too large for memory ``MemoryError``. The private
``_masi_fast`` bindings are not the API (a wrong dtype there is PyO3's plain ``TypeError``).
"""

from __future__ import annotations

# --- errors --------------------------------------------------------------------------------
from ._masi_fast import DTypeError, ShapeError

# --- qtc -----------------------------------------------------------------------------------
# isort: split
from .qtc import (
    BC_DISTANCE_THRESHOLD,
    DEFINITIONS,
    IMPOSSIBLE,
    NO_SYMBOL,
    VARIANTS,
    DistanceStats,
    conceptual_distance,
    dictionary,
    dictionary_size,
    distance_stats,
    encode_qtc,
    encode_qtc_indices,
    impossible_index,
    qtc_index,
    qtc_symbols,
)

# --- chains (QSRlib-style: validated, collapsed) ------------------------------------------
# isort: split
from .chains import (
    Chains,
    chain_records,
    is_valid_chain,
    legal_transitions,
    qtc_chains,
    state_strings,
    write_chains,
)

# --- scenes, loaders, transforms -----------------------------------------------------------
# isort: split
from .loaders import load_csv, load_ethucy, load_jrdb, load_trajnet
from .loaders.records import natural_key
from .objects import load_objects
from .scene import Scene
from .sim import simulate_cafe
from .transform import to_local, to_world, yaw_from_quaternion

# --- clusters and samples ------------------------------------------------------------------
# isort: split
from .own_tracks import strangers_own_tracks
from .samples import (
    SampleIndex,
    Samples,
    build_samples,
    coord_windows,
    frame_samples,
    qtc_from_coords,
    qtc_windows,
)
from .velocity import velocity_states

__version__ = "0.1.0"

__all__ = [
    "DTypeError",
    "ShapeError",
    # --- qtc
    "BC_DISTANCE_THRESHOLD",
    "DEFINITIONS",
    "IMPOSSIBLE",
    "NO_SYMBOL",
    "VARIANTS",
    "DistanceStats",
    "conceptual_distance",
    "dictionary",
    "dictionary_size",
    "distance_stats",
    "encode_qtc",
    "encode_qtc_indices",
    "impossible_index",
    "qtc_index",
    "qtc_symbols",
    # --- chains
    "Chains",
    "chain_records",
    "is_valid_chain",
    "legal_transitions",
    "qtc_chains",
    "state_strings",
    "write_chains",
    # --- clusters
    "SampleIndex",
    "Samples",
    "build_samples",
    "coord_windows",
    "frame_samples",
    "qtc_from_coords",
    "velocity_states",
    "strangers_own_tracks",
    "qtc_windows",
    # --- scenes
    "Scene",
    "load_csv",
    "load_ethucy",
    "load_jrdb",
    "load_objects",
    "load_trajnet",
    "natural_key",
    "simulate_cafe",
    "to_local",
    "to_world",
    "yaw_from_quaternion",
]
