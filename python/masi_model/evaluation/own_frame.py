"""F^ts's members who are strangers to the ego, predicted in their own frame.

F^ts predicts every series of a cluster, but only the ego in its heading frame (its last
velocity along +x): a member is predicted in the ego's frame, as a side series. Where the
member is itself the ego of a window of the same step (every agent is, online), that window
predicted it in its own heading frame. Measured on validation windows only (the single-scene
benchmark's 32 cells and the leave-one-out splits' validation parts): for members that came
within 1.2 m of the ego during the history (companions, the paper's smaller radius) the
cluster's joint prediction is better; for the others (strangers) the member's own is better
(R = 3.7 m: μ(d_QTC) of F^ts,1 lower in 11 of 16 single-scene cells and in 5 of 5 splits).
So a stranger's predicted track is replaced by its own window's ego track, moved into the
ego's frame; companions, fake series and members without a window of their own keep theirs.
The labels are made again from the result, with the true labels' rule.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np

#: members never closer than this to the ego over the history are strangers (metres)
COMPANION_M = 1.2


class Windows(NamedTuple):
    """Which window each position of a dataset (or row of a frame's batch) is: the part
    (scene) it comes from, its ego column, its first step and its members' columns (-1: a
    fake series), all int64."""

    part: np.ndarray
    ego: np.ndarray
    start: np.ndarray
    members: np.ndarray

    def take(self, rows: np.ndarray) -> Windows:
        return Windows(*(a[rows] for a in self))


def window_ids(ds: Any) -> Windows | None:
    """The :class:`Windows` of every position of a ``ClusterDataset`` or ``ClusterConcat``
    (seen through ``Subset``s), in position order; None for any other dataset."""
    from torch.utils.data import Subset

    from ..windows.dataset import ClusterConcat, ClusterDataset, _positions

    positions = None
    while isinstance(ds, Subset):
        idx = _positions(np.asarray(ds.indices), len(ds.dataset))
        positions = idx if positions is None else idx[positions]
        ds = ds.dataset
    leaves: list[Any] = []

    def walk(d: Any) -> bool:
        if isinstance(d, ClusterConcat):
            return all(walk(p) for p in d.parts)
        leaves.append(d)
        return isinstance(d, ClusterDataset)

    if not walk(ds):
        return None
    cols = [[], [], [], []]
    for k, leaf in enumerate(leaves):
        rows = np.asarray(leaf.rows, dtype=np.int64)
        s = leaf.samples
        for out, a in zip(
            cols, (np.full(len(rows), k), s.ego[rows], s.start[rows], s.members[rows])
        ):
            out.append(np.asarray(a, dtype=np.int64))
    win = Windows(*(np.concatenate(c) for c in cols))
    return win if positions is None else win.take(positions)


def strangers_own_tracks(
    coords: np.ndarray,
    x: np.ndarray,
    x_mask: np.ndarray,
    anchor: np.ndarray,
    windows: Windows,
    near_m: float = COMPANION_M,
) -> np.ndarray:
    """``coords`` (B, T_f, 1 + n*, 2), relative to each ego's last observed position, with
    every stranger's track taken from its own window (its slot 0) among the same B rows and
    moved by its position relative to the ego (``anchor``). ``x`` / ``x_mask`` are the
    windows' histories (B, T_h, 1 + n*, 2) / (B, T_h, 1 + n*) in the same frame."""
    import masi_fast

    return masi_fast.strangers_own_tracks(coords, x, x_mask, anchor, *windows, near_m=near_m)


def with_own_tracks(
    pred: Any, batch: dict[str, Any], windows: Windows, radius: float, options: Any
) -> Any:
    """A coordinate prediction (:class:`~masi_model.evaluation.scoring.BatchPrediction` of
    F^ts) of the rows of ``batch``, its strangers' tracks from their own windows and its
    labels made again from them."""
    from .scoring import _from_coords

    arrays = {k: np.asarray(batch[k]) for k in ("x", "x_mask", "anchor")}
    coords = strangers_own_tracks(
        pred.coords, arrays["x"], arrays["x_mask"], arrays["anchor"], windows
    )
    made = _from_coords("ts", coords, batch, radius, pred.seconds, options)
    return replace(pred, labels=made.labels, coords=made.coords)


def relabel_collected(col: Any, windows: Windows | None, radius: float, options: Any) -> None:
    """The F^ts predictions an evaluation collected (``scoring._Collector``, in the dataset's
    position order), their strangers' tracks from their own windows among all of them and
    their labels made again; nothing changes without ``windows`` (another kind of dataset)."""
    import torch

    from .scoring import BatchPrediction

    if windows is None or not col.coords[0]:
        return
    batch = {k: torch.cat([b[k] for b in col.inputs]) for k in col.inputs[0]}
    pred = BatchPrediction({}, {}, coords=np.concatenate(col.coords[0]))
    made = with_own_tracks(pred, batch, windows, radius, options)
    for name, labels in made.labels.items():
        col.labels[name] = ([np.concatenate(col.labels[name][0])], [labels])
    col.coords = ([made.coords], [np.concatenate(col.coords[1])], [np.concatenate(col.coords[2])])
