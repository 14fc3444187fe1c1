"""Honest baselines scored exactly like the network (see :func:`masi_model.evaluation.evaluate`).

- :class:`ConstantVelocity`: every series keeps its last observed velocity (the difference of
  its last two observed history positions; 0 when one of them is missing); a series not seen
  at the last history step keeps its last seen position; a series never seen is NaN. Its
  coordinates become C1/C2 labels (``cv,1`` / ``cv,2``) with the rule of every predictor
  (:func:`~masi_model.evaluation.coords_to_labels`: a series missing at the last observed step
  is absent).
  Needs coordinates (a ``ts`` dataset).
- :class:`Persistence`: the last observed QTC state of every pair is repeated over the
  horizon (``persist,1`` / ``persist,2``). On a QTC dataset it repeats ``x[:, -1]``; on a ``ts``
  dataset it first labels the history coordinates (NaN where ``x_mask`` is False).
"""

from __future__ import annotations

import numpy as np
import torch

import masi_fast

from .labels import DEFAULT_OPTIONS, QtcOptions, qtc_from_coords


class ConstantVelocity:
    """Constant-velocity extrapolation of every series from its history coordinates."""

    name = "cv"
    results = ("cv,1", "cv,2")

    def predict_coords(self, x: torch.Tensor, x_mask: torch.Tensor, future: int) -> np.ndarray:
        """(B, T_h, S, 2) history + mask -> (B, T_f, S, 2) float64 prediction (NaN: unseen)."""
        xs = x.detach().cpu().numpy().astype(np.float64)
        return extrapolate(xs, x_mask.detach().cpu().numpy().astype(bool), future)


def extrapolate(xs: np.ndarray, m: np.ndarray, future: int) -> np.ndarray:
    """:meth:`ConstantVelocity.predict_coords` on arrays: history (B, T_h, S, 2) float64 and
    mask (B, T_h, S) -> (B, T_f, S, 2) float64 (NaN: never seen)."""
    xs = np.where(m[..., None], xs, np.nan)
    th = xs.shape[1]
    # last seen position of every series (NaN if never seen)
    seen = m.any(axis=1)
    last_idx = np.where(m, np.arange(th)[None, :, None], -1).max(axis=1)  # (B, S)
    last = np.take_along_axis(xs, np.clip(last_idx, 0, None)[:, None, :, None], axis=1)[:, 0]
    last[~seen] = np.nan
    vel = np.zeros_like(last)
    if th >= 2:
        v = xs[:, -1] - xs[:, -2]
        ok = m[:, -1] & m[:, -2]
        vel[ok] = v[ok]
    steps = np.arange(1, future + 1, dtype=np.float64)[None, :, None, None]
    return last[:, None] + steps * vel[:, None]


class Persistence:
    """Repeat the last observed QTC state of every pair over the horizon."""

    name = "persist"
    results = ("persist,1", "persist,2")

    @staticmethod
    def from_indices(x: torch.Tensor, future: int) -> np.ndarray:
        """(B, T_h, n*) history indices -> (B, T_f, n*) repeated last state."""
        last = x[:, -1].detach().cpu().numpy()
        return np.repeat(last[:, None, :], future, axis=1)

    @staticmethod
    def from_coords(
        x: torch.Tensor,
        x_mask: torch.Tensor,
        future: int,
        variant: str,
        radius: float,
        options: QtcOptions = DEFAULT_OPTIONS,
    ) -> np.ndarray:
        """Label the history coordinates (with the run's QTC ``options``, those of the true
        labels), repeat the last label: (B, T_f, n*)."""
        xs = x.detach().cpu().numpy().astype(np.float64)
        m = x_mask.detach().cpu().numpy().astype(bool)
        xs = np.where(m[..., None], xs, np.nan)
        lab = qtc_from_coords(xs, variant, radius, options)  # (B, T_h - 1, n*)
        if lab.shape[1] == 0:
            import masi_fast

            last = np.full((xs.shape[0], xs.shape[2] - 1), masi_fast.impossible_index(variant))
        else:
            last = lab[:, -1]
        return np.repeat(last[:, None, :], future, axis=1)


def velocity_prior(
    windows: np.ndarray,
    history: int,
    future: int,
    variant: str,
    radius: float,
    options: QtcOptions = DEFAULT_OPTIONS,
) -> np.ndarray:
    """The QTC states (B, T_f, n*) int64 of constant velocity from coordinate windows
    (B, >= history, 1 + n*, 2) (NaN = missing; :meth:`masi_fast.SampleIndex.coord_windows`):
    exactly the ``cv,1`` / ``cv,2`` labels of the same samples -- the coordinates rounded to
    float32 as a ``ts`` batch holds them, extrapolated and labelled by the same rule. What
    the velocity skip of a QTC model starts from (:mod:`masi_model.model.skips`). One Rust
    pass (:func:`masi_fast.velocity_states`; tests compare it with :func:`extrapolate` and
    the labels of :func:`~masi_model.evaluation.scoring.coords_to_labels`). The windows hold
    finite coordinates or NaN, as ``coord_windows`` makes them (inf: ValueError)."""
    if variant not in ("c1", "c2"):
        raise ValueError(f"variant must be 'c1' or 'c2', got {variant!r}")
    if not isinstance(options, QtcOptions):
        raise TypeError(f"options must be a QtcOptions, got {type(options).__name__}")
    labels = masi_fast.velocity_states(
        windows, history, future, variant, radius, **options.as_kwargs()
    )
    return labels.astype(np.int64)


__all__ = ["ConstantVelocity", "Persistence", "extrapolate", "velocity_prior"]
