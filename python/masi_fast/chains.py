"""QTC state chains as STRANDS QSRlib users know them: validated, collapsed, mapped to time.

A pair's *chain* is its sequence of QTC states without the leading and trailing impossible
steps (step 0, an agent not yet or no longer there). Like QSRlib (``validate=True``,
``no_collapse=False`` by default), masi then

* *collapses* consecutive equal states into one (``collapse=True``);
* *validates* (``validate=True``, after collapsing, as QSRlib): where a transition breaks QTC's
  conceptual neighbourhood (a symbol jumps between - and +, or of two symbols only one is
  nonzero before and only the other after), QSRlib's intermediate state is inserted.

Every chain state keeps the first and last step it covers; an inserted state covers none
(``last == first - 1``, ``first`` being the step of the state after it). An agent missing inside
the chain does not split it: the gap is the impossible state (one per step, or one for the whole
gap when collapsed), and transitions into or out of it are never validated. The README
("State chains") has the rule in full.
"""

from __future__ import annotations

import csv
import io
import json
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .arguments import as_array, as_int_array, choice, flag
from .atomic import write_text
from .qtc import IMPOSSIBLE, NO_SYMBOL, SYMBOLS, VARIANTS, impossible_index, qtc_symbols

SIGNS = {-1: "-", 0: "0", 1: "+"}


@dataclass(frozen=True, eq=False)
class Chains:
    """The chains of many pairs, laid end to end (like a CSR matrix).

    Chain ``p`` (pairs in C order of ``pair_shape``) is ``states[offsets[p]:offsets[p + 1]]``,
    with ``first`` and ``last`` the steps each of its states covers (``last < first`` for a
    state inserted by validation).
    """

    variant: str
    states: np.ndarray  #: (L,) uint16 dictionary indices
    first: np.ndarray  #: (L,) int64 first step covered
    last: np.ndarray  #: (L,) int64 last step covered (first - 1: an inserted state)
    offsets: np.ndarray  #: (P + 1,) int64
    pair_shape: tuple[int, ...]  #: () one pair, (P,) listed pairs, (N, N) all ordered pairs
    validate: bool
    collapse: bool

    def __len__(self) -> int:
        """Number of pairs."""
        return len(self.offsets) - 1

    @property
    def lengths(self) -> np.ndarray:
        """(pair_shape) int64: number of states of each chain."""
        return np.diff(self.offsets).reshape(self.pair_shape)

    @property
    def inserted(self) -> np.ndarray:
        """(L,) bool: states inserted by validation (they cover no step)."""
        return self.last < self.first

    def _pair(self, pair: tuple[int, ...]) -> int:
        """Flat pair number of an index into ``pair_shape`` (negative indices count back)."""
        if len(pair) != len(self.pair_shape):
            raise ValueError(
                f"a pair of these chains is {len(self.pair_shape)} indices "
                f"(pair_shape {self.pair_shape}), got {pair}"
            )
        flat = 0
        for i, n in zip(pair, self.pair_shape):
            if isinstance(i, bool | np.bool_) or not isinstance(i, numbers.Integral):
                raise TypeError(f"a pair's indices must be integers, got {pair!r}")
            if not -n <= int(i) < n:
                raise IndexError(f"pair {pair} outside pair_shape {self.pair_shape}")
            flat = flat * n + int(i) % n
        return flat

    def span(self, *pair: int) -> slice:
        """The slice of ``states``/``first``/``last`` holding one pair's chain."""
        p = self._pair(pair)
        return slice(int(self.offsets[p]), int(self.offsets[p + 1]))

    def chain(self, *pair: int) -> np.ndarray:
        """One pair's chain (uint16 indices); ``chains.chain(k, l)`` for all-pairs chains."""
        return self.states[self.span(*pair)]

    def symbols(self) -> np.ndarray:
        """(L, m) int8 symbols of every chain state."""
        return qtc_symbols(self.states, self.variant)

    def times(self, timestamps: Any) -> tuple[np.ndarray, np.ndarray]:
        """(first, last) times of every chain state from the scene's per-step timestamps (an
        inserted state lies between its ``last`` and its ``first`` time)."""
        steps = int(max(self.first.max(), self.last.max())) + 1 if len(self.states) else 0
        expected = f"must be one time per step of the scene (at least {steps})"
        ts = as_array(timestamps, "timestamps", expected)
        if ts.dtype.kind not in "fiu":  # float() of "a" names no argument
            raise DTypeError(f"timestamps must be real numbers, one per step, got dtype {ts.dtype}")
        ts = ts.astype(np.float64, copy=False)
        if ts.ndim != 1 or len(ts) < steps:
            raise ValueError(f"timestamps {expected}, got shape {ts.shape}")
        return ts[self.first], ts[self.last]

    def is_valid(self) -> np.ndarray:
        """(pair_shape) bool: whether every transition of each chain is legal."""
        legal = legal_transitions(self.variant)
        ok = legal[self.states[:-1], self.states[1:]] if len(self.states) else np.ones(0, bool)
        # Transitions across a boundary between two chains do not count.
        bounds = self.offsets[1:-1]
        bounds = bounds[(bounds > 0) & (bounds < len(self.states))]
        ok = ok.copy()
        ok[bounds - 1] = True
        bad = np.flatnonzero(~ok)
        pair_of_bad = np.searchsorted(self.offsets, bad, side="right") - 1
        out = np.ones(len(self), dtype=bool)
        out[pair_of_bad] = False
        return out.reshape(self.pair_shape)


def _outside(arr: np.ndarray, variant: str) -> ValueError | None:
    """The error of the first index of ``arr`` outside the dictionary, at its position in
    the array given (None when every index is inside)."""
    top = impossible_index(variant)
    if not arr.size or (arr.min() >= 0 and arr.max() <= top):
        return None
    at = tuple(int(i) for i in np.argwhere((arr < 0) | (arr > top))[0])
    where = ", ".join(map(str, at))
    return ValueError(
        f"indices[{where}] = {arr[at]} is outside the {variant} dictionary (0..{top})"
    )


def _indices_2d(indices: Any, variant: str) -> tuple[np.ndarray, tuple[int, ...]]:
    """(T, P) uint16 indices (a view when possible) and the pair shape."""
    arr = as_array(indices, "indices", "must be a rectangular array of integers")
    if arr.dtype != np.uint16:
        arr = as_int_array(arr, "indices")
    # The shape before the values: a scalar is refused for what it is, whatever its value.
    if arr.ndim == 0:
        raise ShapeError("indices must have a step axis first: (T,), (T, P) or (T, N, N)")
    if arr.dtype != np.uint16:  # uint16 is read in place; the kernel checks its values
        err = _outside(arr, variant)
        if err is not None:
            raise err
        arr = arr.astype(np.uint16)
    pair_shape = tuple(int(n) for n in arr.shape[1:])
    return arr.reshape(arr.shape[0], int(np.prod(pair_shape, dtype=np.int64))), pair_shape


def qtc_chains(
    indices: Any, variant: str, *, validate: bool = True, collapse: bool = True
) -> Chains:
    """The state chain of every pair, from per-step dictionary indices.

    Args:
        indices: per-step states of :func:`masi_fast.encode_qtc_indices`: (T, N, N) for all
            ordered pairs, (T, P) for listed pairs or (T,) for one; any integer dtype (uint16
            is read in place).
        variant: the dictionary of the indices: "b", "c1", "c2" or "bc".
        validate: insert QSRlib's intermediate state into every illegal transition (QSRlib's
            ``validate``, default True there too).
        collapse: merge consecutive equal states (QSRlib's ``no_collapse=False``, its default).

    Returns:
        :class:`Chains`, pairs in the order of ``indices.shape[1:]``; the diagonal and pairs
        never both present have empty chains.

    Raises:
        TypeError: non-integer ``indices`` or non-bool options.
        ValueError: an unknown variant, ``indices`` outside its dictionary or without a step
            axis.

    Collapsing and validation run in Rust, pairs in parallel, with the GIL released.
    """
    choice(variant, "variant", VARIANTS)
    validate, collapse = flag(validate, "validate"), flag(collapse, "collapse")
    arr, pair_shape = _indices_2d(indices, variant)
    try:
        states, first, last, offsets = _rs.qtc_chains(arr, variant, validate, collapse)
    except ValueError:  # uint16 input: the position in the caller's shape, not the (T, P) view's
        err = _outside(arr.reshape(arr.shape[:1] + pair_shape), variant)
        if err is None:
            raise
        raise err from None
    return Chains(variant, states, first, last, offsets, pair_shape, validate, collapse)


def legal_transitions(variant: str) -> np.ndarray:
    """(S, S) bool matrix of a dictionary: ``[a, b]`` says whether a state may follow another.

    The diagonal is True, and so is every transition into or out of the impossible state (a
    gap in the data, never validated).
    """
    return _rs.legal_transitions(choice(variant, "variant", VARIANTS))


def is_valid_chain(states: Any, variant: str) -> bool:
    """Whether every transition of one chain (a sequence of dictionary indices) is legal."""
    arr = as_int_array(states, "states").ravel()
    top = impossible_index(variant)
    if arr.size and (arr.min() < 0 or arr.max() > top):
        raise ValueError(f"states hold indices outside 0..{top} of the {variant} dictionary")
    legal = legal_transitions(variant)
    return bool(legal[arr[:-1], arr[1:]].all()) if arr.size > 1 else True


def state_strings(indices: Any, variant: str) -> list[str]:
    """States in QSRlib's notation (``"-,0,+,0"``; a QTC_BC B state ``"-,0"``); the impossible
    state is ``"impossible"``."""
    symbols = qtc_symbols(np.asarray(indices).ravel(), variant).tolist()
    out = []
    for q in symbols:
        if q[0] == IMPOSSIBLE:
            out.append("impossible")
        else:
            out.append(",".join(SIGNS[s] for s in q if s != NO_SYMBOL))
    return out


def _pair_columns(chains: Chains, pairs: Any) -> np.ndarray:
    """(P, 2) agent columns (k, l) of every chain."""
    if pairs is not None:
        arr = as_int_array(pairs, "pairs")
        if arr.shape != (len(chains), 2):
            raise ShapeError(
                f"pairs must have shape ({len(chains)}, 2), one (k, l) per chain, got {arr.shape}"
            )
        if arr.size and arr.min() < 0:
            raise ValueError(f"pairs must be agent columns >= 0, got {int(arr.min())}")
        return arr
    if len(chains.pair_shape) != 2 or chains.pair_shape[0] != chains.pair_shape[1]:
        raise ValueError(
            f"chains of pair_shape {chains.pair_shape} are not all ordered pairs (N, N): "
            "pass pairs, the (P, 2) agent columns they were encoded for"
        )
    k, l = np.unravel_index(np.arange(len(chains)), chains.pair_shape)
    return np.stack([k, l], axis=1)


class _ColumnNames:
    """An agent column's name when no ids are given: its number as text."""

    def __getitem__(self, col: Any) -> str:
        return str(int(col))


def _id_names(ids: Any) -> list[str]:
    """The agent ids as text, one per column; a str is refused (it would name agent 0 by its
    first letter), as is anything not iterable (5, a 0-d array)."""
    expected = "ids must be a sequence of agent ids, one per column (a list or 1-D array)"
    if isinstance(ids, str | bytes):
        raise TypeError(f"{expected}, got {type(ids).__name__}")
    try:
        return [str(i) for i in ids]
    except TypeError:  # "'int' object is not iterable" names no argument
        raise TypeError(f"{expected}, got {type(ids).__name__}") from None


def chain_records(
    chains: Chains, *, ids: Any = None, timestamps: Any = None, pairs: Any = None
) -> list[dict[str, Any]]:
    """One record per non-empty chain: ``k``, ``l`` (agent ids), QSRlib-style ``states``
    (None for impossible), ``indices``, ``first_frame``, ``last_frame`` and, with
    ``timestamps``, ``first_time_s`` and ``last_time_s``."""
    cols = _pair_columns(chains, pairs)
    n_agents = int(cols.max()) + 1 if cols.size else 0
    if ids is None:  # a column's own number, made for the columns used (one may be 2**40)
        names: Any = _ColumnNames()
    else:
        names = _id_names(ids)
        if len(names) < n_agents:
            raise ValueError(f"ids names {len(names)} agents, the chains have {n_agents}")
    strings = state_strings(chains.states, chains.variant)
    times = None if timestamps is None else chains.times(timestamps)
    out = []
    for p in np.flatnonzero(np.diff(chains.offsets) > 0).tolist():
        a, b = int(chains.offsets[p]), int(chains.offsets[p + 1])
        rec: dict[str, Any] = {
            "k": names[cols[p, 0]],
            "l": names[cols[p, 1]],
            "states": [None if s == "impossible" else s for s in strings[a:b]],
            "indices": chains.states[a:b].tolist(),
            "first_frame": chains.first[a:b].tolist(),
            "last_frame": chains.last[a:b].tolist(),
        }
        if times is not None:
            rec["first_time_s"] = times[0][a:b].tolist()
            rec["last_time_s"] = times[1][a:b].tolist()
        out.append(rec)
    return out


def write_chains(
    path: str | Path,
    chains: Chains,
    *,
    ids: Any = None,
    timestamps: Any = None,
    pairs: Any = None,
) -> Path:
    """Write chains to ``.csv`` (one row per chain state) or ``.json`` (one record per pair).

    CSV columns: ``k,l,position,index,q1..qm,first_frame,last_frame[,first_time_s,last_time_s],
    inserted``; ``position`` counts from 1 within a pair's chain, as QSRlib's renumbered
    timestamps; QTC_BC B states leave q3, q4 empty, the impossible state has every q = 10.
    JSON: ``{"variant", "validate", "collapse", "chains": [chain_records(...)]}``. Pairs with an
    empty chain are left out. ``ids`` names the agent columns, ``pairs`` gives the (P, 2) agent
    columns of chains not computed for all ordered pairs. Written atomically.
    """
    out = Path(path)
    if out.suffix.lower() not in (".csv", ".json"):
        raise ValueError(f"chains file {out} must end in .csv or .json")
    write_text(out, chains_text(chains, out.suffix, ids=ids, timestamps=timestamps, pairs=pairs))
    return out


def chains_text(
    chains: Chains,
    suffix: str,
    *,
    ids: Any = None,
    timestamps: Any = None,
    pairs: Any = None,
) -> str:
    """What :func:`write_chains` writes to a file ending in ``suffix`` (".csv" or ".json"),
    as text (to write it beside other outputs in one atomic step)."""
    suffix = suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ValueError(f"chains file must end in .csv or .json, got {suffix!r}")
    records = chain_records(chains, ids=ids, timestamps=timestamps, pairs=pairs)
    if suffix == ".json":
        doc = {
            "variant": chains.variant,
            "validate": chains.validate,
            "collapse": chains.collapse,
            "chains": records,
        }
        return json.dumps(doc) + "\n"
    m = SYMBOLS[chains.variant]
    timed = timestamps is not None
    header = ["k", "l", "position", "index", *(f"q{i + 1}" for i in range(m))]
    header += ["first_frame", "last_frame"]
    header += ["first_time_s", "last_time_s"] if timed else []
    header.append("inserted")
    symbols = chains.symbols().tolist()
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    starts = np.flatnonzero(np.diff(chains.offsets) > 0)
    for rec, p in zip(records, starts.tolist()):
        base = int(chains.offsets[p])
        for pos, (index, first, last) in enumerate(
            zip(rec["indices"], rec["first_frame"], rec["last_frame"])
        ):
            q = ["" if s == NO_SYMBOL else s for s in symbols[base + pos]]
            row = [rec["k"], rec["l"], pos + 1, index, *q, first, last]
            if timed:
                row += [f"{rec['first_time_s'][pos]:.6f}", f"{rec['last_time_s'][pos]:.6f}"]
            row.append(int(last < first))
            writer.writerow(row)
    return buf.getvalue()
