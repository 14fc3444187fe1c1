"""Pure-Python QTC_BC, legal transitions and state chains, written from the rules.

The oracle of :mod:`masi_fast.chains` and of the "bc" variant: plain loops over tuples of
symbols, one step of the definitions per line (see the README, "State chains").

QTC_BC (STRANDS QSRlib's ``qtcbcs``): the C1 state of a pair while the agents are within
``distance_threshold`` of each other at step t (``sqrt(dx*dx + dy*dy) <= threshold``), its B
part (q1, q2) when farther apart. Stored 4 wide, q3 = q4 = ``NO_SYMBOL`` for a B state;
dictionary: the 9 B states, the 81 C states, impossible (90).

Chains: the per-step states of a pair without its leading and trailing impossible steps;
*collapsing* merges consecutive equal states (first step of the first, last of the last);
*validation* (after collapsing, as QSRlib) inserts QSRlib's intermediate state between two
consecutive real states whose transition is illegal; it covers no step (``last = first - 1``,
``first`` the step of the state after it).
"""

from __future__ import annotations

import math
from itertools import product
from typing import Any

import numpy as np

from .qtc import IMPOSSIBLE, SYMBOLS, pair_state

NO_SYMBOL = 9
State = tuple[int, ...]


# --- QTC_BC --------------------------------------------------------------------------------


def bc_states() -> list[State]:
    """The QTC_BC dictionary in index order: 9 B states, 81 C states, impossible."""
    b = [(q1, q2, NO_SYMBOL, NO_SYMBOL) for q1, q2 in product((-1, 0, 1), repeat=2)]
    c = list(product((-1, 0, 1), repeat=4))
    return b + c + [(IMPOSSIBLE,) * 4]


def dictionary_states(variant: str) -> list[State]:
    """Every state of a dictionary in index order (lexicographic over -, 0, +; impossible last)."""
    if variant == "bc":
        return bc_states()
    return list(product((-1, 0, 1), repeat=SYMBOLS[variant])) + [(IMPOSSIBLE,) * SYMBOLS[variant]]


def bc_pair_state(
    k0: tuple[float, float],
    k1: tuple[float, float],
    l0: tuple[float, float],
    l1: tuple[float, float],
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    distance_threshold: float = 1.22,
) -> State:
    """QTC_BC state of the motion k0 -> k1 against l0 -> l1."""
    c = pair_state(k0, k1, l0, l1, "c1", definition, threshold, angle_threshold)
    if c[0] == IMPOSSIBLE:
        return c
    dx, dy = k1[0] - l1[0], k1[1] - l1[1]
    if math.sqrt(dx * dx + dy * dy) > distance_threshold:
        return (c[0], c[1], NO_SYMBOL, NO_SYMBOL)
    return c


def encode_bc(
    tracks: Any,
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
    distance_threshold: float = 1.22,
    pairs: Any = None,
) -> np.ndarray:
    """Reference of ``masi_fast.encode_qtc(tracks, "bc", ...)``: int8 (T, N, N, 4) or (T, P, 4)."""
    arr = np.asarray(tracks, dtype=np.float64)
    t_len, n = arr.shape[0], arr.shape[1]
    pair_list = (
        [(k, l) for k in range(n) for l in range(n)]
        if pairs is None
        else [(int(k), int(l)) for k, l in np.asarray(pairs).reshape(-1, 2)]
    )
    out = np.full((t_len, len(pair_list), 4), IMPOSSIBLE, dtype=np.int8)
    pts = arr.tolist()
    for t in range(1, t_len):
        for i, (k, l) in enumerate(pair_list):
            if k != l:
                out[t, i] = bc_pair_state(
                    tuple(pts[t - 1][k]),
                    tuple(pts[t][k]),
                    tuple(pts[t - 1][l]),
                    tuple(pts[t][l]),
                    definition,
                    float(threshold),
                    float(angle_threshold),
                    float(distance_threshold),
                )
    return out.reshape(t_len, n, n, 4) if pairs is None else out


def state_index(symbols: Any, variant: str) -> np.ndarray:
    """Dictionary indices (int64) of symbols on the last axis, by lookup in the dictionary."""
    position = {s: i for i, s in enumerate(dictionary_states(variant))}
    arr = np.asarray(symbols, dtype=np.int64)
    m = arr.shape[-1]
    flat = [position[tuple(row)] for row in arr.reshape(-1, m).tolist()]
    return np.asarray(flat, dtype=np.int64).reshape(arr.shape[:-1])


def state_symbols(indices: Any, variant: str) -> np.ndarray:
    """Symbols (int8, indices.shape + (m,)) of dictionary indices."""
    states = dictionary_states(variant)
    arr = np.asarray(indices, dtype=np.int64)
    out = np.array([states[i] for i in arr.ravel().tolist()], dtype=np.int8)
    return out.reshape(*arr.shape, len(states[0]))


def conceptual_distance(a: Any, b: Any, variant: str) -> np.ndarray:
    """sum_i |q_a,i - q_b,i|, impossible symbols as 10, a symbol only one state has counts 1."""
    states = dictionary_states(variant)
    arr_a, arr_b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)

    def one(x: int, y: int) -> int:
        return int(x != y) if NO_SYMBOL in (x, y) else abs(x - y)

    d = [
        sum(one(x, y) for x, y in zip(states[i], states[j]))
        for i, j in zip(arr_a.ravel().tolist(), arr_b.ravel().tolist())
    ]
    return np.asarray(d, dtype=np.int64).reshape(arr_a.shape)


# --- transitions ---------------------------------------------------------------------------


def _both(a: State, b: State, i: int) -> bool:
    return a[i] != NO_SYMBOL and b[i] != NO_SYMBOL


def legal(a: State, b: State) -> bool:
    """Whether a -> b respects QTC's conceptual neighbourhood (impossible: always legal).

    1. No symbol goes from - to + or back.
    2. No two symbols i, j where, of the two, only q_i is nonzero before and only q_j after.
    Symbols absent from either state (QTC_BC in B mode) are not compared.
    """
    if a[0] == IMPOSSIBLE or b[0] == IMPOSSIBLE:
        return True
    m = len(a)
    for i in range(m):
        if _both(a, b, i) and abs(a[i] - b[i]) == 2:
            return False
    for i in range(m):
        for j in range(m):
            if i == j or not (_both(a, b, i) and _both(a, b, j)):
                continue
            if a[i] != 0 and a[j] == 0 and b[i] == 0 and b[j] != 0:
                return False
    return True


def intermediate(a: State, b: State) -> State | None:
    """QSRlib's intermediate state for a -> b, or None when b needs none.

    Start from b; set to 0 every symbol that jumps between - and + from a; then for each pair of
    symbol positions i < j in order, where a and the state so far each have exactly one nonzero
    symbol of the two and differ on them, set both to 0. Inserted when it differs from b.
    """
    if a[0] == IMPOSSIBLE or b[0] == IMPOSSIBLE:
        return None
    ins = list(b)
    m = len(b)
    for i in range(m):
        if _both(a, tuple(ins), i) and abs(a[i] - ins[i]) > 1:
            ins[i] = 0
    for i in range(m):
        for j in range(i + 1, m):
            if NO_SYMBOL in (a[i], a[j], ins[i], ins[j]):
                continue
            before = abs(a[i]) + abs(a[j])
            after = abs(ins[i]) + abs(ins[j])
            if before == 1 and after == 1 and (a[i], a[j]) != (ins[i], ins[j]):
                ins[i] = ins[j] = 0
    return None if tuple(ins) == b else tuple(ins)


def legal_transitions(variant: str) -> np.ndarray:
    """(S, S) bool: entry [a, b] says whether the transition a -> b is legal."""
    states = dictionary_states(variant)
    return np.array([[legal(a, b) for b in states] for a in states], dtype=bool)


def is_valid_chain(states: Any, variant: str) -> bool:
    """Whether every transition of a chain of indices is legal."""
    table = dictionary_states(variant)
    seq = [table[i] for i in np.asarray(states, dtype=np.int64).ravel().tolist()]
    return all(legal(a, b) for a, b in zip(seq, seq[1:]))


# --- chains --------------------------------------------------------------------------------


def chain(
    column: Any, variant: str, *, validate: bool = True, collapse: bool = True
) -> list[tuple[int, int, int]]:
    """One pair's chain from its per-step indices: a list of (index, first step, last step)."""
    states = dictionary_states(variant)
    impossible = len(states) - 1
    col = np.asarray(column, dtype=np.int64).tolist()
    real = [t for t, s in enumerate(col) if s != impossible]
    if not real:
        return []
    # One entry per step from the first to the last real one.
    entries = [(col[t], t, t) for t in range(real[0], real[-1] + 1)]
    if collapse:
        merged: list[tuple[int, int, int]] = []
        for s, first, last in entries:
            if merged and merged[-1][0] == s:
                merged[-1] = (s, merged[-1][1], last)
            else:
                merged.append((s, first, last))
        entries = merged
    if validate:
        out = [entries[0]]
        for (a, _, _), (b, first, last) in zip(entries, entries[1:]):
            ins = intermediate(states[a], states[b])
            if ins is not None:
                out.append((states.index(ins), first, first - 1))
            out.append((b, first, last))
        entries = out
    return entries


def qtc_chains(
    indices: Any, variant: str, *, validate: bool = True, collapse: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Chains of every pair of (T,), (T, P) or (T, N, N) indices, laid end to end in pair
    order: (states, first, last, offsets)."""
    arr = np.asarray(indices, dtype=np.int64)
    cols = arr.reshape(arr.shape[0], int(np.prod(arr.shape[1:], dtype=np.int64)))
    states, first, last, offsets = [], [], [], [0]
    for p in range(cols.shape[1]):
        for s, f, l in chain(cols[:, p], variant, validate=validate, collapse=collapse):
            states.append(s)
            first.append(f)
            last.append(l)
        offsets.append(len(states))
    return (
        np.asarray(states, dtype=np.int64),
        np.asarray(first, dtype=np.int64),
        np.asarray(last, dtype=np.int64),
        np.asarray(offsets, dtype=np.int64),
    )
