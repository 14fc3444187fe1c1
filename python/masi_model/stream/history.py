"""The resampled recent history of every agent of a stream (the rule: :mod:`masi_model.stream`)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from masi_fast import natural_key
from masi_fast.scene import GRID_TOL, last_step

#: Default longest gap between two observations of an agent that is interpolated (seconds).
MAX_GAP_S = 0.5


@dataclass
class _Agent:
    kind: str
    slot: int
    key: tuple
    last_t: float
    last_xy: np.ndarray
    last_step: int | None  # the latest step where it has a position


class TrackHistory:
    """The latest ``steps`` resampled steps of every agent of a stream (see the module docs).

    Args:
        fps: the model's frame rate (steps per second).
        steps: how many steps to keep (T_h + 1: a window and the step before it, whose motion
            the first QTC input describes).
        max_gap_s: the longest gap between two observations of an agent that is interpolated.
    """

    def __init__(self, fps: float, steps: int, *, max_gap_s: float = MAX_GAP_S) -> None:
        if not isinstance(fps, numbers.Real) or isinstance(fps, bool) or not fps > 0:
            raise ValueError(f"fps must be a number > 0, got {fps!r}")
        if not isinstance(steps, numbers.Integral) or isinstance(steps, bool) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        self.fps, self.steps = float(fps), int(steps)
        self.max_gap_s = max_gap_s
        self.reset()

    @property
    def max_gap_s(self) -> float:
        """The longest gap between two observations of an agent that is interpolated (s)."""
        return self._max_gap_s

    @max_gap_s.setter
    def max_gap_s(self, value: float) -> None:
        if not isinstance(value, numbers.Real) or not (0 <= value < math.inf):
            raise ValueError(f"max_gap_s must be a finite number >= 0, got {value!r}")
        self._max_gap_s = float(value)

    def reset(self) -> None:
        """Forget everything: the next frame starts a new stream (and a new time grid)."""
        self.t0: float | None = None
        self.last_t: float | None = None
        self.step: int | None = None  # the current step
        self._agents: dict[str, _Agent] = {}
        self._ring = np.full((self.steps, 16, 2), np.nan)
        self._free = list(range(16))[::-1]
        self._objects = 0

    def step_time(self, step: int) -> float:
        """The time of a step (seconds, the stream's clock)."""
        return float(self.t0 + step / self.fps) if self.t0 is not None else math.nan

    def check(self, timestamp: float, ids: list[str], kinds: list[str]) -> None:
        """Refuse a frame that cannot follow the frames so far (nothing changes)."""
        if self.last_t is not None and not timestamp > self.last_t:
            what = "repeats" if timestamp == self.last_t else "comes before"
            raise ValueError(
                f"timestamp {timestamp!r} {what} the previous frame's {self.last_t!r}: frames "
                "must come in strictly increasing time (this frame was ignored)"
            )
        for i, k in zip(ids, kinds):
            agent = self._agents.get(i)
            if agent is not None and (agent.kind == "object") != (k == "object"):
                raise ValueError(
                    f"agent {i!r} was seen as kind {agent.kind!r}, now {k!r}: a key object "
                    "stays one (this frame was ignored)"
                )

    def add(self, timestamp: float, ids: list[str], xy: np.ndarray, kinds: list[str]) -> int:
        """Add one frame (ids, (N, 2) world positions and kinds of the agents seen); the
        current step after it. A frame :meth:`check` refuses changes nothing."""
        xy = np.array(xy, dtype=np.float64).reshape(-1, 2)  # our own copy: kept for later
        if not len(ids) == len(xy) == len(kinds):
            raise ValueError(
                f"one position and one kind per id: {len(ids)} ids, {len(xy)} positions, "
                f"{len(kinds)} kinds"
            )
        self.check(timestamp, ids, kinds)
        if self.t0 is None:
            self.t0 = timestamp
        new = last_step(self.t0, timestamp, self.fps)
        tol = GRID_TOL / self.fps
        self._advance(new)
        lo = new - self.steps + 1
        for i, p, k in zip(ids, xy, kinds):
            agent = self._agents.get(i)
            if agent is None:
                agent = self._register(i, k, p, timestamp)
            if k == "object":
                self._ring[:, agent.slot] = p
                agent.last_xy, agent.last_t, agent.last_step = p, timestamp, new
                continue
            first = max(lo, 0 if agent.last_step is None else agent.last_step + 1)
            if first > lo and abs(self.t0 + (first - 1) / self.fps - timestamp) <= tol:
                first -= 1  # a second observation at that step: the later one, as resample
            gap = timestamp - agent.last_t
            for step in range(first, new + 1):
                g = self.t0 + step / self.fps
                if abs(g - timestamp) <= tol:  # at an observation (Scene.resample's rule)
                    self._ring[step % self.steps, agent.slot] = p
                    agent.last_step = step
                elif agent.last_t < g < timestamp and gap <= self.max_gap_s + 1e-12:
                    w = (g - agent.last_t) / gap
                    self._ring[step % self.steps, agent.slot] = agent.last_xy + w * (
                        p - agent.last_xy
                    )
                    agent.last_step = step
            agent.last_t, agent.last_xy = timestamp, p
        self.last_t, self.step = timestamp, new
        self._forget(lo)
        return new

    def window(self) -> tuple[np.ndarray, list[str], list[str]]:
        """The kept steps of the agents that have a position in them, oldest step first:
        tracks (steps, N, 2) (NaN where absent, and at steps before the stream began), ids and
        kinds, columns in the scene order (see the module docs)."""
        if self.step is None:
            return np.full((self.steps, 0, 2), np.nan), [], []
        steps = np.arange(self.step - self.steps + 1, self.step + 1)
        live = [(a.key, i, a) for i, a in self._agents.items() if a.last_step is not None]
        live = [x for x in live if x[2].kind == "object" or x[2].last_step >= steps[0]]
        live.sort(key=lambda x: x[0])
        slots = np.array([a.slot for _, _, a in live], dtype=np.int64)
        tracks = self._ring[np.mod(steps, self.steps)][:, slots]
        tracks[steps < 0] = np.nan
        return tracks, [i for _, i, _ in live], [a.kind for _, _, a in live]

    def _advance(self, new: int) -> None:
        old = -1 if self.step is None else self.step
        if new == old:
            return
        rows = np.mod(np.arange(max(old + 1, new - self.steps + 1), new + 1), self.steps)
        self._ring[rows] = np.nan
        for a in self._agents.values():
            if a.kind == "object":
                self._ring[rows, a.slot] = a.last_xy

    def _register(self, ident: str, kind: str, xy: np.ndarray, timestamp: float) -> _Agent:
        if not self._free:
            cap = self._ring.shape[1]
            grown = np.full((self.steps, 2 * cap, 2), np.nan)
            grown[:, :cap] = self._ring
            self._ring = grown
            self._free = list(range(cap, 2 * cap))[::-1]
        slot = self._free.pop()
        self._ring[:, slot] = np.nan
        if kind == "object":
            key: tuple = (1, self._objects)
            self._objects += 1
        else:
            key = (0, natural_key(ident))
        # last_t just before the first observation: nothing to interpolate from yet.
        agent = _Agent(kind, slot, key, -math.inf, xy, None)
        self._agents[ident] = agent
        return agent

    def _forget(self, lo: int) -> None:
        """Drop movers with no position left in the window that can no longer be interpolated
        to (their last observation is more than max_gap_s old)."""
        assert self.last_t is not None
        for ident in list(self._agents):
            a = self._agents[ident]
            if a.kind == "object":
                continue
            stale = self.last_t - a.last_t > self.max_gap_s
            if stale and (a.last_step is None or a.last_step < lo):
                self._free.append(a.slot)
                del self._agents[ident]

    def __len__(self) -> int:
        return len(self._agents)


__all__ = ["MAX_GAP_S", "TrackHistory"]
