"""Predicted approaches in the egos' clusters, told as events and sentences."""

from __future__ import annotations

from typing import Any

import numpy as np

import masi_fast

from ..frameworks import RESULT_VARIANT
from .prediction import FramePrediction


def approach_events(
    out: FramePrediction,
    tracks: np.ndarray,
    samples: masi_fast.Samples,
    static: Any,
    *,
    near_m: float,
    fps: float,
    future: int,
) -> list[dict[str, Any]]:
    """Predicted approaches in each ego's cluster, from the QTC_C1 states (C2 for
    F^QTC-6): a member moving towards the ego (q2 = -) at the first predicted step, or the
    ego moving towards a member that is not an ego itself (q1 = -; a key object, say), so
    that no approach is told twice; reported when they come within ``near_m`` (predicted
    coordinates) or keep approaching for at least a second (the QTC frameworks). A key
    object never approaches: the network's drift of a static series is not motion."""
    c1 = next((v for k, v in out.labels.items() if RESULT_VARIANT[k] == "c1"), None)
    c2 = next((v for k, v in out.labels.items() if RESULT_VARIANT[k] == "c2"), None)
    states, variant = (c1, "c1") if c1 is not None else (c2, "c2")
    if states is None:
        return []
    mem = samples.members
    real = mem >= 0
    col = np.maximum(mem, 0)
    if out.coords is not None:
        states = states[:, :1]  # the first predicted step decides who moves
    sym = masi_fast.qtc_symbols(states, variant)  # (E, T, n*, m); impossible: 10
    member_moves = (sym[..., 1] == -1) & ~static[col][:, None]  # l towards k
    is_ego = np.isin(col, samples.ego) & real
    ego_moves = (sym[..., 0] == -1) & ~is_ego[:, None]  # k towards l, l not an ego
    member_first = member_moves[:, 0]
    ego_now = tracks[-1, samples.ego]
    now = np.where(real[..., None], tracks[-1, col], np.nan)
    dist_now = np.sqrt(((now - ego_now[:, None]) ** 2).sum(axis=-1))  # (E, n*)
    with np.errstate(invalid="ignore"):
        far_now = dist_now >= near_m  # a member already within near_m is not announced
    if out.coords is not None:
        # Only the pairs that move closer now can be an approach: their predicted distances.
        e_i, j_i = np.nonzero((member_first | ego_moves[:, 0]) & far_now & real)
        diff = out.coords[e_i, :, 1 + j_i] - out.coords[e_i, :, 0]  # (K, T_f, 2)
        with np.errstate(invalid="ignore"):
            close = (diff**2).sum(axis=-1) < near_m**2  # (K, T_f)
        hit = np.zeros(mem.shape, dtype=bool)
        hit[e_i, j_i] = close.any(axis=1)
        eta = np.full(mem.shape, np.nan)
        eta[e_i, j_i] = (close.argmax(axis=1) + 1) / fps
        span = np.full(mem.shape, np.nan)
    else:
        run_member = np.cumprod(member_moves, axis=1).sum(axis=1)  # leading steps
        run_ego = np.cumprod(ego_moves, axis=1).sum(axis=1)
        member_first = run_member >= min(fps, future)
        hit = (member_first | (run_ego >= min(fps, future))) & real & far_now
        span = np.where(member_first, run_member, run_ego) / fps
        eta = np.full(mem.shape, np.nan)
    # one row per event, as Python values in a few array operations (a frame of 60 people
    # can tell a hundred approaches; per-event indexing of numpy scalars cost 1-2 ms)
    e_i, j_i = np.nonzero(hit)
    egos = out.egos[e_i].astype(str).tolist()
    members = out.members[e_i, j_i].astype(str).tolist()
    firsts = member_first[e_i, j_i].tolist()
    dists = dist_now[e_i, j_i].tolist()
    etas = [None if v != v else v for v in eta[e_i, j_i].tolist()]  # NaN: none
    spans = [None if v != v else v for v in span[e_i, j_i].tolist()]
    events = []
    for ego, member, first, dist, eta_s, for_s in zip(egos, members, firsts, dists, etas, spans):
        agent, target = (member, ego) if first else (ego, member)
        events.append(
            {
                "ego": ego,
                "member": member,
                "agent": agent,
                "target": target,
                "relation": "approaches",
                "distance_m": dist,
                "eta_s": eta_s,
                "for_s": for_s,
            }
        )
    return events


def sentence(event: dict[str, Any], near_m: float) -> str:
    """An event of :func:`approach_events` as a sentence of the summary."""
    who = f"{event['agent']} {event['relation']} {event['target']}"
    if event["eta_s"] is not None:
        return f"{who}, reaches < {near_m:g} m in about {event['eta_s']:.1f} s"
    return f"{who} (for the next {event['for_s']:.1f} s; now {event['distance_m']:.1f} m away)"


__all__ = ["approach_events", "sentence"]
