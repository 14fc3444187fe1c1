"""Online prediction: frame after frame of tracker output in, predicted QTC relations out.

A robot's tracker gives, at irregular times, the ids and positions of the agents it sees. The
:class:`Predictor` keeps the short history each agent needs (:class:`TrackHistory`, resampled
to the model's frame rate), builds the radial clusters of the current step with the rule of
:func:`masi_fast.build_samples` (``membership="history"``: nothing after the current step is
used; :func:`masi_fast.frame_samples`), turns them into the very batch a ``ClusterDataset``
gives for that window, and predicts it with :func:`masi_model.evaluate.predict_batch`, the one
function through which the offline evaluation predicts too. So the prediction for a step is the
one the offline pipeline computes for the window that ends at that step (tested by replaying a
recorded scene frame by frame)::

    p = Predictor.load("runs/demo", framework="ts", radius=3.7)
    out = p.update(12.4, ["pedestrian:12", "robot"], [[3.1, 0.4], [0.0, 0.0]])
    out.labels["ts,1"]      # (E, T_f, n*) predicted QTC_C1 states of every ego's members
    out.coords              # (E, T_f, 1 + n*, 2) predicted world positions (F^ts, const. vel.)
    out.summary             # ["pedestrian:12 approaches robot, reaches < 1.2 m in about 2.4 s"]

Resampling (:class:`TrackHistory`). Steps are at ``t0 + k / fps`` (t0 the first frame's time).
An agent gets a position at a step only from its own observations: exactly at one of them, or by
linear interpolation between two consecutive ones at most ``max_gap_s`` apart (default 0.5 s),
never by extrapolation: an agent missing from the latest frame is absent at the current step
(and a later observation within ``max_gap_s`` fills the steps it missed). This is
:meth:`masi_fast.Scene.resample` of the observations so far, step for step. Key objects
(kind ``"object"``) are present at every step, as in the scenes the models were trained on.

Columns are ordered as the loaders order a scene's columns (moving agents in natural id order,
then key objects in the order they were given), which decides the order of members at equal
distance. Ids are compared as strings (12 and "12" are one agent).
"""

from __future__ import annotations

import json
import math
import numbers
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import masi_fast
from masi_fast import natural_key

from . import require_torch

torch = require_torch()

from .baselines import ConstantVelocity, Persistence  # noqa: E402  (after the torch check)
from .evaluate import predict_batch  # noqa: E402
from .frameworks import RESULT_VARIANT, get_framework  # noqa: E402

#: Kinds of agents a frame may name.
KINDS = masi_fast.scene.KINDS
#: Predictors by name: the three frameworks and the two baselines.
PREDICTORS = ("ts", "QTC-4", "QTC-6", "cv", "persist")
#: Default longest gap between two observations of an agent that is interpolated (seconds).
MAX_GAP_S = 0.5
#: Distance (metres) below which a predicted approach is reported (the paper's R1).
NEAR_M = 1.2
# The batch keys of the future part of a window: absent online.
_FUTURE_KEYS = ("y", "y_mask", "y_qtc1", "y_qtc2")


# --- input checks --------------------------------------------------------------------------
def _timestamp(value: Any) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise TypeError(f"timestamp must be a number of seconds, got {type(value).__name__}")
    t = float(value)
    if not math.isfinite(t):
        raise ValueError(f"timestamp must be finite, got {value!r}")
    return t


def _ids(values: Any) -> list[str]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise TypeError("ids must be a sequence of str or int ids (one per agent)")
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (str, numbers.Integral)):
            raise TypeError(f"ids must be str or int, got {v!r} ({type(v).__name__})")
        text = str(v)
        if not text:
            raise ValueError("ids must not be empty strings")
        out.append(text)
    if len(set(out)) != len(out):
        seen: set[str] = set()
        dup = next(i for i in out if i in seen or seen.add(i))  # type: ignore[func-returns-value]
        raise ValueError(f"ids must be unique within a frame, {dup!r} appears twice")
    return out


def _positions(values: Any, count: int) -> np.ndarray:
    arr = np.asarray(values)
    if count == 0 and arr.size == 0:  # an empty frame: [] or (0, 2)
        return np.zeros((0, 2))
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"positions must be real numbers of shape (N, 2), got dtype {arr.dtype}")
    if arr.shape != (count, 2):
        raise ValueError(
            f"positions must have shape (N, 2) = ({count}, 2), one (x, y) per id, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError("positions must be finite (leave an agent out of the frame when unseen)")
    return arr.astype(np.float64)


def _kinds(values: Any, count: int) -> list[str]:
    if values is None:
        return ["person"] * count
    if isinstance(values, str):
        values = [values] * count
    out = [str(k) for k in values]
    if len(out) != count:
        raise ValueError(f"kinds must have one entry per id ({count}), got {len(out)}")
    bad = [k for k in out if k not in KINDS]
    if bad:
        raise ValueError(f"kinds must be one of {KINDS}, got {bad[0]!r}")
    return out


def _pose(value: Any) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu" or arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(f"pose must be the robot's finite (x, y, yaw) in the world, got {value!r}")
    return arr.astype(np.float64)


# --- history -------------------------------------------------------------------------------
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
        if not isinstance(max_gap_s, numbers.Real) or not (0 <= max_gap_s < math.inf):
            raise ValueError(f"max_gap_s must be a finite number >= 0, got {max_gap_s!r}")
        self.fps, self.steps, self.max_gap_s = float(fps), int(steps), float(max_gap_s)
        self.reset()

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
        new = int(math.floor((timestamp - self.t0) * self.fps + 1e-9))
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
            gap = timestamp - agent.last_t
            for step in range(first, new + 1):
                g = self.t0 + step / self.fps
                if g == timestamp:  # exactly at an observation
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


# --- output --------------------------------------------------------------------------------
@dataclass
class FramePrediction:
    """What the predictor says after one frame (plain numpy arrays).

    Attributes:
        timestamp: the frame's time; ``step`` and ``time`` the current step and its time (the
            step the window ends at, ``time <= timestamp``).
        egos: (E,) str ids of the egos (agents present at every step of the window).
        members: (E, n*) str ids of each ego's members, "" for a fake member.
        labels: result name ("ts,1", "ts,2", "QTC-4", "cv,1", ...) -> (E, T_f, n*) int64
            predicted QTC indices of (ego, member j) at steps ``step + 1 .. step + T_f``.
        probs: (E, T_f, n*, classes) float32 softmax of F^QTC-4 / F^QTC-6, else None.
        coords: (E, T_f, 1 + n*, 2) float64 predicted world positions (slot 0 the ego) for
            F^ts and constant velocity, else None.
        events: one dict per predicted approach: ``ego``, ``member`` (the cluster),
            ``agent`` approaches ``target`` (one is the ego, the other the member),
            ``distance_m`` now, ``eta_s`` until within ``near_m`` (predicted coordinates) or
            ``for_s`` of predicted approach (QTC frameworks), the other None.
        summary: the events as sentences.
        inputs: the batch the model was given (the ClusterDataset layout, no future keys).
        seconds: wall time of the update (history, clusters, prediction, summary).
        model_seconds: the part of it the prediction itself took (the network's forward pass
            or the baseline's extrapolation).
    """

    timestamp: float
    step: int
    time: float
    egos: np.ndarray
    members: np.ndarray
    labels: dict[str, np.ndarray]
    probs: np.ndarray | None = None
    coords: np.ndarray | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    summary: list[str] = field(default_factory=list)
    inputs: dict[str, Any] | None = None
    seconds: float = 0.0
    model_seconds: float = 0.0

    def record(self, *, digits: int = 3) -> dict[str, Any]:
        """A JSON-able dict of the frame (the line ``masi stream`` writes): per ego its
        members, predicted QTC indices and, when there are any, the predicted positions and
        the probability of each predicted state."""

        def r(a: np.ndarray) -> Any:
            # NaN (an agent never seen) is not JSON: null.
            return np.where(np.isnan(a), None, np.round(a, digits)).tolist()

        egos = []
        for e, ego in enumerate(self.egos.tolist()):
            real = self.members[e] != ""
            item: dict[str, Any] = {
                "id": ego,
                "members": self.members[e][real].tolist(),
                "labels": {k: v[e][:, real].tolist() for k, v in self.labels.items()},
            }
            if self.coords is not None:
                slots = np.concatenate([[True], real])
                item["coords"] = r(self.coords[e][:, slots])
            if self.probs is not None:
                name = next(iter(self.labels))
                pick = np.take_along_axis(self.probs[e], self.labels[name][e][..., None], -1)
                item["prob"] = r(pick[..., 0][:, real])
            egos.append(item)
        return {
            "t": self.timestamp,
            "step": self.step,
            "time": round(self.time, 6),
            "egos": egos,
            "summary": self.summary,
            "latency_ms": round(1e3 * self.seconds, 3),
        }


# --- the predictor -------------------------------------------------------------------------
class Predictor:
    """Online prediction of QTC relations from tracker frames (see the module docs).

    Args:
        model: a trained :class:`masi_model.darnn.DARNN`, :class:`ConstantVelocity` or
            :class:`Persistence`.
        framework: "ts", "QTC-4", "QTC-6" (the model's), "cv" or "persist".
        radius: R of the clusters (metres); history, future: T_h, T_f (steps); n_members: n*;
            fps: the model's frame rate (those of the experiment it was trained on).
        objects: key objects {name: (x, y)} present at every step (a trained run's scenes
            have the café's; :meth:`load` passes them).
        egos: ids of the agents to predict for (e.g. ``["robot", "order_point"]``: a key
            object named here leads a cluster too); None = every moving agent.
        max_gap_s: longest gap between two observations of an agent that is interpolated.
        robot_id: when a frame comes with the robot's ``pose``, the robot joins the frame as
            this id (kind "robot") at the pose's position; None = do not add it.
        near_m: distance under which a predicted approach is reported in the summary.
        config: the run's config (the dataset settings the model was trained with).
        device: torch device of the network.
    """

    def __init__(
        self,
        model: Any,
        *,
        framework: str,
        radius: float,
        history: int,
        future: int,
        n_members: int,
        fps: float,
        objects: dict[str, Sequence[float]] | None = None,
        egos: Iterable[Any] | None = None,
        max_gap_s: float = MAX_GAP_S,
        robot_id: str | None = "robot",
        near_m: float = NEAR_M,
        config: dict | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        from .darnn import DARNN
        from .utils import resolve_device

        if framework not in PREDICTORS:
            raise ValueError(f"framework must be one of {PREDICTORS}, got {framework!r}")
        self.framework = framework
        self.key = "ts" if framework in ("ts", "cv", "persist") else get_framework(framework).key
        want = {"cv": ConstantVelocity, "persist": Persistence}.get(framework, DARNN)
        if not isinstance(model, want):
            raise TypeError(f"a {framework!r} predictor needs a {want.__name__}, got {model!r}")
        self.radius = float(radius)
        self.history, self.future, self.n_members = int(history), int(future), int(n_members)
        if isinstance(model, DARNN):
            n_series = self.n_members + (1 if self.key == "ts" else 0)
            if (model.history, model.future, model.n_series) != (
                self.history,
                self.future,
                n_series,
            ):
                raise ValueError(
                    f"the model takes T_h = {model.history}, T_f = {model.future}, "
                    f"{model.n_series} series; the predictor was set up for T_h = "
                    f"{self.history}, T_f = {self.future}, n* = {self.n_members}"
                )
            self.device = resolve_device(device)
            model = model.to(self.device).eval()
        else:
            self.device = torch.device("cpu")
        self.model = model
        self.fps = float(fps)
        self.near_m = float(near_m)
        self.robot_id = robot_id
        self.config = config
        if isinstance(egos, (str, numbers.Integral)):
            egos = [egos]
        self.egos = None if egos is None else set(_ids(list(egos)))
        self.tracks = TrackHistory(self.fps, self.history + 1, max_gap_s=max_gap_s)
        self.objects = {str(k): np.asarray(v, dtype=np.float64) for k, v in (objects or {}).items()}
        for name, xy in self.objects.items():
            if xy.shape != (2,) or not np.isfinite(xy).all():
                raise ValueError(f"objects[{name!r}] must be a finite (x, y), got {xy!r}")
        self.name = framework

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def load(
        cls,
        source: str | Path,
        *,
        framework: str | None = None,
        radius: float | None = None,
        horizon_s: float | None = None,
        fps: float | None = None,
        objects: dict[str, Sequence[float]] | None = None,
        **options: Any,
    ) -> Predictor:
        """A predictor from a run directory or a checkpoint.

        Args:
            source: a run directory (``masi demo`` / ``masi run`` output), or a checkpoint
                (``train/<experiment>/checkpoints/best.pt``: inside a run directory its
                experiment is read from there; elsewhere ``radius`` and ``fps`` are needed).
            framework: "ts", "QTC-4", "QTC-6", "cv" (constant velocity: no model at all, the
                window settings of the run's F^ts experiment) or "persist"; default: F^ts when
                the run trained it, else its first experiment.
            radius, horizon_s: choose the experiment (default: the run's first match).
            fps: the frame rate (a run directory's own by default).
            objects: key objects; default: those of the run's scenes (the café's).
            options: the other arguments of :class:`Predictor` (egos, max_gap_s, device, ...).
        """
        from .checkpoints import load_model
        from .pipeline.rundir import RunDir

        path = Path(source)
        if path.is_file():
            run_dir = path.parents[3] if len(path.parents) > 3 else None
            if run_dir is not None and (run_dir / "preprocess.json").is_file():
                key = path.parents[1].name
                exp, record, cfg = _experiment(RunDir(run_dir), key=key)
                model = load_model(path, options.get("device", "cpu"))
                return cls._from_run(model, exp, record, cfg, RunDir(run_dir), objects, **options)
            return cls._from_checkpoint(path, radius, fps, objects, **options)
        if not (path / "preprocess.json").is_file():
            raise FileNotFoundError(
                f"{path} is neither a checkpoint nor a run directory (no preprocess.json): "
                "train one with 'masi demo' or 'masi run'"
            )
        run = RunDir(path)
        exp, record, cfg = _experiment(run, framework, radius, horizon_s)
        want = framework or exp["framework"]
        if want == "cv":
            model: Any = ConstantVelocity()
        elif want == "persist":
            model = Persistence()
        else:
            model = load_model(run.best_checkpoint(exp["experiment"]), options.get("device", "cpu"))
        return cls._from_run(
            model, exp, record, cfg, run, objects, framework=want, fps=fps, **options
        )

    @classmethod
    def _from_run(
        cls,
        model: Any,
        exp: dict,
        record: dict,
        cfg: dict,
        run: Any,
        objects: dict | None,
        *,
        framework: str | None = None,
        fps: float | None = None,
        **options: Any,
    ) -> Predictor:
        if cfg["samples"]["membership"] != "history":
            warnings.warn(
                f"{run.path} was trained with samples.membership = "
                f"{cfg['samples']['membership']!r}; online clusters can only use the history "
                "(membership = 'history'), so the model sees other clusters than in training",
                stacklevel=3,
            )
        if objects is None:
            objects = _run_objects(run)
        p = cls(
            model,
            framework=framework or exp["framework"],
            radius=float(exp["radius_m"]),
            history=int(exp["history"]),
            future=int(exp["future"]),
            n_members=int(exp["n_members"]),
            fps=float(fps or record["fps"]),
            objects=objects,
            config=cfg,
            **options,
        )
        same = p.framework == exp["framework"]
        p.name = exp["experiment"] if same else f"{p.framework}_R{p.radius:g}_T{exp['horizon_s']:g}"
        return p

    @classmethod
    def _from_checkpoint(
        cls,
        path: Path,
        radius: float | None,
        fps: float | None,
        objects: dict | None,
        **options: Any,
    ) -> Predictor:
        from .checkpoints import load_model

        if radius is None or fps is None:
            raise ValueError(
                f"{path} is not inside a run directory: give radius= and fps= (the cluster "
                "radius and frame rate the model was trained with)"
            )
        model = load_model(path, options.get("device", "cpu"))
        fw = {None: "ts", 82: "QTC-4", 730: "QTC-6"}.get(model.n_classes)
        if fw is None:
            raise ValueError(f"{path}: a model with {model.n_classes} classes is no framework")
        n_members = model.n_series - (1 if fw == "ts" else 0)
        return cls(
            model,
            framework=fw,
            radius=radius,
            history=model.history,
            future=model.future,
            n_members=n_members,
            fps=fps,
            objects=objects,
            **options,
        )

    @classmethod
    def constant_velocity(
        cls,
        *,
        fps: float,
        radius: float,
        history: int = 5,
        horizon_s: float = 3.2,
        n_members: int = 16,
        **options: Any,
    ) -> Predictor:
        """The constant-velocity baseline with no trained model at all (the paper's F^ts
        window by default: T_h = 5 steps, T_f = 3.2 s, n* = 16)."""
        future = max(1, int(round(horizon_s * fps)))
        return cls(
            ConstantVelocity(),
            framework="cv",
            radius=radius,
            history=history,
            future=future,
            n_members=n_members,
            fps=fps,
            **options,
        )

    # -- streaming --------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the stream (e.g. after the tracker restarted)."""
        self.tracks.reset()

    def update(
        self,
        timestamp: float,
        ids: Sequence[Any],
        positions: Any,
        *,
        kinds: Sequence[str] | str | None = None,
        pose: Sequence[float] | None = None,
    ) -> FramePrediction:
        """Add one frame of tracker output and predict the current step.

        Args:
            timestamp: seconds (any clock), strictly increasing from frame to frame.
            ids: the tracker's ids of the agents seen in this frame (str or int, unique).
            positions: (N, 2) their positions: world frame, or the robot's frame when
                ``pose`` is given.
            kinds: "person" (default), "robot" or "object" per id (or one for all).
            pose: the robot's (x, y, yaw) in the world: ``positions`` are robot-local and
                are moved to the world with :func:`masi_fast.to_world`; the robot joins the
                frame as ``robot_id``.

        A frame that cannot be used (a repeated or earlier timestamp, a malformed id or
        position) raises ValueError / TypeError and leaves the predictor as it was.
        """
        t_start = time.perf_counter()
        self.observe(timestamp, ids, positions, kinds=kinds, pose=pose)
        out = self.predict()
        out.seconds = time.perf_counter() - t_start
        return out

    def observe(
        self,
        timestamp: float,
        ids: Sequence[Any],
        positions: Any,
        *,
        kinds: Sequence[str] | str | None = None,
        pose: Sequence[float] | None = None,
    ) -> int:
        """Add one frame without predicting (e.g. to predict at a lower rate than the tracker
        runs); the current step. Arguments and errors as :meth:`update`."""
        t = _timestamp(timestamp)
        names = _ids(ids)
        xy = _positions(positions, len(names))
        kind = _kinds(kinds, len(names))
        robot_pose = _pose(pose)
        if robot_pose is not None:
            xy = masi_fast.to_world(xy[None], robot_pose[None])[0] if len(xy) else xy
            if self.robot_id is not None and self.robot_id not in names:
                names.append(self.robot_id)
                xy = np.concatenate([xy, robot_pose[None, :2]])
                kind.append("robot")
        extra = [name for name in self.objects if name not in set(names)]
        if extra:
            xy = np.concatenate([xy, np.array([self.objects[n] for n in extra])])
            names += extra
            kind += ["object"] * len(extra)
        return self.tracks.add(t, names, xy, kind)

    def predict(self) -> FramePrediction:
        """The prediction for the current step (the last frame's); empty before any frame."""
        t_start = time.perf_counter()
        step = -1 if self.tracks.step is None else self.tracks.step
        last = math.nan if self.tracks.last_t is None else self.tracks.last_t
        out = self._predict(last, step)
        out.seconds = time.perf_counter() - t_start
        return out

    def _predict(self, t: float, step: int) -> FramePrediction:
        tracks, ids, kinds = self.tracks.window()
        if step < 0:
            tracks = np.full((self.history + 1, 0, 2), np.nan)
        ids_arr = np.array(ids, dtype=str)
        static = np.array([k == "object" for k in kinds], dtype=bool)
        egos = ~static if self.egos is None else np.isin(ids_arr, list(self.egos))
        samples = masi_fast.frame_samples(
            tracks, self.radius, self.history, max_members=self.n_members, static=static, egos=egos
        )
        n = len(samples)
        empty = FramePrediction(
            t,
            step,
            self.tracks.step_time(step),
            np.zeros(0, dtype=str),
            np.zeros((0, self.n_members), dtype=str),
            {},
        )
        if n == 0:
            return empty
        ds = self._dataset(tracks, samples)
        batch = {k: v for k, v in ds.get_batch(np.arange(n)).items() if k not in _FUTURE_KEYS}
        pred = predict_batch(
            self.model,
            batch,
            framework=self.key,
            radius=self.radius,
            future=self.future,
            device=self.device,
            with_probs=True,
        )
        members = np.where(samples.members >= 0, ids_arr[np.maximum(samples.members, 0)], "")
        coords = None
        if pred.coords is not None:
            anchor = tracks[-1, samples.ego]  # the egos' positions at the current step
            coords = pred.coords + anchor[:, None, None, :]
        out = FramePrediction(
            t,
            step,
            self.tracks.step_time(step),
            ids_arr[samples.ego],
            members,
            {k: np.asarray(v, dtype=np.int64) for k, v in pred.labels.items()},
            probs=pred.probs,
            coords=coords,
            inputs=batch,
            model_seconds=pred.seconds,
        )
        out.events = self._events(out, tracks, samples, static)
        out.summary = [_sentence(e, self.near_m) for e in out.events]
        return out

    def _dataset(self, tracks: np.ndarray, samples: masi_fast.Samples) -> Any:
        from .pipeline.datasets import cluster_dataset

        return cluster_dataset(self.config or {}, self.key, tracks, samples)

    def _events(
        self, out: FramePrediction, tracks: np.ndarray, samples: masi_fast.Samples, static: Any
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
        if out.coords is not None:
            with np.errstate(invalid="ignore"):
                far_now = dist_now >= self.near_m
            # Only the pairs that move closer now can be an approach: their predicted distances.
            e_i, j_i = np.nonzero((member_first | ego_moves[:, 0]) & far_now & real)
            diff = out.coords[e_i, :, 1 + j_i] - out.coords[e_i, :, 0]  # (K, T_f, 2)
            with np.errstate(invalid="ignore"):
                close = (diff**2).sum(axis=-1) < self.near_m**2  # (K, T_f)
            hit = np.zeros(mem.shape, dtype=bool)
            hit[e_i, j_i] = close.any(axis=1)
            eta = np.full(mem.shape, np.nan)
            eta[e_i, j_i] = (close.argmax(axis=1) + 1) / self.fps
            span = np.full(mem.shape, np.nan)
        else:
            run_member = np.cumprod(member_moves, axis=1).sum(axis=1)  # leading steps
            run_ego = np.cumprod(ego_moves, axis=1).sum(axis=1)
            member_first = run_member >= min(self.fps, self.future)
            hit = (member_first | (run_ego >= min(self.fps, self.future))) & real
            span = np.where(member_first, run_member, run_ego) / self.fps
            eta = np.full(mem.shape, np.nan)
        events = []
        for e, j in zip(*np.nonzero(hit)):
            ego, member = str(out.egos[e]), str(out.members[e, j])
            agent, target = (member, ego) if member_first[e, j] else (ego, member)
            events.append(
                {
                    "ego": ego,
                    "member": member,
                    "agent": agent,
                    "target": target,
                    "relation": "approaches",
                    "distance_m": float(dist_now[e, j]),
                    "eta_s": None if np.isnan(eta[e, j]) else float(eta[e, j]),
                    "for_s": None if np.isnan(span[e, j]) else float(span[e, j]),
                }
            )
        return events

    def __repr__(self) -> str:
        return (
            f"Predictor({self.name}: R = {self.radius:g} m, T_h = {self.history}, "
            f"T_f = {self.future} steps at {self.fps:g} fps, n* = {self.n_members})"
        )


def _sentence(event: dict[str, Any], near_m: float) -> str:
    who = f"{event['agent']} {event['relation']} {event['target']}"
    if event["eta_s"] is not None:
        return f"{who}, reaches < {near_m:g} m in about {event['eta_s']:.1f} s"
    return f"{who} (for the next {event['for_s']:.1f} s; now {event['distance_m']:.1f} m away)"


def _experiment(
    run: Any,
    framework: str | None = None,
    radius: float | None = None,
    horizon_s: float | None = None,
    *,
    key: str | None = None,
) -> tuple[dict, dict, dict]:
    """The experiment record of a run that matches (its first; F^ts first when no framework
    is asked for), the preprocess record and the run's config."""
    record = run.preprocess_record()
    cfg = run.saved_config()
    exps = list(record["experiments"])
    if key is not None:
        found = [e for e in exps if e["experiment"] == key]
    else:
        want = None if framework in (None, "cv", "persist") else get_framework(framework).name
        found = [
            e
            for e in exps
            if (want is None or e["framework"] == want)
            and (radius is None or abs(e["radius_m"] - float(radius)) < 1e-9)
            and (horizon_s is None or abs(e["horizon_s"] - float(horizon_s)) < 1e-9)
        ]
        if framework is None or framework in ("cv", "persist"):
            found.sort(key=lambda e: e["framework"] != "ts")  # stable: F^ts first
    if not found:
        have = ", ".join(e["experiment"] for e in exps)
        raise ValueError(
            f"{run.path} has no experiment for framework={framework!r}, radius={radius!r}, "
            f"horizon_s={horizon_s!r}; it has: {have}"
        )
    return found[0], record, cfg


def _run_objects(run: Any) -> dict[str, tuple[float, float]]:
    """The key objects of a run's first saved scene."""
    for path in sorted(run.scenes_dir.glob("*.npz")):
        return dict(masi_fast.Scene.load(path).objects)
    return {}


def replay_frames(scene: Any, *, start: int = 0, stop: int | None = None) -> Iterable[tuple]:
    """The frames of a recorded scene as a tracker would give them: (timestamp, ids,
    positions, kinds) of the agents present, key objects included."""
    tracks, ids, kinds = scene.tracks, np.asarray(scene.ids), np.asarray(scene.kinds)
    for f in range(start, scene.n_frames if stop is None else stop):
        here = ~np.isnan(tracks[f, :, 0])
        yield float(scene.timestamps[f]), ids[here].tolist(), tracks[f, here], kinds[here].tolist()


def frame_from_json(line: str) -> dict[str, Any]:
    """One frame of ``masi stream``'s input, ``{"t": .., "agents": [{"id", "x", "y"[, "kind"]}],
    "pose"?: [x, y, yaw]}``, as keyword arguments of :meth:`Predictor.update`."""
    try:
        data = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not a JSON object: {exc.msg} at column {exc.colno}") from None
    if not isinstance(data, dict) or "t" not in data or "agents" not in data:
        raise ValueError('a frame is {"t": seconds, "agents": [{"id": .., "x": .., "y": ..}]}')
    agents = data["agents"]
    if not isinstance(agents, list) or not all(isinstance(a, dict) for a in agents):
        raise ValueError('"agents" must be a list of {"id": .., "x": .., "y": ..} objects')
    missing = [k for a in agents for k in ("id", "x", "y") if k not in a]
    if missing:
        raise ValueError(f'every agent needs "id", "x" and "y"; one lacks {missing[0]!r}')
    for a in agents:
        for k in ("x", "y"):
            if isinstance(a[k], bool) or not isinstance(a[k], (int, float)):
                raise TypeError(f'agent {a["id"]!r}: "{k}" must be a number, got {a[k]!r}')
    return {
        "timestamp": data["t"],
        "ids": [a["id"] for a in agents],
        "positions": [[a["x"], a["y"]] for a in agents] if agents else np.zeros((0, 2)),
        "kinds": [a.get("kind", "person") for a in agents],
        "pose": data.get("pose"),
    }


def stream_lines(
    predictor: Predictor, lines: Iterable[str], out: Any, *, strict: bool = False
) -> int:
    """Drive ``predictor`` with JSON lines (:func:`frame_from_json`), writing one JSON line per
    frame to ``out`` (flushed: a pipe sees every frame at once); the number of frames predicted.

    A frame that cannot be used gets ``{"t", "line", "error"}`` and changes nothing; with
    ``strict`` it raises ValueError naming its line instead.
    """
    done = 0
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            result = predictor.update(**frame_from_json(line))
        except (ValueError, TypeError) as exc:
            if strict:
                raise ValueError(f"stdin line {number}: {exc}") from None
            out.write(json.dumps({"t": _t_of(line), "line": number, "error": str(exc)}) + "\n")
            out.flush()
            continue
        out.write(json.dumps(result.record(), allow_nan=False) + "\n")
        out.flush()
        done += 1
    return done


def _t_of(line: str) -> Any:
    """The "t" of a line, when it has a readable one (for its error record)."""
    try:
        t = json.loads(line).get("t")
    except (ValueError, AttributeError):
        return None
    return t if isinstance(t, (int, float)) and math.isfinite(t) else None


__all__ = [
    "FramePrediction",
    "MAX_GAP_S",
    "NEAR_M",
    "PREDICTORS",
    "Predictor",
    "TrackHistory",
    "frame_from_json",
    "replay_frames",
    "stream_lines",
]
