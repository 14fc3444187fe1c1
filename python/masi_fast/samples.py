"""Radial clusters and training samples (Sec. III-C of the paper), Rust kernels behind numpy.

A *sample* is a pair (ego r, window start s) such that r is present at every step of the window
``s .. s + history + future - 1``. Its *members* are the other agents (people, robot, static
objects) within ``radius`` of r (Euclidean distance <= R, both present) at some step of the
membership span:

* ``membership="history"`` (default): the history steps ``s .. s + history - 1``. Nothing about
  the future leaks into the inputs: an agent that will enter the cluster later is not a member.
* ``membership="window"``: every step of the window, history and future. Closer to the paper's
  wording ("the maximum number of agents entering the cluster in a time interval T"), but the
  inputs then reveal which agents are going to come close.

Members are ordered by their distance to r at the last history step ``s + history - 1``; members
absent at that step come after the present ones; ties and absentees are ordered by column index.
The list is capped at n* = ``max_members`` (the first n* are kept; default: the largest cluster
seen, at least 1) and padded with fake members (column -1). Samples are ordered by start, then
ego. Static objects (``static``) are members but never egos.

From the samples, :func:`coord_windows` gathers the coordinates every framework trains on,
expressed relative to the ego's position at the last history step (the *anchor*), and
:func:`qtc_windows` the QTC indices of the pairs (ego, member). :func:`qtc_from_coords` turns any
coordinate window (true or predicted) into QTC indices with exactly the same rules, so that
``qtc_windows(...)[:, history:] == qtc_from_coords(coord_windows(...)[:, history - 1:])``.
:class:`SampleIndex` checks a scene and its samples once and then answers many such calls (the
batches of a training loop) checking only the rows each one reads.

:func:`frame_samples` is the causal, online case: the samples of the one window that ends at the
last step of a buffer, with no future steps (``future = 0``); the window functions take them as
they take :func:`build_samples`' and give the history part only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _masi_fast as _rs
from ._masi_fast import DTypeError, ShapeError
from .arguments import as_int_array, as_tracks, choice, is_number, positive, whole_number
from .qtc import _options as _qtc_options

MEMBERSHIPS = ("history", "window")


@dataclass(frozen=True, eq=False)
class Samples:
    """The samples of a scene, as returned by :func:`build_samples`.

    Attributes:
        ego: (S,) int64 agent column of the ego r of each sample.
        start: (S,) int64 first step of each window (window = start .. start + window - 1).
        members: (S, n*) int64 agent columns of the members, -1 for a fake member.
        radius: the cluster radius R in metres.
        history: T_h, steps of the window that are network inputs.
        future: T_f, steps of the window that are labels (0 for :func:`frame_samples`).
        stride: window starts are multiples of this.
        membership: "history" or "window" (see the module docs).
        n_steps: number of steps T of the scene the samples were built from (None if unknown).

    Equality is identity (the fields are arrays); compare the arrays to compare contents.
    """

    ego: np.ndarray
    start: np.ndarray
    members: np.ndarray
    radius: float
    history: int
    future: int
    stride: int
    membership: str
    n_steps: int | None = None

    @property
    def n_members(self) -> int:
        """n*, the fixed number of member series per sample."""
        return int(self.members.shape[1])

    @property
    def window(self) -> int:
        """history + future."""
        return self.history + self.future

    def __len__(self) -> int:
        return int(self.ego.shape[0])


def _count(value: Any, name: str, minimum: int = 1) -> int:
    # the kernels take 64-bit sizes: a larger one acts as 2**63, which their checks refuse
    # as any other size beyond memory or the scene (not the conversion's OverflowError)
    return min(whole_number(value, name, minimum), _MAX_COUNT)


_MAX_COUNT = 2**63


def _steps(value: Any, name: str, minimum: int = 1) -> int:
    """A window length: past 64 bits it is longer than any scene, said with the value given
    (as 2**63 the kernels' messages would name a number the caller never wrote)."""
    v = whole_number(value, name, minimum)
    if v >= _MAX_COUNT:
        raise ValueError(f"{name} = {v} steps is longer than any scene")
    return v


def _radius(value: Any, name: str = "radius") -> float:
    if not is_number(value):  # no text: positive() would read "1.2"
        raise TypeError(f"{name} must be a real number (metres), got {type(value).__name__}")
    return positive(value, name, "metres")


def _static(value: Any, n_agents: int) -> np.ndarray:
    if value is None:
        return np.zeros(n_agents, dtype=bool)
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        pass
    elif arr.dtype.kind in "iu" and np.isin(arr, (0, 1)).all():
        arr = arr.astype(bool)
    else:
        raise DTypeError(f"static must be a bool array of shape (N,), got dtype {arr.dtype}")
    if arr.shape != (n_agents,):
        raise ShapeError(
            f"static must have shape (N,) = ({n_agents},), one flag per agent column, "
            f"got {arr.shape}"
        )
    return np.ascontiguousarray(arr)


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
    """Enumerate the samples (ego, window start, members) of a scene.

    Args:
        tracks: (T, N, 2) positions in metres, NaN where an agent is absent.
        radius: cluster radius R in metres (> 0; the paper uses 1.2 and 3.7).
        history: T_h >= 1 steps of inputs.
        future: T_f >= 1 steps of labels; history + future must not exceed T.
        stride: window starts are 0, stride, 2 * stride, ...
        max_members: n* >= 1; default: the largest cluster seen (at least 1).
        membership: "history" (members found over the history) or "window" (over history and
            future; leaks which agents will enter). See the module docs.
        static: optional bool (N,): static objects, members but never egos.

    Returns:
        :class:`Samples`, ordered by start then ego.
    """
    arr = as_tracks(tracks)
    r = _radius(radius)
    t_h = _steps(history, "history")
    t_f = _steps(future, "future")
    step = _count(stride, "stride")
    n_star = None if max_members is None else _count(max_members, "max_members")
    choice(membership, "membership", MEMBERSHIPS)
    # The kernel refuses a window longer than the scene (or one whose length overflows).
    flags = _static(static, arr.shape[1])
    ego, start, members = _rs.build_samples(arr, flags, r, t_h, t_f, step, n_star, membership)
    return Samples(ego, start, members, r, t_h, t_f, step, membership, int(arr.shape[0]))


def _ego_flags(egos: Any, static: np.ndarray, n_agents: int) -> np.ndarray:
    if egos is None:
        return np.ascontiguousarray(~static)
    arr = np.asarray(egos)
    if arr.dtype.kind != "b":
        raise DTypeError(f"egos must be a bool array of shape (N,), got dtype {arr.dtype}")
    if arr.shape != (n_agents,):
        raise ShapeError(
            f"egos must have shape (N,) = ({n_agents},), one flag per agent column, got {arr.shape}"
        )
    return np.ascontiguousarray(arr)


def frame_samples(
    tracks: Any,
    radius: float,
    history: int,
    *,
    max_members: int | None = None,
    static: Any = None,
    egos: Any = None,
) -> Samples:
    """The samples of the window of ``history`` steps that ends at the last step of ``tracks``.

    The online case of :func:`build_samples`: nothing after the last step is known, so the
    samples have no future steps (``future = 0``, ``start = T - history`` for all) and their
    members follow the ``membership="history"`` rule: for the same window and n* they are
    exactly the members :func:`build_samples` gives that window. An ego is present at every
    step of the window (not necessarily afterwards, as :func:`build_samples` also requires).

    Args:
        tracks: (T, N, 2) positions, NaN where absent; T >= history (a buffer of the latest
            steps; steps before a stream began are NaN rows).
        radius, max_members, static: as for :func:`build_samples` (n* = ``max_members``,
            default the largest cluster of this window, at least 1).
        egos: optional bool (N,): the columns that may be egos (default: every column not
            ``static``; a static column named here is an ego too).

    Returns:
        :class:`Samples` with ``future = 0``, ordered by ego; :class:`SampleIndex`,
        :func:`coord_windows` and :func:`qtc_windows` give their (B, history, ...) windows.
    """
    arr = as_tracks(tracks)
    r = _radius(radius)
    t_h = _steps(history, "history")
    n_star = None if max_members is None else _count(max_members, "max_members")
    # The kernel refuses a history longer than the buffer.
    flags = _ego_flags(egos, _static(static, arr.shape[1]), arr.shape[1])
    ego, start, members = _rs.frame_samples(arr, flags, r, t_h, n_star)
    return Samples(ego, start, members, r, t_h, 0, 1, "history", int(arr.shape[0]))


def _check_samples(samples: Any) -> Samples:
    if not isinstance(samples, Samples):
        raise TypeError(
            f"samples must be a masi_fast.Samples (from build_samples), got {type(samples)}"
        )
    return samples


def _rows(rows: Any, count: int) -> np.ndarray:
    if rows is None:
        return np.arange(count, dtype=np.int64)
    arr = as_int_array(rows, "rows")
    if arr.ndim != 1:
        raise ShapeError(f"rows must be a 1-D array of sample indices, got shape {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= count):
        bad = arr[(arr < 0) | (arr >= count)][0]
        raise ValueError(f"rows holds {bad}, not a sample index (there are {count} samples)")
    return np.ascontiguousarray(arr)


def _arrays(samples: Samples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # A Samples can be built by hand: check its scalars too, not only build_samples' output.
    _steps(samples.history, "samples.history")
    _steps(samples.future, "samples.future", minimum=0)  # 0: frame_samples
    _radius(samples.radius, "samples.radius")
    ego = as_int_array(samples.ego, "samples.ego")
    start = as_int_array(samples.start, "samples.start")
    members = as_int_array(samples.members, "samples.members")
    if ego.ndim != 1 or start.shape != ego.shape or members.ndim != 2 or len(members) != len(ego):
        raise ShapeError(
            "samples must hold ego (S,), start (S,) and members (S, n*), got "
            f"{ego.shape}, {start.shape}, {members.shape}"
        )
    return ego, start, members


class SampleIndex(_rs.SampleIndex):
    """The samples of a scene, checked against it once, for the window functions.

    ``SampleIndex(tracks, samples)`` checks the scene (T, N, 2) and every sample of
    :func:`build_samples` (ego and members are agent columns, every window lies inside the
    scene); :meth:`coord_windows` and :meth:`qtc_windows` then only check the rows they are
    given, so a training loop pays for the scene once, not on every batch.

    The scene is kept by reference when it is already a C-contiguous float64 array (else one
    copy is made), and so are the sample arrays: do not modify them while the index is in use.
    (A call checks its rows against the arrays as they are then, so a change gives other
    numbers, never a read outside the scene.)

    Attributes (read-only): ``tracks``, ``ego``, ``start``, ``members``, ``history``,
    ``future``, ``radius``, ``n_members``; ``len(index)`` is the number of samples.
    """

    __slots__ = ()

    def __new__(cls, tracks: Any, samples: Samples) -> SampleIndex:
        s = _check_samples(samples)
        # numpy makes the contiguous copy (a MemoryError for an impossible size, e.g. a huge
        # broadcast view), not Rust.
        arr = np.ascontiguousarray(as_tracks(tracks))
        ego, start, members = (np.ascontiguousarray(a) for a in _arrays(s))
        steps = int(s.history), int(s.future)  # checked by _arrays: below 2**63
        return super().__new__(cls, arr, ego, start, members, *steps, float(s.radius))

    def __reduce__(self) -> tuple:
        arrays = (self.tracks, self.ego, self.start, self.members)
        return (_rebuild_index, (*arrays, self.history, self.future, self.radius))

    def coord_windows(self, rows: Any = None) -> np.ndarray:
        """Coordinates of the samples' windows relative to the ego's last history position.

        Args:
            rows: sample indices to gather (1-D); None = all.

        Returns:
            float64 (B, history + future, 1 + n*, 2), B = len(rows): slot 0 is the ego, slot
            1 + j member j; positions minus the ego's position at step start + history - 1 (so
            the ego is at the origin there); NaN where an agent is absent or the member is fake.
        """
        return super().coord_windows(_rows(rows, len(self)))

    def qtc_windows(
        self,
        variant: str = "c1",
        *,
        rows: Any = None,
        definition: str = "paper",
        threshold: float = 0.0,
        angle_threshold: float = 0.0,
    ) -> np.ndarray:
        """QTC dictionary indices of (ego, member) over the samples' windows.

        Entry [b, τ, j] is the index of the QTC state of the pair (ego, member j) for the
        motion from step t - 1 to t, t = start + τ, computed from the relative coordinates of
        :meth:`coord_windows` (extended by step start - 1). It is the impossible index (3**m)
        when member j is fake, either agent is absent at t - 1 or t, t == 0, or the distance
        between ego and member at t exceeds the radius. The first ``history`` steps are the
        network inputs, the last ``future`` the labels.

        Returns:
            uint16 (B, history + future, n*), B = len(rows) (None = all samples).
        """
        opts = _qtc_options(variant, definition, threshold, angle_threshold)
        return super().qtc_windows(_rows(rows, len(self)), *opts)


def _rebuild_index(*args: Any) -> SampleIndex:
    return _rs.SampleIndex.__new__(SampleIndex, *args)


def coord_windows(tracks: Any, samples: Samples, *, rows: Any = None) -> np.ndarray:
    """Coordinates of the samples' windows relative to the ego's last history position.

    Args:
        tracks: the (T, N, 2) scene the samples were built from.
        samples: from :func:`build_samples`.
        rows: sample indices to gather (1-D); None = all.

    Returns:
        float64 (B, history + future, 1 + n*, 2), as :meth:`SampleIndex.coord_windows` (build
        a :class:`SampleIndex` once to gather many batches of one scene).
    """
    return SampleIndex(tracks, samples).coord_windows(rows)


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
    """QTC dictionary indices of (ego, member) over the samples' windows.

    Entry [b, τ, j] is the index of the QTC state of the pair (ego, member j) for the motion
    from step t - 1 to t, t = start + τ, computed from the relative coordinates of
    :func:`coord_windows` (extended by step start - 1). It is the impossible index (3**m) when
    member j is fake, either agent is absent at t - 1 or t, t == 0, or the distance between ego
    and member at t exceeds the samples' radius. The first ``history`` steps are the network
    inputs, the last ``future`` the labels.

    Returns:
        uint16 (B, history + future, n*), B = len(rows) (None = all samples); see
        :meth:`SampleIndex.qtc_windows`.
    """
    index = SampleIndex(tracks, samples)
    return index.qtc_windows(
        variant,
        rows=rows,
        definition=definition,
        threshold=threshold,
        angle_threshold=angle_threshold,
    )


def qtc_from_coords(
    coords: Any,
    variant: str,
    radius: float,
    *,
    definition: str = "paper",
    threshold: float = 0.0,
    angle_threshold: float = 0.0,
) -> np.ndarray:
    """QTC indices of coordinate windows: how predicted coordinates become QTC labels.

    Args:
        coords: (B, T, 1 + n*, 2) positions in any common frame (e.g. relative to the anchor),
            slot 0 the ego; NaN = absent / fake.
        variant: "b", "c1" or "c2".
        radius: R; a pair farther apart than R at step τ is impossible there.

    Returns:
        uint16 (B, T - 1, n*): entry [b, τ - 1, j] for the motion τ - 1 -> τ of the pair
        (slot 0, slot 1 + j), τ = 1 .. T - 1, impossible where a point is NaN or the distance
        at τ exceeds ``radius``. To score a prediction exactly like the truth::

            true = qtc_from_coords(window_coords[:, history - 1:], ...)
            pred = qtc_from_coords(concat(window_coords[:, history - 1 : history], predicted))
    """
    arr = np.asarray(coords)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(f"coords must be a real float array (B, T, 1 + n*, 2), got {arr.dtype}")
    if arr.ndim != 4 or arr.shape[3] != 2 or arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ShapeError(
            f"coords must have shape (B, T, 1 + n*, 2) with T >= 1 and at least the ego slot, "
            f"got {arr.shape}"
        )
    arr = np.ascontiguousarray(arr, dtype=np.float64)  # numpy's copy: MemoryError, no abort
    if np.isinf(arr).any():
        raise ValueError("coords must hold finite coordinates or NaN (absent), found inf")
    opts = _qtc_options(variant, definition, threshold, angle_threshold)
    return _rs.qtc_from_coords(arr, _radius(radius), *opts)
