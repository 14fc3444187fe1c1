"""The online predictor: tracker frames in, QTC relations out (rules: :mod:`masi_model.stream`)."""

from __future__ import annotations

import math
import numbers
import time
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import masi_fast
from masi_fast.arguments import non_negative, positive, whole_number

from ..config import RunConfig
from ..evaluation.baselines import ConstantVelocity, Persistence
from ..evaluation.labels import DEFAULT_OPTIONS
from ..evaluation.own_frame import Windows
from ..evaluation.scoring import predict_batch
from ..frameworks import get_framework, predictor_name
from .events import approach_events, sentence
from .history import MAX_GAP_S, TrackHistory
from .inputs import check_ids, check_kinds, check_pose, check_positions, check_timestamp
from .prediction import NEAR_M, FramePrediction
from .runs import check_asked, checkpoint_in_run, find_experiment, run_fps, run_objects


class Predictor:
    """Online prediction of QTC relations from tracker frames (see the module docs).

    Args:
        model: a trained :class:`masi_model.model.darnn.DARNN`, :class:`ConstantVelocity` or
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
        config: the run's config (dataset settings, QTC options); device: the network's (torch).
        engine: the network's path (:mod:`masi_model.model.fast`): "auto" (the Rust kernel
            on the CPU, the default), "rust" or "torch"; None = the process default.
        full_probs: also give F^QTC-4 / F^QTC-6's whole distribution over the dictionary in
            :attr:`FramePrediction.probs` (E x T_f x n* x 730 floats per frame for F^QTC-6,
            most of its cost); the probability of each predicted state is always there
            (:attr:`FramePrediction.state_probs`).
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
        config: RunConfig | None = None,
        device: str | torch.device = "cpu",
        engine: str | None = None,
        full_probs: bool = False,
    ) -> None:
        from ..model.darnn import DARNN
        from ..model.devices import resolve_device
        from ..model.fast import check_engine

        self.framework = framework = predictor_name(framework)  # "qtc4" is "QTC-4"
        self.key = "ts" if framework in ("ts", "cv", "persist") else get_framework(framework).key
        want = {"cv": ConstantVelocity, "persist": Persistence}.get(framework, DARNN)
        if not isinstance(model, want):
            raise TypeError(f"a {framework!r} predictor needs a {want.__name__}, got {model!r}")
        self.radius = positive(radius, "radius", "metres")
        size = whole_number  # checked before any frame is kept (not at the first update)
        self.history, self.future = size(history, "history"), size(future, "future")
        self.n_members = size(n_members, "n_members")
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
        self.engine = None if engine is None else check_engine(engine)
        self.full_probs = bool(full_probs)
        self.fps = positive(fps, "fps", "frames per second")
        self.near_m = non_negative(near_m, "near_m")
        self.robot_id = robot_id
        self.config = config  # the frames' labels are made as the run's were:
        self.qtc_options = DEFAULT_OPTIONS if config is None else config.samples.qtc_options()
        if isinstance(egos, (str, numbers.Integral)):
            egos = [egos]
        self.egos = None if egos is None else set(check_ids(list(egos)))
        self.tracks = TrackHistory(self.fps, self.history + 1, max_gap_s=max_gap_s)
        self.objects = {str(k): np.asarray(v, dtype=np.float64) for k, v in (objects or {}).items()}
        for name, xy in self.objects.items():
            if xy.shape != (2,) or not np.isfinite(xy).all():
                raise ValueError(f"objects[{name!r}] must be a finite (x, y), got {xy!r}")
        self.name = framework

    # -- construction -----------------------------------------------------------------------
    @property
    def max_gap_s(self) -> float:
        """The longest gap between two observations of an agent that is interpolated (s)."""
        return self.tracks.max_gap_s

    @max_gap_s.setter
    def max_gap_s(self, value: float) -> None:
        self.tracks.max_gap_s = value  # checked there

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
            source: a run directory (``masi demo`` / ``masi run`` output), a shipped set
                ``"pretrained:<name>"`` (:mod:`masi_model.pretrained`), or a checkpoint
                (``train/<experiment>/checkpoints/best.pt``: inside a run directory its
                experiment is read from there; elsewhere ``radius`` and ``fps`` are needed).
            framework: "ts", "QTC-4", "QTC-6", "cv" (constant velocity: no model at all, the
                window settings of the run's F^ts experiment) or "persist"; default: F^ts when
                the run trained it, else its first experiment.
            radius, horizon_s: choose the experiment (default: the run's first match).
            fps: the frame rate of a bare checkpoint; for a run its own (another value is
                warned about: it re-times the models' steps).
            objects: key objects; default: those of the run's scenes (the café's).
            options: the other arguments of :class:`Predictor` (egos, max_gap_s, device, ...).
        """
        from ..pretrained import resolve
        from ..rundir import RunDir
        from ..training.checkpoints import load_model

        framework = None if framework is None else predictor_name(framework)
        path = resolve(source)
        if path.is_file():
            found = checkpoint_in_run(path, framework, radius, horizon_s)
            if found is None:
                asked = (framework, horizon_s)
                return cls._from_checkpoint(path, radius, fps, objects, asked, **options)
            run, exp, record, cfg = found
            model = load_model(path, options.get("device", "cpu"))
            return cls._from_run(model, exp, record, cfg, run, objects, fps=fps, **options)
        if not (path / "preprocess.json").is_file():
            raise FileNotFoundError(
                f"{path} is neither a checkpoint nor a run directory (no preprocess.json): "
                "train one with 'masi demo' or 'masi run'"
            )
        run = RunDir(path)
        exp, record, cfg = find_experiment(run, framework, radius, horizon_s)
        want = framework or exp["framework"]
        if want == "cv":
            model: Any = ConstantVelocity()
        elif want == "persist":
            model = Persistence()
        else:
            model = run.load_model(cfg, exp["experiment"], options.get("device", "cpu"))
        return cls._from_run(
            model, exp, record, cfg, run, objects, framework=want, fps=fps, **options
        )

    @classmethod
    def _from_run(
        cls,
        model: Any,
        exp: dict,
        record: dict,
        cfg: RunConfig,
        run: Any,
        objects: dict | None,
        *,
        framework: str | None = None,
        fps: float | None = None,
        **options: Any,
    ) -> Predictor:
        if cfg.samples.membership != "history":
            warnings.warn(
                f"{run.path} was trained with samples.membership = "
                f"{cfg.samples.membership!r}; online clusters can only use the history "
                "(membership = 'history'), so the model sees other clusters than in training",
                stacklevel=3,
            )
        if objects is None:
            objects = run_objects(run)
        p = cls(
            model,
            framework=framework or exp["framework"],
            radius=float(exp["radius_m"]),
            history=int(exp["history"]),
            future=int(exp["future"]),
            n_members=int(exp["n_members"]),
            fps=run_fps(fps, record, run.path),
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
        asked: tuple = (None, None),  # the framework and T_f asked for: the model's or None
        **options: Any,
    ) -> Predictor:
        from ..training.checkpoints import load_model

        if radius is None or fps is None:
            raise ValueError(
                f"{path} is not inside a run directory: give radius= and fps= (the cluster "
                "radius and frame rate the model was trained with)"
            )
        model = load_model(path, options.get("device", "cpu"))
        fw = {None: "ts", 82: "QTC-4", 730: "QTC-6"}.get(model.n_classes)
        if fw is None:
            raise ValueError(f"{path}: a model with {model.n_classes} classes is no framework")
        check_asked(path, (fw, radius, model.future / float(fps)), asked[0], None, asked[1])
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
        """Constant velocity, no model (the paper's F^ts window: T_h 5, T_f 3.2 s, n* 16)."""
        fps = positive(fps, "fps", "frames per second")  # before the product with it
        future = max(1, math.floor(positive(horizon_s, "horizon_s", "s") * fps + 0.5))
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
        t = check_timestamp(timestamp)
        names = check_ids(ids)
        xy = check_positions(positions, len(names))
        kind = check_kinds(kinds, len(names), names, self.objects)
        robot_pose = check_pose(pose)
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
        batch = ds.get_batch(np.arange(n), future=False)
        zero = np.zeros(n, dtype=np.int64)  # one scene, one step: F^ts's strangers' own tracks
        win = Windows(zero, np.asarray(samples.ego), zero, np.asarray(samples.members))
        pred = predict_batch(
            self.model,
            batch,
            framework=self.key,
            radius=self.radius,
            future=self.future,
            device=self.device,
            with_probs=self.full_probs,
            options=self.qtc_options,
            engine=self.engine,
            windows=win,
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
            state_probs=pred.state_probs,
            coords=coords,
            inputs=batch,
            model_seconds=pred.seconds,
        )
        out.events = approach_events(
            out, tracks, samples, static, near_m=self.near_m, fps=self.fps, future=self.future
        )
        out.summary = [sentence(e, self.near_m) for e in out.events]
        return out

    def _dataset(self, tracks: np.ndarray, samples: masi_fast.Samples) -> Any:
        from ..windows.build import cluster_dataset

        prior = bool(getattr(self.model, "velocity_skip", False))
        return cluster_dataset(
            self.key,
            tracks,
            samples,
            options=self.qtc_options,
            velocity_prior=prior,
            prior_future=self.future,
        )

    def __repr__(self) -> str:
        return (
            f"Predictor({self.name}: R = {self.radius:g} m, T_h = {self.history}, "
            f"T_f = {self.future} steps at {self.fps:g} fps, n* = {self.n_members})"
        )


__all__ = ["Predictor"]
