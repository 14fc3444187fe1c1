"""QTC encoding, dictionaries and the conceptual distance (Rust kernels behind numpy wrappers).

A QTC state of an ordered pair (k, l) at step t describes the motion from t-1 to t with m symbols
in {-1, 0, +1}: m = 2 for QTC_B ("b"), 4 for QTC_C1 ("c1"), 6 for QTC_C2 ("c2"). QTC_BC ("bc",
STRANDS QSRlib's ``qtcbcs``) is the C1 state while the two agents are within
``distance_threshold`` of each other at t and its B part (q1, q2) beyond; its states are stored
4 wide with q3 = q4 = ``NO_SYMBOL`` (9) in B mode. The state is *impossible* (every symbol
``IMPOSSIBLE`` = 10) at t = 0, on the diagonal k == l and wherever one of the four points is
missing (NaN). See the README for the exact definitions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .arguments import as_array, as_int_array, as_tracks, choice, flag, non_negative

IMPOSSIBLE: int = 10
#: q3 and q4 of a QTC_BC state in B mode (the two agents farther apart than the threshold).
NO_SYMBOL: int = 9
VARIANTS = ("b", "c1", "c2", "bc")
DEFINITIONS = ("paper", "qsrlib")
SYMBOLS = {"b": 2, "c1": 4, "c2": 6, "bc": 4}
#: QSRlib's default ``distance_threshold`` of ``qtcbcs`` (units of the positions).
BC_DISTANCE_THRESHOLD = 1.22
# The radial-cluster window encoders (masi_fast.samples) take the single calculi only.
_WINDOW_VARIANTS = ("b", "c1", "c2")
_SIZES = {"b": 10, "c1": 82, "c2": 730, "bc": 91}


def dictionary_size(variant: str) -> int:
    """Entries of the dictionary: 3**m real states plus the impossible one (10, 82, 730); 91 for
    QTC_BC (9 B states, 81 C states, impossible)."""
    return _SIZES[choice(variant, "variant", VARIANTS)]


def impossible_index(variant: str) -> int:
    """Index of the impossible state: the last entry (3**m; 90 for QTC_BC)."""
    return dictionary_size(variant) - 1


def dictionary(variant: str) -> np.ndarray:
    """All states of a dictionary in index order, int8 of shape (S, m): (3**m + 1, m) for
    "b", "c1" and "c2" (10, 82, 730 states), (91, 4) for "bc"."""
    return qtc_symbols(np.arange(dictionary_size(variant)), variant)


def _pairs(pairs: Any) -> np.ndarray:
    """``pairs`` as int64 (P, 2); the kernel checks that each is an agent column."""
    arr = as_int_array(pairs, "pairs")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ShapeError(f"pairs must have shape (P, 2) of agent columns (k, l), got {arr.shape}")
    return arr


def _options(
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
    *,
    variants: tuple[str, ...] = _WINDOW_VARIANTS,
) -> tuple[str, str, float, float]:
    """Checked QTC options (shared by the QTC and the window encoders)."""
    return (
        choice(variant, "variant", variants),
        choice(definition, "definition", DEFINITIONS),
        non_negative(threshold, "threshold"),
        non_negative(angle_threshold, "angle_threshold"),
    )


def _encode(
    tracks: Any,
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
    distance_threshold: float,
    pairs: Any,
    indices: bool,
) -> np.ndarray:
    arr = as_tracks(tracks)
    opts = _options(variant, definition, threshold, angle_threshold, variants=VARIANTS)
    dist = non_negative(distance_threshold, "distance_threshold")
    listed = None if pairs is None else _pairs(pairs)
    return _rs.encode(arr, listed, *opts, dist, indices)


def encode_qtc(
    tracks: Any,
    variant: str = "c1",
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    pairs: Any = None,
    distance_threshold: float = BC_DISTANCE_THRESHOLD,
) -> np.ndarray:
    """QTC symbols of every ordered pair of agents at every step.

    Args:
        tracks: (T, N, 2) positions in metres, NaN where an agent is absent; float32/float64
            (or integers), any strides.
        variant: "b" (2 symbols), "c1" (4), "c2" (6) or "bc" (QTC_BC, 4: the C1 state while
            the pair is within ``distance_threshold`` at t, else q1, q2 and ``NO_SYMBOL`` twice).
        definition: "paper" (q1/q2 from distances to the other's new position) or "qsrlib"
            (STRANDS QSRlib ``qtccs``: projection on the line drawn at t-1).
        threshold: metres within which a displacement or speed difference counts as 0.
        angle_threshold: radians within which the q6 angle difference counts as 0.
        pairs: optional (P, 2) integer array of ordered pairs (k, l) to encode.
        distance_threshold: "bc" only: pairs farther apart than this at t (``d > threshold``,
            as QSRlib) get their QTC_B state; QSRlib's default 1.22.

    Returns:
        int8 array (T, N, N, m), or (T, P, m) with ``pairs``; entry [t, k, l] is the state of
        the motion of k relative to l from t-1 to t.

    Raises:
        DTypeError: non-real ``tracks`` (complex, strings, objects, bools) or non-integer
            ``pairs`` (a ``TypeError``, as are non-numeric options).
        ShapeError: ``tracks`` not (T, N, 2) or ``pairs`` not (P, 2) (a ``ValueError``).
        ValueError: inf coordinates, unknown ``variant``/``definition``, negative or NaN
            thresholds, ``pairs`` outside 0..N-1.
        MemoryError: the output does not fit in memory.

    float64 input (including strided and negative-stride views) is read in place; the work
    runs in Rust on all cores with the GIL released.
    """
    return _encode(
        tracks, variant, definition, threshold, angle_threshold, distance_threshold, pairs, False
    )


def encode_qtc_indices(
    tracks: Any,
    variant: str = "c1",
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    pairs: Any = None,
    distance_threshold: float = BC_DISTANCE_THRESHOLD,
) -> np.ndarray:
    """Dictionary indices (uint16) of :func:`encode_qtc`'s states: (T, N, N) or (T, P)."""
    return _encode(
        tracks, variant, definition, threshold, angle_threshold, distance_threshold, pairs, True
    )


def qtc_index(symbols: Any, variant: str | None = None) -> np.ndarray:
    """Dictionary index (uint16) of states given as symbols on the last axis.

    The index is the position in lexicographic order over (-1, 0, +1):
    sum_i (q_i + 1) * 3**(m - i); the all-``IMPOSSIBLE`` state maps to 3**m. The variant is
    read from m = 2, 4 or 6 unless given; QTC_BC symbols (4 wide, ``NO_SYMBOL`` in q3 and q4
    of B states) need ``variant="bc"``: B states get 3 (q1 + 1) + (q2 + 1), C states 9 + their
    C1 index, impossible 90.
    """
    arr = as_array(symbols, "symbols", "must be a rectangular array of integers")
    if arr.dtype.kind not in "iu":
        raise DTypeError(f"symbols must be an integer array, got dtype {arr.dtype}")
    if variant is not None:
        choice(variant, "variant", VARIANTS)
    # The kernel checks the last axis (ShapeError) and that each lane is a state; this check
    # keeps the narrowing to int8 exact (300 must not become 44).
    allowed = (-1, 0, 1, IMPOSSIBLE, NO_SYMBOL) if variant == "bc" else (-1, 0, 1, IMPOSSIBLE)
    ok = np.isin(arr, allowed)
    if not ok.all():
        extra = f", or {NO_SYMBOL} (no side symbol)" if variant == "bc" else ""
        raise ValueError(
            f"symbols must be -1, 0, +1 or {IMPOSSIBLE} (impossible){extra}, "
            f"found {arr[~ok].flat[0]}"
        )
    return _rs.qtc_index(arr.astype(np.int8, copy=False), variant)


def qtc_symbols(indices: Any, variant: str) -> np.ndarray:
    """Symbols (int8, shape indices.shape + (m,)) of dictionary indices; inverse of qtc_index."""
    choice(variant, "variant", VARIANTS)
    return _rs.qtc_symbols(as_int_array(indices, "indices"), variant)


def _index_pair(a: Any, b: Any, variant: str) -> tuple[np.ndarray, np.ndarray]:
    choice(variant, "variant", VARIANTS)
    a_arr, b_arr = as_int_array(a, "a"), as_int_array(b, "b")
    # The range keeps the narrowing to uint16 exact; the kernel checks the shapes (ShapeError).
    top = impossible_index(variant)
    for name, arr in (("a", a_arr), ("b", b_arr)):
        if arr.size and (arr.min() < 0 or arr.max() > top):
            raise ValueError(f"{name} holds indices outside 0..{top} of the {variant} dictionary")
    return a_arr.astype(np.uint16), b_arr.astype(np.uint16)


def conceptual_distance(a: Any, b: Any, variant: str, *, masked: bool = False) -> np.ndarray:
    """Conceptual QTC distance d_QTC between true (``a``) and predicted (``b``) indices.

    Sum over symbols of |q_a - q_b| (0 vs +/- is 1, + vs - is 2), with impossible symbols taken
    literally as 10, as in the paper (so impossible vs a real C1 state is 36 to 44); for QTC_BC
    a side symbol that only one of the two states has (a B against a C state) counts 1. With
    ``masked``, positions whose true state is impossible give 0 (see :func:`distance_stats` to
    leave them out of means). Returns int64 of the common shape.
    """
    masked = flag(masked, "masked")
    a_arr, b_arr = _index_pair(a, b, variant)
    return _rs.conceptual_distance(a_arr, b_arr, variant, masked).astype(np.int64)


@dataclass(frozen=True)
class DistanceStats:
    """d_QTC over labels, horizon steps and samples: the paper's normalised mean, and the
    population std over those positions (not the paper's σ, which is smaller than any std of
    whole numbers can be at its means: likely a spread of per-batch means)."""

    mean: float
    std: float
    count: int


def distance_stats(a: Any, b: Any, variant: str, *, masked: bool = False) -> DistanceStats:
    """Mean and (population) std of d_QTC over every position of ``a``/``b``.

    With ``masked``, positions whose true state is impossible are left out; if none is left,
    mean and std are NaN and count is 0.
    """
    masked = flag(masked, "masked")
    a_arr, b_arr = _index_pair(a, b, variant)
    d = _rs.conceptual_distance(a_arr, b_arr, variant, False).astype(np.float64)
    if masked:
        d = d[a_arr != impossible_index(variant)]
    if d.size == 0:
        return DistanceStats(float("nan"), float("nan"), 0)
    return DistanceStats(float(d.mean()), float(d.std()), int(d.size))
