"""Reference radial clusters and samples: plain loops over every pair at every step, O(T N^2).

Written straight from the definitions in :mod:`masi_fast.samples`; the oracle of the Rust
kernels. Nothing here calls the compiled extension: the QTC state of a pair comes from the
pure-Python :func:`masi_fast.reference.qtc.pair_state` and
:func:`masi_fast.reference.qtc.qtc_index`, and the cluster search, ordering, padding, relative
frame, radius rule and impossible convention are plain loops. (:class:`masi_fast.Samples` is only
the result container.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..samples import Samples
from .qtc import SYMBOLS, pair_state, qtc_index


def _present(p: Any) -> bool:
    return not (math.isnan(p[0]) or math.isnan(p[1]))


def _distance(a: Any, b: Any) -> float:
    dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
    return math.sqrt(dx * dx + dy * dy)


def neighbours(tracks: np.ndarray, t: int, radius: float) -> list[set[int]]:
    """Agents within ``radius`` of each agent at step t (both present): the full N x N distance
    matrix, every pair compared (same IEEE operations as the kernel: sqrt(dx*dx + dy*dy))."""
    row = tracks[t]
    present = ~np.isnan(row).any(axis=1)
    dx = row[None, :, 0] - row[:, None, 0]
    dy = row[None, :, 1] - row[:, None, 1]
    with np.errstate(invalid="ignore"):
        near = np.sqrt(dx * dx + dy * dy) <= radius
    near &= present[:, None] & present[None, :]
    np.fill_diagonal(near, False)
    return [set(np.flatnonzero(near[a]).tolist()) for a in range(row.shape[0])]


def _ordered(tracks: np.ndarray, found: set[int], r: int, last: int) -> list[int]:
    """Members of ego ``r``: present at ``last`` first, nearest first (ties by column), then
    the absent ones by column."""

    def key(h: int) -> tuple:
        if _present(tracks[last, h]):
            return (0, _distance(tracks[last, r], tracks[last, h]), h)
        return (1, 0.0, h)

    return sorted(found, key=key)


def _padded(lists: list[list[int]], max_members: int | None) -> np.ndarray:
    """(E, n*) member columns, -1 = fake; n* = ``max_members`` or the longest list (>= 1)."""
    n_star = max_members if max_members is not None else max([1] + [len(m) for m in lists])
    members = np.full((len(lists), n_star), -1, dtype=np.int64)
    for i, m in enumerate(lists):
        kept = m[:n_star]
        members[i, : len(kept)] = kept
    return members


def build_samples(
    tracks: Any,
    radius: float,
    history: int,
    future: int,
    *,
    stride: int = 1,
    max_members: int | None = None,
    membership: str = "history",
    static: Any = None,
) -> Samples:
    """Reference of :func:`masi_fast.build_samples` (no argument checks)."""
    tracks = np.asarray(tracks, dtype=np.float64)
    n_steps, n = tracks.shape[:2]
    is_static = np.zeros(n, bool) if static is None else np.asarray(static, bool)
    window = history + future
    span = history if membership == "history" else window
    near = [neighbours(tracks, t, radius) for t in range(n_steps)]
    egos, starts, lists = [], [], []
    for s in range(0, n_steps - window + 1, stride):
        last = s + history - 1
        for r in range(n):
            if is_static[r]:
                continue
            if not all(_present(tracks[t, r]) for t in range(s, s + window)):
                continue
            found: set[int] = set()
            for t in range(s, s + span):
                found |= near[t][r]
            egos.append(r)
            starts.append(s)
            lists.append(_ordered(tracks, found, r, last))
    return Samples(
        np.array(egos, dtype=np.int64),
        np.array(starts, dtype=np.int64),
        _padded(lists, max_members),
        float(radius),
        history,
        future,
        stride,
        membership,
        n_steps,
    )


def frame_samples(
    tracks: Any,
    radius: float,
    history: int,
    *,
    max_members: int | None = None,
    static: Any = None,
    egos: Any = None,
) -> Samples:
    """Reference of :func:`masi_fast.frame_samples` (no argument checks): the window of
    ``history`` steps ending at the last step, members over those steps, no future."""
    tracks = np.asarray(tracks, dtype=np.float64)
    n_steps, n = tracks.shape[:2]
    is_static = np.zeros(n, bool) if static is None else np.asarray(static, bool)
    may_lead = ~is_static if egos is None else np.asarray(egos, bool)
    s = n_steps - history
    last = n_steps - 1
    near = [neighbours(tracks, t, radius) for t in range(s, n_steps)]
    egos_out, lists = [], []
    for r in range(n):
        if not may_lead[r] or not all(_present(tracks[t, r]) for t in range(s, n_steps)):
            continue
        found: set[int] = set()
        for step in near:
            found |= step[r]
        egos_out.append(r)
        lists.append(_ordered(tracks, found, r, last))
    return Samples(
        np.array(egos_out, dtype=np.int64),
        np.full(len(lists), s, dtype=np.int64),
        _padded(lists, max_members),
        float(radius),
        history,
        0,
        1,
        "history",
        n_steps,
    )


def _relative(tracks: np.ndarray, ego: int, members: np.ndarray, steps: range, anchor: int):
    slots = [ego, *members.tolist()]
    out = np.full((len(steps), len(slots), 2), np.nan)
    a = tracks[anchor, ego]
    for i, t in enumerate(steps):
        for j, agent in enumerate(slots):
            if t >= 0 and agent >= 0 and _present(tracks[t, agent]):
                out[i, j, 0] = tracks[t, agent, 0] - a[0]
                out[i, j, 1] = tracks[t, agent, 1] - a[1]
    return out


def coord_windows(tracks: Any, samples: Samples, *, rows: Any = None) -> np.ndarray:
    """Reference of :func:`masi_fast.coord_windows`."""
    tracks = np.asarray(tracks, dtype=np.float64)
    idx = range(len(samples)) if rows is None else np.asarray(rows).tolist()
    out = np.full((len(idx), samples.window, 1 + samples.n_members, 2), np.nan)
    for b, i in enumerate(idx):
        s = int(samples.start[i])
        out[b] = _relative(
            tracks,
            int(samples.ego[i]),
            samples.members[i],
            range(s, s + samples.window),
            s + samples.history - 1,
        )
    return out


def qtc_from_coords(
    coords: Any,
    variant: str,
    radius: float,
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
) -> np.ndarray:
    """Reference of :func:`masi_fast.qtc_from_coords`."""
    coords = np.asarray(coords, dtype=np.float64)
    n_b, n_t, slots, _ = coords.shape
    imp = 3 ** SYMBOLS[variant]
    out = np.full((n_b, n_t - 1, slots - 1), imp, dtype=np.uint16)
    pts = coords.tolist()  # Python floats: scalar math only, as in reference.qtc
    where, states = [], []
    for b in range(n_b):
        for tau in range(1, n_t):
            k0, k1 = tuple(pts[b][tau - 1][0]), tuple(pts[b][tau][0])
            for j in range(slots - 1):
                l0, l1 = tuple(pts[b][tau - 1][1 + j]), tuple(pts[b][tau][1 + j])
                # Impossible unless all four points are present and the pair is within R at τ.
                if not all(_present(p) for p in (k0, k1, l0, l1)):
                    continue
                if _distance(k1, l1) > radius:
                    continue
                where.append((b, tau - 1, j))
                states.append(
                    pair_state(
                        k0,
                        k1,
                        l0,
                        l1,
                        variant,
                        definition,
                        float(threshold),
                        float(angle_threshold),
                    )
                )
    if states:
        b_i, t_i, j_i = np.array(where).T
        out[b_i, t_i, j_i] = qtc_index(np.array(states, dtype=np.int64))
    return out


def velocity_states(
    windows: Any,
    history: int,
    future: int,
    variant: str,
    radius: float,
    **options: Any,
) -> np.ndarray:
    """Reference of :func:`masi_fast.velocity_states`: per sample and series, the last
    history position (float32-rounded, as a batch holds it) plus (t + 1) times the last step,
    in float64; absent throughout when x is missing at the last step; labelled by
    :func:`qtc_from_coords` above."""
    win = np.asarray(windows, dtype=np.float64)
    n_b, _, slots, _ = win.shape
    pts = win[:, :history].astype(np.float32).astype(np.float64).tolist()
    out = np.full((n_b, 1 + future, slots, 2), np.nan)
    last = history - 1
    for b in range(n_b):
        for s in range(slots):
            now = pts[b][last][s]
            if math.isnan(now[0]):
                continue
            before = pts[b][last - 1][s] if history >= 2 else [math.nan, math.nan]
            moving = not math.isnan(before[0])
            for d in range(2):
                v = now[d] - before[d] if moving else 0.0
                out[b, 0, s, d] = now[d]
                for t in range(future):
                    y = now[d] + (t + 1) * v
                    out[b, 1 + t, s, d] = y if math.isfinite(y) else math.nan
    return qtc_from_coords(out, variant, radius, **options)


def qtc_windows(
    tracks: Any,
    samples: Samples,
    variant: str = "c1",
    *,
    rows: Any = None,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
) -> np.ndarray:
    """Reference of :func:`masi_fast.qtc_windows`: labels of the window extended by step s-1."""
    tracks = np.asarray(tracks, dtype=np.float64)
    idx = range(len(samples)) if rows is None else np.asarray(rows).tolist()
    windows = []
    for i in idx:
        s = int(samples.start[i])
        windows.append(
            _relative(
                tracks,
                int(samples.ego[i]),
                samples.members[i],
                range(s - 1, s + samples.window),
                s + samples.history - 1,
            )
        )
    if not windows:
        return np.zeros((0, samples.window, samples.n_members), dtype=np.uint16)
    coords = np.array(windows)
    return qtc_from_coords(
        coords,
        variant,
        samples.radius,
        definition=definition,
        threshold=threshold,
        angle_threshold=angle_threshold,
    )


def strangers_own_tracks(
    coords: Any,
    x: Any,
    x_mask: Any,
    anchor: Any,
    part: Any,
    ego: Any,
    start: Any,
    members: Any,
    near_m: float = 1.2,
) -> np.ndarray:
    """Numpy twin of :func:`masi_fast.strangers_own_tracks` (x and anchor rounded to float32)."""
    out = np.array(coords, dtype=np.float64)
    xs = np.asarray(x, dtype=np.float32).astype(np.float64)
    shift = np.asarray(anchor, dtype=np.float32).astype(np.float64)
    own_row = {}
    for i, key in enumerate(zip(part, ego, start)):
        own_row.setdefault(tuple(int(k) for k in key), i)
    for i in range(len(out)):
        for j, m in enumerate(members[i]):
            own = own_row.get((int(part[i]), int(m), int(start[i])))
            if m < 0 or own is None:
                continue
            closest = np.inf
            for t in range(xs.shape[1]):
                if x_mask[i, t, 0] and x_mask[i, t, 1 + j]:
                    d = xs[i, t, 1 + j] - xs[i, t, 0]
                    closest = min(closest, d[0] * d[0] + d[1] * d[1])
            if closest > near_m * near_m:
                out[i, :, 1 + j] = np.asarray(coords, dtype=np.float64)[own, :, 0] + shift[i, 1 + j]
    return out
