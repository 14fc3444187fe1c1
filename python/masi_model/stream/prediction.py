"""What the online predictor says after one frame, and its JSON record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Distance (metres) below which a predicted approach is reported (the paper's R1).
NEAR_M = 1.2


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
        probs: (E, T_f, n*, classes) float32 softmax of F^QTC-4 / F^QTC-6 when the predictor
            was made with ``full_probs=True``, else None.
        state_probs: (E, T_f, n*) float32 probability of each predicted state (F^QTC-4 /
            F^QTC-6), else None.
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
    state_probs: np.ndarray | None = None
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
            if self.state_probs is not None:
                item["prob"] = r(self.state_probs[e][:, real])
            egos.append(item)

        def finite(x: float, nd: int | None = None) -> float | None:
            # before any frame both times are NaN, which is not JSON: null
            return None if not np.isfinite(x) else (x if nd is None else round(x, nd))

        return {
            "t": finite(self.timestamp),
            "step": self.step,
            "time": finite(self.time, 6),
            "egos": egos,
            "summary": self.summary,
            "latency_ms": round(1e3 * self.seconds, 3),
        }


__all__ = ["NEAR_M", "FramePrediction"]
