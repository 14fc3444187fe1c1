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

A stranger's own window is made from the history alone, as the stream makes every agent's
(:func:`causal_rows`: every agent present over the history at that step, by
:func:`masi_fast.frame_samples`). The scored windows could not serve: one exists only where its
ego stays present over the whole horizon, so whether a stranger took its own track depended on
its future (a review found it; on ETH/UCY that flattered the scores of 4 of 5 test files).
Static key objects (present and unmoving at every step) are never egos, so they keep the
cluster's prediction.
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

    from ..windows.dataset import ClusterDataset, _positions

    positions = None
    while isinstance(ds, Subset):
        idx = _positions(np.asarray(ds.indices), len(ds.dataset))
        positions = idx if positions is None else idx[positions]
        ds = ds.dataset
    leaves = _leaves(ds)
    if not all(isinstance(leaf, ClusterDataset) for leaf in leaves):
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


def _leaves(ds: Any) -> list[Any]:
    """The parts of a dataset (seen through ``Subset``s), in part order: the
    ``ClusterDataset``s of a ``ClusterConcat``, or the dataset itself (the part order of
    :class:`Windows`)."""
    from torch.utils.data import Subset

    from ..windows.dataset import ClusterConcat

    while isinstance(ds, Subset):
        ds = ds.dataset
    if isinstance(ds, ClusterConcat):
        return [leaf for part in ds.parts for leaf in _leaves(part)]
    return [ds]


def _static_columns(tracks: np.ndarray) -> np.ndarray:
    """(N,) bool: the columns present and unmoving at every step (key objects)."""
    present = ~np.isnan(tracks[..., 0]).any(axis=0)
    return present & (tracks == tracks[:1]).all(axis=(0, 2))


def causal_rows(
    model: Any, ds: Any, windows: Windows, device: Any, batch_size: int = 256
) -> tuple[dict[str, Any], np.ndarray, Windows]:
    """History-only windows of every agent present over the history at each (part, start) of
    ``windows``, as the stream makes them: their batch (x, x_mask, anchor), the model's
    predicted coordinates and their :class:`Windows`."""
    import torch

    import masi_fast

    from ..model import fast
    from ..windows.build import cluster_dataset

    batches, coords, ids = [], [], [[], [], [], []]
    for k, leaf in enumerate(_leaves(ds)):
        h, static = leaf.history, _static_columns(np.asarray(leaf.tracks))
        found = [[], [], []]
        for s in np.unique(windows.start[windows.part == k]).tolist():
            fs = masi_fast.frame_samples(
                leaf.tracks[s : s + h], leaf.radius, h, max_members=leaf.n_members, static=static
            )
            for out, a in zip(found, (fs.ego, fs.start + s, fs.members)):
                out.append(a)
        if not sum(len(e) for e in found[0]):
            continue
        ego, start, members = (np.concatenate(a).astype(np.int64) for a in found)
        samples = masi_fast.Samples(
            ego, start, members, leaf.radius, h, 0, 1, "history", int(len(leaf.tracks))
        )
        sub = cluster_dataset("ts", leaf.tracks, samples)
        for lo in range(0, len(ego), batch_size):
            b = sub.get_batch(np.arange(lo, min(lo + batch_size, len(ego))), future=False)
            out = fast.forward(model, b["x"].to(device), b["x_mask"].to(device))
            batches.append({key: b[key] for key in ("x", "x_mask", "anchor")})
            coords.append(out.float().cpu().numpy())
        for out, a in zip(ids, (np.full(len(ego), k), ego, start, members)):
            out.append(a)
    if not batches:
        return {}, np.zeros((0,)), Windows(*(np.zeros(0, np.int64) for _ in range(4)))
    batch = {key: torch.cat([b[key] for b in batches]) for key in batches[0]}
    return batch, np.concatenate(coords), Windows(*(np.concatenate(a) for a in ids))


def relabel_collected(
    col: Any, ds: Any, model: Any, device: Any, radius: float, options: Any
) -> None:
    """The F^ts predictions an evaluation collected (``scoring._Collector``, in the dataset's
    position order), their strangers' tracks from their own history-only windows
    (:func:`causal_rows`) and their labels made again; nothing changes for another kind of
    dataset."""
    import torch

    from .scoring import _from_coords

    windows = window_ids(ds)
    if windows is None or not col.coords[0]:
        return
    batch = {k: torch.cat([b[k] for b in col.inputs]) for k in col.inputs[0]}
    coords = np.concatenate(col.coords[0])
    own_batch, own_coords, own_ids = causal_rows(model, ds, windows, device)
    if len(own_coords):
        # the history-only rows first: the first window of a (part, ego, start) is its own
        keys = ("x", "x_mask", "anchor")
        moved = strangers_own_tracks(
            np.concatenate([own_coords, coords]),
            *(torch.cat([own_batch[k], batch[k]]).numpy() for k in keys),
            Windows(*(np.concatenate([a, b]) for a, b in zip(own_ids, windows))),
        )
        coords = moved[len(own_coords) :]
    made = _from_coords("ts", coords, batch, radius, 0.0, options)
    for name, labels in made.labels.items():
        col.labels[name] = ([np.concatenate(col.labels[name][0])], [labels])
    col.coords = ([made.coords], [np.concatenate(col.coords[1])], [np.concatenate(col.coords[2])])
