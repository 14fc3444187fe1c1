"""What a replay holds: the pictures (what one frame shows) and its links to the ego's members."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Span:
    """What a replay follows: the ego, the frames fed (from ``warm``) and drawn (every
    ``every``-th of ``shown``), the relation shown ``lookahead`` steps ahead (result ``name``,
    e.g. ``"ts,1"``) and whether to show progress bars."""

    ego: str
    warm: int
    shown: np.ndarray
    every: int
    lookahead: int
    name: str
    progress: bool


@dataclass
class Link:
    """One member of the ego's cluster in one picture."""

    index: int
    member: str
    xy: tuple[float, float]
    predicted: str  # QTC_C1 state, e.g. "-+0-"; "out" for the impossible state (beyond R)
    true: str
    distance: int | None  # d_QTC between them; None when the truth is not known
    color: str


@dataclass
class Picture:
    """What one frame of the replay shows (the data every renderer draws)."""

    frame: int
    time: float
    ids: list[str]
    kinds: list[str]
    xy: np.ndarray  # (N, 2) present agents and objects
    ego: str | None
    ego_xy: tuple[float, float] | None
    links: list[Link] = field(default_factory=list)
    paths: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (slots, 1 + T, 2)
    events: list[dict[str, Any]] = field(default_factory=list)  # the predictor's approaches


@dataclass
class Replay:
    """The result of :func:`replay`: the pictures, the file they were written to, and what
    each one drew (``drawn``: counts of agents, links and paths taken from the drawing)."""

    path: Path
    ego: str
    pictures: list[Picture]
    view: tuple[float, float, float, float]
    radius: float
    variant: str
    near_m: float
    scene: Any
    title: str
    caption: str
    fps: float
    every: int
    drawn: list[dict[str, int]] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return len(self.pictures)


__all__ = ["Link", "Picture", "Replay"]
