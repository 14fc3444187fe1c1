"""Coordinate inputs and outputs of the DA-RNN for F^ts: features, the ego's heading frame and
the residual output rules.

Conventions (those of :class:`~masi_model.windows.dataset.ClusterDataset`): coordinates
(B, T, S, 2) are relative to the ego's last observed position, slot 0 is the ego, ``mask``
(B, T, S) is True where a point is real (missing points hold a fill value).

- Features per series and step: ``"position"`` (x, y: the paper's input) or ``"motion"``
  (x, y, vx, vy, present; missing points and velocities across a gap are 0).
- Heading frame: every sample is rotated so that the ego's last velocity points along +x (no
  rotation when the ego did not move at the last step); predictions are rotated back.
- Residual rules, each applied step by step from the last observation:
  ``"none"`` (the output is the position), ``"position"`` (the output is the displacement
  from the previous position: zero = standing still) and ``"velocity"`` (the output (a, b)
  scales and turns the series' last velocity v: step = (1 + a) v + b v_perp: zero = constant
  velocity, exactly :class:`~masi_model.evaluation.baselines.ConstantVelocity`; a series that
  stood still at its last step stays still).
"""

from __future__ import annotations

import torch

FEATURES = {"position": 2, "motion": 5}
RESIDUALS = ("none", "position", "velocity")


def heading(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Angle (B,) of the ego's last velocity (slot 0, last two steps); 0 where it is unknown
    or zero."""
    if x.shape[1] < 2:
        return x.new_zeros(x.shape[0])
    v = x[:, -1, 0] - x[:, -2, 0]
    ok = mask[:, -1, 0] & mask[:, -2, 0] & (v.abs().sum(dim=-1) > 0)
    angle = torch.atan2(v[:, 1], v[:, 0])
    return torch.where(ok, angle, torch.zeros_like(angle))


def rotate(points: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """``points`` (B, ..., 2) rotated counter-clockwise by ``angle`` (B,)."""
    shape = (-1,) + (1,) * (points.dim() - 2)
    c, s = torch.cos(angle).view(shape), torch.sin(angle).view(shape)
    px, py = points[..., 0], points[..., 1]
    return torch.stack([c * px - s * py, s * px + c * py], dim=-1)


def last_state(x: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(last seen position, last velocity), each (B, S, 2): the constant-velocity rule (the
    velocity is 0 unless the last two steps are both real; a series never seen is at 0)."""
    steps = torch.arange(x.shape[1], device=x.device).view(1, -1, 1)
    last = torch.where(mask, steps, torch.full_like(steps, -1)).amax(dim=1)  # (B, S)
    idx = last.clamp_min(0)[:, None, :, None].expand(-1, 1, -1, 2)
    pos = torch.gather(x, 1, idx).squeeze(1) * (last >= 0).unsqueeze(-1).to(x.dtype)
    vel = x.new_zeros(pos.shape)
    if x.shape[1] >= 2:
        both = (mask[:, -1] & mask[:, -2]).unsqueeze(-1).to(x.dtype)
        vel = (x[:, -1] - x[:, -2]) * both
    return pos, vel


def features(x: torch.Tensor, mask: torch.Tensor, kind: str) -> torch.Tensor:
    """Per-step input features (B, T, S, F) of coordinates ``x`` (B, T, S, 2)."""
    if kind == "position":
        return x
    m = mask.unsqueeze(-1).to(x.dtype)
    pos = x * m
    both = m[:, 1:] * m[:, :-1]
    vel = torch.cat([torch.zeros_like(pos[:, :1]), (x[:, 1:] - x[:, :-1]) * both], dim=1)
    return torch.cat([pos, vel, m], dim=-1)


def feedback(new: torch.Tensor, prev: torch.Tensor, kind: str) -> torch.Tensor:
    """Decoder input features (B, S, F) of a predicted (or true) step ``new`` after ``prev``."""
    if kind == "position":
        return new
    return torch.cat([new, new - prev, torch.ones_like(new[..., :1])], dim=-1)


def step(
    rule: str, out: torch.Tensor, prev: torch.Tensor, last_velocity: torch.Tensor
) -> torch.Tensor:
    """The next position (B, S, 2) from the output layer ``out`` (B, S, 2) by ``rule``."""
    return Stepper(rule, last_velocity)(out, prev)


class Stepper:
    """:func:`step` for one sequence of decoder steps, with what stays the same over the steps
    (the last velocity and its perpendicular) computed once."""

    def __init__(self, rule: str, last_velocity: torch.Tensor) -> None:
        self.rule = rule
        if rule == "velocity":
            v = last_velocity
            self.v, self.perp = v, torch.stack([-v[..., 1], v[..., 0]], dim=-1)

    def __call__(self, out: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        if self.rule == "none":
            return out
        if self.rule == "position":
            return prev + out
        return prev + self.v * (1.0 + out[..., :1]) + self.perp * out[..., 1:2]


__all__ = [
    "FEATURES",
    "RESIDUALS",
    "features",
    "feedback",
    "heading",
    "last_state",
    "rotate",
    "step",
]
