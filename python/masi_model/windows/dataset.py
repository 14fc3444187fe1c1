"""Torch datasets of radial-cluster samples and train/validation/test splits.

:class:`ClusterDataset` keeps only the scene (tracks) and the sample index arrays of
:func:`masi_fast.build_samples`; every item or batch is gathered on demand by the Rust window
kernels (:func:`masi_fast.qtc_windows`, :func:`masi_fast.coord_windows`), so memory stays
proportional to the scene, not to samples x window. ``DataLoader`` uses the batched fast path
(``__getitems__``: one kernel call per batch) automatically; skipping the per-item split and
re-stacking is faster still::

    sampler = BatchSampler(RandomSampler(ds, generator=g), batch_size=256, drop_last=False)
    loader = DataLoader(ds, sampler=sampler, batch_size=None)  # ds[list] -> batched dict

:class:`ClusterConcat` joins the datasets of several scenes with the same batched access (one
kernel call per scene in a batch); torch's ``ConcatDataset`` would fetch item by item.

Conventions of the ``ts`` framework: coordinates are relative to the ego's position at the last
history step (the *anchor*, so the ego is at the origin there); slot 0 is the ego, slot 1 + j
member j. Missing points (agent absent, fake member) are replaced by ``fill`` and flagged False
in the masks. ``y_qtc1`` / ``y_qtc2`` are the true labels computed by
:func:`masi_fast.qtc_from_coords` from the true coordinates at steps history - 1 .. end, the very
function that must score the predicted coordinates::

    pred_coords = torch.cat([anchor_coords[:, None], predicted_future], dim=1)  # NaN = missing
    pred_labels = masi_fast.qtc_from_coords(pred_coords.numpy(), "c1", dataset.radius)
"""

from __future__ import annotations

import operator
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

import masi_fast
from masi_fast.arguments import choice, non_negative, whole_number

from .. import require_torch
from ..frameworks import BY_KEY, KEYS

torch = require_torch()

#: The ways :func:`split_rows` splits the samples of one scene.
ROW_SPLITS = ("chronological", "random")


def _positions(idxs: Sequence[int] | np.ndarray, n: int) -> np.ndarray:
    """Dataset positions as int64 in 0..n-1 (negatives count from the end; no uint64 wraps)."""
    arr = np.asarray(idxs)
    if arr.dtype.kind not in "iu" and arr.size:
        raise TypeError(f"dataset indices must be integers, got dtype {arr.dtype}")
    arr = (np.minimum(arr, n) if arr.dtype.kind == "u" else arr).astype(np.int64).reshape(-1)
    if arr.size and (arr.min() < -n or arr.max() >= n):
        raise IndexError(f"dataset index out of range for a dataset of {n} samples")
    return np.where(arr < 0, arr + n, arr)


class _BatchedItems(torch.utils.data.Dataset):
    """Batches and items of radial-cluster samples, made from raw windows.

    Subclasses give ``_windows(positions)`` (QTC windows or coordinate windows of the samples at
    checked positions) and the attributes the items are made with (``framework``, ``history``,
    ``radius``, ``fill`` and the QTC options).
    """

    framework: str
    history: int
    radius: float
    fill: float
    definition: str
    threshold: float
    angle_threshold: float
    velocity_prior: bool
    prior_future: int

    def _windows(self, pos: np.ndarray, coords: bool = False) -> np.ndarray:
        """The raw windows of the samples at ``pos``: the framework's (QTC indices or
        coordinates), or coordinates whatever the framework (``coords``)."""
        raise NotImplementedError

    def _qtc_options(self) -> dict[str, Any]:
        return {
            "definition": self.definition,
            "threshold": self.threshold,
            "angle_threshold": self.angle_threshold,
        }

    def get_batch(
        self, idxs: Sequence[int] | np.ndarray, *, future: bool = True
    ) -> dict[str, torch.Tensor]:
        """The items ``idxs`` (dataset positions) as one dict of batched tensors (leading B).
        ``future=False`` (online prediction: no future exists yet) leaves out the true
        future's keys and the work of their QTC labels."""
        pos = _positions(idxs, len(self))
        windows = self._windows(pos)
        h = self.history
        variant = BY_KEY[self.framework].variant
        if variant is not None:
            q = windows.astype(np.int64)
            x = {"x": torch.from_numpy(q[:, :h].copy())}
            if self.velocity_prior:
                x["prior"] = torch.from_numpy(self._prior(pos, variant))
            return {**x, "y": torch.from_numpy(q[:, h:].copy())} if future else x
        # The kernel writes absent points as NaN in both coordinates: x alone decides.
        mask = ~np.isnan(windows[..., 0])
        filled = windows.astype(np.float32)
        np.copyto(filled, np.float32(self.fill), where=~mask[..., None])
        batch = {
            "x": torch.from_numpy(filled[:, :h].copy()),
            "x_mask": torch.from_numpy(mask[:, :h].copy()),
            "anchor": torch.from_numpy(filled[:, h - 1].copy()),
            "anchor_mask": torch.from_numpy(mask[:, h - 1].copy()),
        }
        if not future:
            return batch
        tail = windows[:, h - 1 :]
        for name, variant in (("y_qtc1", "c1"), ("y_qtc2", "c2")):
            labels = masi_fast.qtc_from_coords(tail, variant, self.radius, **self._qtc_options())
            batch[name] = torch.from_numpy(labels.astype(np.int64))
        batch["y"] = torch.from_numpy(filled[:, h:].copy())
        batch["y_mask"] = torch.from_numpy(mask[:, h:].copy())
        return batch

    def _prior(self, pos: np.ndarray, variant: str) -> np.ndarray:
        """The QTC states of constant velocity (B, T_f, n*) of the samples at ``pos``."""
        from ..evaluation.baselines import velocity_prior
        from ..evaluation.labels import QtcOptions

        coords = self._windows(pos, coords=True)
        options = QtcOptions(**self._qtc_options())
        steps = self.prior_future
        return velocity_prior(coords, self.history, steps, variant, self.radius, options)

    def __getitem__(self, i: int | Sequence[int]) -> dict[str, torch.Tensor]:
        """One item; a list / array of positions gives the batched dict of :meth:`get_batch`."""
        if isinstance(i, (np.ndarray, torch.Tensor)) and i.ndim == 0:
            i = i.item()  # a 0-d array is one position, as its value
        if isinstance(i, (list, tuple, np.ndarray, torch.Tensor)):
            return self.get_batch(np.asarray(i))
        try:
            pos = operator.index(i)
        except TypeError:
            raise TypeError(f"dataset index must be an integer, got {type(i).__name__}") from None
        return {k: v[0] for k, v in self.get_batch([pos]).items()}

    def __getitems__(self, idxs: Sequence[int]) -> list[dict[str, torch.Tensor]]:
        """Batched fast path used by ``DataLoader``: one kernel call for the whole batch."""
        batch = self.get_batch(list(idxs))
        keys = list(batch)
        columns = [torch.unbind(batch[k]) for k in keys]
        return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]


class ClusterDataset(_BatchedItems):
    """Samples of one scene for one framework, materialised lazily.

    Args:
        tracks: the (T, N, 2) scene the samples were built from (checked once, in a
            :class:`masi_fast.SampleIndex`; kept by reference when it is already C-contiguous
            float64: do not modify it while the dataset is in use).
        samples: from :func:`masi_fast.build_samples`.
        framework: "qtc4" (F^QTC-4, QTC_C1 indices), "qtc6" (F^QTC-6, QTC_C2) or "ts" (F^ts,
            coordinates).
        rows: sample indices this dataset covers (e.g. one part of :func:`split_rows`);
            None = all samples.
        fill: value replacing missing coordinates in the ``ts`` tensors.
        definition, threshold, angle_threshold: QTC options (see :func:`masi_fast.encode_qtc`).
        velocity_prior: qtc4 / qtc6 only: batches also hold ``prior`` int64 (future, n*), the
            QTC states of the members' constant-velocity extrapolation (the ``cv,1`` /
            ``cv,2`` labels), which a model with the velocity skip reads.
        prior_future: the prior's steps (default: the samples' future; online prediction
            builds samples without a future and gives the model's T_f).

    Items are dicts of tensors. qtc4 / qtc6: ``x`` int64 (history, n*), ``y`` int64
    (future, n*). ts: ``x`` float32 (history, 1 + n*, 2), ``x_mask`` bool (history, 1 + n*),
    ``y`` float32 (future, 1 + n*, 2), ``y_mask`` bool (future, 1 + n*), ``anchor`` float32
    (1 + n*, 2) (coordinates at the last history step), ``anchor_mask`` bool (1 + n*,),
    ``y_qtc1`` / ``y_qtc2`` int64 (future, n*) true QTC_C1 / QTC_C2 labels.
    """

    def __init__(
        self,
        tracks: Any,
        samples: masi_fast.Samples,
        framework: str,
        *,
        rows: Any = None,
        fill: float = 0.0,
        definition: str = "paper",
        threshold: float = 0.0,
        angle_threshold: float = 0.0,
        velocity_prior: bool = False,
        prior_future: int | None = None,
    ) -> None:
        if not isinstance(samples, masi_fast.Samples):
            raise TypeError(f"samples must be a masi_fast.Samples, got {type(samples)}")
        self.framework = choice(framework, "framework", KEYS)
        # The scene and the samples are checked once here; a batch checks only its rows. The
        # scene's length first: shorter tracks would fail the windows' check, naming a sample
        steps = np.shape(tracks)[0] if np.ndim(tracks) else None
        if samples.n_steps is not None and steps is not None and samples.n_steps != steps:
            raise ValueError(
                f"tracks has T = {steps} steps but the samples were built from a scene of "
                f"{samples.n_steps}"
            )
        self.index = masi_fast.SampleIndex(tracks, samples)
        self.tracks = self.index.tracks
        self.samples = samples
        self.rows = _check_rows(rows, len(samples))
        try:
            self.fill = float(fill)
        except (TypeError, ValueError):
            raise TypeError(f"fill must be a number, got {type(fill).__name__}") from None
        self.definition = choice(definition, "definition", masi_fast.DEFINITIONS)
        self.threshold = non_negative(threshold, "threshold")
        self.angle_threshold = non_negative(angle_threshold, "angle_threshold")
        if not isinstance(velocity_prior, bool):
            raise TypeError(f"velocity_prior must be a bool, got {type(velocity_prior).__name__}")
        if velocity_prior and BY_KEY[self.framework].variant is None:
            raise ValueError("velocity_prior is for the QTC frameworks (qtc4, qtc6) only")
        self.velocity_prior = velocity_prior
        self.history = samples.history
        self.future = samples.future
        self.prior_future = (
            self.future if prior_future is None else whole_number(prior_future, "prior_future", 0)
        )
        if velocity_prior and self.prior_future < 1:
            raise ValueError(
                f"the velocity prior needs >= 1 future steps, got {self.prior_future}: give "
                "prior_future for samples without a future"
            )
        self.radius = samples.radius
        self.n_members = samples.n_members
        self.n_series = self.n_members + (1 if framework == "ts" else 0)
        self.n_classes = BY_KEY[framework].n_classes

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    def _windows(self, pos: np.ndarray, coords: bool = False) -> np.ndarray:
        sel = self.rows[pos]
        variant = BY_KEY[self.framework].variant
        if variant is not None and not coords:
            return self.index.qtc_windows(variant, rows=sel, **self._qtc_options())
        return self.index.coord_windows(sel)


#: What the parts of a :class:`ClusterConcat` must share: their windows stack into one batch,
#: whose items are made in one go.
SHARED_ATTRS = (
    "framework",
    "history",
    "future",
    "radius",
    "n_members",
    "n_series",
    "n_classes",
    "fill",
    "definition",
    "threshold",
    "angle_threshold",
    "velocity_prior",
    "prior_future",
)


def _same(a: Any, b: Any) -> bool:
    """Equal settings, a NaN fill equal to a NaN fill."""
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return bool(a == b)


class ClusterConcat(_BatchedItems):
    """Several :class:`ClusterDataset` parts (e.g. one per scene) as one dataset, batched.

    Positions run through the parts in order (like ``torch.utils.data.ConcatDataset``), but a
    batch costs one window-kernel call per part it touches, not one per item: the positions are
    mapped to their parts with ``searchsorted``, each part gathers the windows of its share,
    which are put back in the requested order, and the items are made from them in one go
    (masks, fill, true labels), exactly as one :class:`ClusterDataset` makes them.

    Args:
        parts: ClusterDatasets (or ClusterConcats) sharing ``framework``, ``history``,
            ``future``, ``radius``, ``n_members``, ``n_series``, ``n_classes``, ``fill``,
            the QTC options (``definition``, ``threshold``, ``angle_threshold``) and
            ``velocity_prior``, which the concatenation exposes too.
    """

    def __init__(self, parts: Sequence[ClusterDataset | ClusterConcat]) -> None:
        if isinstance(parts, (ClusterDataset, ClusterConcat)) or not isinstance(parts, Sequence):
            raise TypeError("parts must be a list of ClusterDatasets")
        self.parts = list(parts)
        if not self.parts:
            raise ValueError("parts must hold at least one ClusterDataset")
        for i, part in enumerate(self.parts):
            if not isinstance(part, (ClusterDataset, ClusterConcat)):
                raise TypeError(f"parts[{i}] must be a ClusterDataset, got {type(part).__name__}")
        first = self.parts[0]
        for name in SHARED_ATTRS:
            want = getattr(first, name)
            for i, part in enumerate(self.parts[1:], start=1):
                if not _same(getattr(part, name), want):
                    raise ValueError(
                        f"parts[{i}].{name} = {getattr(part, name)!r} but parts[0].{name} = "
                        f"{want!r}: the parts of one ClusterConcat must share {name}"
                    )
            setattr(self, name, want)
        sizes = np.array([len(p) for p in self.parts], dtype=np.int64)
        self.ends = np.cumsum(sizes)  # part k covers positions ends[k] - sizes[k] .. ends[k] - 1
        self.starts = self.ends - sizes

    def __len__(self) -> int:
        return int(self.ends[-1])

    def _windows(self, pos: np.ndarray, coords: bool = False) -> np.ndarray:
        part_of = np.searchsorted(self.ends, pos, side="right")
        touched = np.unique(part_of)
        if touched.size <= 1:  # one part (or an empty batch): its windows are already in order
            k = int(touched[0]) if touched.size else 0
            return self.parts[k]._windows(pos - self.starts[k], coords)
        out = None
        for k in touched.tolist():
            where = np.flatnonzero(part_of == k)
            got = self.parts[k]._windows(pos[where] - self.starts[k], coords)
            if out is None:
                out = np.empty((pos.size, *got.shape[1:]), dtype=got.dtype)
            out[where] = got
        return out


def _check_rows(rows: Any, count: int) -> np.ndarray:
    if rows is None:
        return np.arange(count, dtype=np.int64)
    arr = np.asarray(rows)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"rows must be an integer array of sample indices, got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValueError(f"rows must be 1-D, got shape {arr.shape}")
    if arr.min() < 0 or arr.max() >= count:
        raise ValueError(f"rows must be sample indices in 0..{count - 1}")
    return arr.astype(np.int64)


def _fractions(fractions: Any) -> tuple[float, float, float]:
    try:
        vals = tuple(float(f) for f in fractions)
    except (TypeError, ValueError):
        raise TypeError("fractions must be three numbers (train, val, test)") from None
    if len(vals) != 3 or any(not np.isfinite(v) or v < 0 for v in vals):
        raise ValueError(f"fractions must be three finite numbers >= 0, got {fractions!r}")
    if abs(sum(vals) - 1.0) > 1e-6:  # the config's own check
        raise ValueError(f"fractions must sum to 1, got {fractions!r} (sum {sum(vals)})")
    return vals  # type: ignore[return-value]


def split_rows(
    samples: masi_fast.Samples,
    how: str = "chronological",
    fractions: Sequence[float] = (0.8, 0.1, 0.1),
    *,
    seed: int = 0,
    n_steps: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Train / validation / test sample indices (each sorted int64).

    Args:
        samples: from :func:`masi_fast.build_samples`.
        how: "chronological" (default): the scene's steps are cut at floor(f_train * T) and
            floor((f_train + f_val) * T); a sample belongs to a part when its whole window lies
            inside it, and windows crossing a cut are dropped, so no step is seen by two
            parts. "random": the paper's plain shuffle of the samples, split by counts
            floor(f_train * S), floor(f_val * S) and the rest. Overlapping windows (stride <
            window) then share steps between parts: test windows overlap training windows,
            which leaks and flatters the test scores.
        fractions: (train, val, test), non-negative, summing to 1.
        seed: seed of the "random" shuffle (an int >= 0; None would split anew each call).
        n_steps: T of the scene; default: ``samples.n_steps`` (or the end of the last window).
    """
    if not isinstance(samples, masi_fast.Samples):
        raise TypeError(f"samples must be a masi_fast.Samples, got {type(samples)}")
    choice(how, "how", ROW_SPLITS)
    f_train, f_val, _ = _fractions(fractions)
    count = len(samples)
    if how == "random":
        order = np.random.default_rng(whole_number(seed, "seed", 0)).permutation(count)
        n_train = int(np.floor(round(f_train * count, 9)))
        n_val = int(np.floor(round(f_val * count, 9)))
        parts = (order[:n_train], order[n_train : n_train + n_val], order[n_train + n_val :])
        return tuple(np.sort(p).astype(np.int64) for p in parts)  # type: ignore[return-value]
    start = np.asarray(samples.start, dtype=np.int64)
    end = start + samples.window
    if n_steps is None:
        n_steps = samples.n_steps
    if n_steps is None:
        n_steps = int(end.max()) if count else 0
    total = whole_number(n_steps, "n_steps", 0)
    if count and end.max() > total:
        raise ValueError(f"n_steps = {total} is shorter than the samples' last window end")
    cut1 = int(np.floor(round(f_train * total, 9)))
    cut2 = int(np.floor(round((f_train + f_val) * total, 9)))
    bounds = ((0, cut1), (cut1, cut2), (cut2, total))
    return tuple(  # type: ignore[return-value]
        np.flatnonzero((start >= lo) & (end <= hi)).astype(np.int64) for lo, hi in bounds
    )


def dataset_attr(ds: Any, name: str, what: str = "the dataset") -> Any:
    """Attribute ``name`` of a ClusterDataset-like dataset, looking through Subsets."""
    from torch.utils.data import Subset

    base = ds
    while isinstance(base, Subset):
        base = base.dataset
    if not hasattr(base, name):
        raise TypeError(f"{what} must be a ClusterDataset-like dataset with .{name}")
    return getattr(base, name)


class DirectBatches:
    """The batches of ``DataLoader(ds, batch_size)`` (no shuffling, no workers) made whole
    by the base dataset's ``get_batch``: the same tensors, without splitting each batch
    into items and stacking them again (:func:`direct_batches`)."""

    def __init__(self, base: _BatchedItems, positions: np.ndarray, batch_size: int) -> None:
        self.base = base
        self.parts = [positions[i : i + batch_size] for i in range(0, len(positions), batch_size)]

    def __len__(self) -> int:
        return len(self.parts)

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        return (self.base.get_batch(p) for p in self.parts)


def direct_batches(ds: Any, batch_size: int) -> DirectBatches | None:
    """:class:`DirectBatches` of a dataset with ``get_batch`` (seen through Subsets), None
    for any other dataset."""
    from torch.utils.data import Subset

    positions = np.arange(len(ds), dtype=np.int64)
    base = ds
    while isinstance(base, Subset):  # its indices checked as the loader's items would be
        positions = _positions(np.asarray(base.indices), len(base.dataset))[positions]
        base = base.dataset
    if not isinstance(base, _BatchedItems):
        return None
    return DirectBatches(base, positions, batch_size)
