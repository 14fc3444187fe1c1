"""Online prediction: frame after frame of tracker output in, predicted QTC relations out.

A robot's tracker gives, at irregular times, the ids and positions of the agents it sees. The
:class:`Predictor` keeps the short history each agent needs (:class:`TrackHistory`, resampled
to the model's frame rate), builds the radial clusters of the current step with the rule of
:func:`masi_fast.build_samples` (``membership="history"``: nothing after the current step is
used; :func:`masi_fast.frame_samples`), turns them into the very batch a ``ClusterDataset``
gives for that window, and predicts it with :func:`masi_model.evaluation.predict_batch`, the one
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

from .. import require_torch

require_torch()

from ..frameworks import PREDICTORS  # noqa: E402
from .frames import frame_from_json, replay_frames, stream_lines  # noqa: E402
from .history import MAX_GAP_S, TrackHistory  # noqa: E402
from .inputs import KINDS as KINDS  # noqa: E402  (kinds of agents a frame may name)
from .prediction import NEAR_M, FramePrediction  # noqa: E402
from .predictor import Predictor  # noqa: E402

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
