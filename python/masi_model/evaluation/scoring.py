"""Evaluation of a trained DA-RNN or a baseline on a cluster dataset, with one scoring for all.

:func:`evaluate` returns one dict per result name (``QTC-4``, ``QTC-6``, ``ts,1``, ``ts,2``,
``cv,1``, ``cv,2``, ``persist,1``, ``persist,2``) with the keys

``framework, variant, d_qtc_mean, d_qtc_std, d_qtc_masked_mean, d_qtc_masked_std,
d_qtc_masked_count, accuracy, accuracy_masked, accuracy_per_step, d_qtc_per_step,
d_qtc_masked_per_step, ade_ego, fde_ego, ade_members, fde_members, samples, labels,
history_steps, horizon_steps, history_s, horizon_s (with ``fps``), radius_m,
latency_ms_per_sample, latency_ms_per_batch, batch_size, device``

(ADE/FDE are None for the label-only results). For F^ts and constant velocity the predicted
coordinates become labels through ``qtc_from_coords(concat(anchor, prediction))``, with NaN
for every series missing at the last observed step (fake series, agents that have left): the
rule of the true labels ``y_qtc1`` / ``y_qtc2``, for which such a series is impossible at the
first future step (on the ETH/UCY test sets no such agent came back within 4.8 s). Latency
is the wall time of the prediction itself (the network's forward pass or the baseline's
extrapolation), per batch and per sample.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Subset

from masi_fast.arguments import is_positive_number

from ..frameworks import BY_KEY, RESULT_VARIANT
from ..model import fast
from ..model.darnn import DARNN
from ..model.devices import resolve_device, sync
from ..windows.dataset import dataset_attr, direct_batches
from . import own_frame
from .baselines import ConstantVelocity, Persistence
from .labels import DEFAULT_OPTIONS, QtcOptions, qtc_from_coords
from .metrics import displacement_errors, label_scores
from .states import fake_series_absent, states


def _ds_attr(ds: Dataset, name: str) -> Any:
    return dataset_attr(ds, name, "test_ds")


def coords_to_labels(
    anchor: np.ndarray,
    anchor_mask: np.ndarray,
    pred: np.ndarray,
    x_mask: np.ndarray,
    variant: str,
    radius: float,
    options: QtcOptions = DEFAULT_OPTIONS,
) -> np.ndarray:
    """Labels (B, T_f, n*) of predicted coordinates (B, T_f, 1+n*, 2), the true labels' rule
    (and their QTC ``options``).

    A series with no position at the last observed step (a fake series, or an agent that has
    left the scene or the tracker) is predicted absent over the whole horizon: its labels are
    impossible, whatever coordinates the predictor wrote for it.
    """
    window = _label_window(anchor, anchor_mask, pred, x_mask)
    return qtc_from_coords(window, variant, radius, options)


def _label_window(
    anchor: np.ndarray, anchor_mask: np.ndarray, pred: np.ndarray, x_mask: np.ndarray
) -> np.ndarray:
    """(B, 1 + T_f, 1+n*, 2): the anchor (NaN where missing) then the prediction, NaN for the
    series missing at the last observed step (see :func:`coords_to_labels`); labelled once,
    for both QTC variants."""
    a = np.where(anchor_mask[..., None], anchor.astype(np.float64), np.nan)
    gone = ~anchor_mask.astype(bool) | ~x_mask.any(axis=1)  # (B, 1+n*)
    p = np.where(gone[:, None, :, None], np.nan, pred.astype(np.float64))
    return np.concatenate([a[:, None], p], axis=1)


@dataclass
class BatchPrediction:
    """What one predictor says about one batch (see :func:`predict_batch`).

    Attributes:
        labels: result name ("QTC-4", "ts,1", "cv,2", "persist,1", ...) -> predicted QTC
            indices (B, T_f, n*) int64.
        truth: the same names -> the batch key holding their true labels ("y", "y_qtc1", ...).
        coords: predicted coordinates (B, T_f, 1 + n*, 2) float64 in the batch's frame
            (relative to the ego's last observed position), for F^ts and constant velocity.
        probs: the categorical models' softmax (B, T_f, n*, classes) float32, when asked for.
        state_probs: the categorical models' probability of each predicted state (B, T_f,
            n*) float32.
        seconds: wall time of the prediction itself (forward pass or extrapolation).
    """

    labels: dict[str, np.ndarray]
    truth: dict[str, str]
    coords: np.ndarray | None = None
    probs: np.ndarray | None = None
    state_probs: np.ndarray | None = None
    seconds: float = 0.0


def predict_batch(
    predictor: Any,
    batch: dict[str, torch.Tensor],
    *,
    framework: str,
    radius: float,
    future: int,
    device: torch.device | None = None,
    with_probs: bool = False,
    options: QtcOptions = DEFAULT_OPTIONS,
    engine: str | None = None,
    windows: Any = None,
) -> BatchPrediction:
    """Predict one batch of a ``ClusterDataset`` (the dict of its batched tensors).

    The one place where a model or a baseline turns inputs into predicted labels (and
    coordinates): :func:`evaluate`, :func:`predict` and online prediction all call it, so they
    agree exactly. ``framework`` is the dataset's key ("qtc4", "qtc6", "ts"), ``radius`` and
    ``future`` its R and T_f, ``options`` the QTC options its true labels were made with
    (:meth:`QtcOptions.of` the dataset): predicted coordinates and persistence are labelled
    with the same. ``engine`` picks the network's path (:mod:`masi_model.model.fast`: "auto",
    "rust", "torch"; None = the default). ``windows`` (:class:`own_frame.Windows` of the rows):
    an F^ts model's strangers take their own rows' ego tracks if it has ``own_frame`` (a
    stream's frame; :func:`evaluate` does it over the whole dataset).
    """
    spec = BY_KEY[framework]
    if isinstance(predictor, DARNN):
        dev = device or torch.device("cpu")
        x = batch["x"].to(dev)
        mask = None if spec.categorical else batch["x_mask"].to(dev)
        sync(dev)
        t0 = time.perf_counter()
        if not spec.categorical:
            out = fast.forward(predictor, x, mask, engine)
            sync(dev)
            seconds = time.perf_counter() - t0
            pred = out.float().cpu().numpy()
            if windows is not None and predictor.own_frame:
                inputs = (batch[k].numpy() for k in ("x", "x_mask", "anchor"))
                pred = own_frame.strangers_own_tracks(pred, *inputs, windows)
            return _from_coords("ts", pred, batch, radius, seconds, options)
        # the constant-velocity states matter only to a model that reads them
        prior = batch.get("prior") if predictor.velocity_skip else None
        prior = None if prior is None else prior.to(dev)
        pred, chosen, probs = states(predictor, x, engine, with_probs, prior)
        sync(dev)
        seconds = time.perf_counter() - t0
        given = None if prior is None else batch["prior"].numpy()
        fake_series_absent(batch["x"].numpy(), spec.n_classes - 1, pred, probs, chosen, given)
        return BatchPrediction(
            {spec.name: pred},
            {spec.name: "y"},
            probs=probs,
            state_probs=chosen,
            seconds=seconds,
        )
    if isinstance(predictor, ConstantVelocity):
        t0 = time.perf_counter()
        pred = predictor.predict_coords(batch["x"], batch["x_mask"], future)
        return _from_coords("cv", pred, batch, radius, time.perf_counter() - t0, options)
    t0 = time.perf_counter()  # Persistence
    if spec.categorical:
        name = f"persist,{spec.variant[1]}"
        pred = Persistence.from_indices(batch["x"], future)
        return BatchPrediction({name: pred}, {name: "y"}, seconds=time.perf_counter() - t0)
    labels, truth = {}, {}
    for variant in ("c1", "c2"):
        name = f"persist,{variant[1]}"
        labels[name] = Persistence.from_coords(
            batch["x"], batch["x_mask"], future, variant, radius, options
        )
        truth[name] = f"y_qtc{variant[1]}"
    return BatchPrediction(labels, truth, seconds=time.perf_counter() - t0)


def _from_coords(
    prefix: str,
    pred: np.ndarray,
    batch: dict[str, torch.Tensor],
    radius: float,
    seconds: float,
    options: QtcOptions,
) -> BatchPrediction:
    """Coordinates (F^ts or constant velocity) -> labels with the true labels' rule."""
    labels, truth = {}, {}
    window = _label_window(
        batch["anchor"].numpy(), batch["anchor_mask"].numpy(), pred, batch["x_mask"].numpy()
    )
    for variant in ("c1", "c2"):
        name = f"{prefix},{variant[1]}"
        labels[name] = qtc_from_coords(window, variant, radius, options)
        truth[name] = f"y_qtc{variant[1]}"
    return BatchPrediction(
        labels, truth, coords=np.asarray(pred, dtype=np.float64), seconds=seconds
    )


class _Collector:
    def __init__(self) -> None:
        self.labels: dict[str, tuple[list, list]] = {}
        self.coords: tuple[list, list, list] = ([], [], [])
        self.inputs: list[dict[str, torch.Tensor]] = []  # what coordinates are labelled with
        self.time_s = 0.0
        self.batches = 0
        self.samples = 0

    def add(self, batch: dict[str, torch.Tensor], pred: BatchPrediction) -> None:
        self.batches += 1
        self.samples += int(batch["x"].shape[0])
        self.time_s += pred.seconds
        for name, labels in pred.labels.items():
            t, p = self.labels.setdefault(name, ([], []))
            t.append(np.asarray(batch[pred.truth[name]], dtype=np.int64))
            p.append(np.asarray(labels, dtype=np.int64))
        if pred.coords is not None:
            self.coords[0].append(pred.coords)
            self.coords[1].append(batch["y"].numpy())
            # scored where the truth is real, for the members seen in the history (the ones
            # a predictor can extrapolate: constant velocity has no position for the others)
            seen = batch["x_mask"].numpy().any(axis=1)[:, None, :]
            self.coords[2].append(batch["y_mask"].numpy() & seen)
            self.inputs.append({k: batch[k] for k in ("x", "x_mask", "anchor", "anchor_mask")})


def _run(
    predictor: Any,
    loader: Any,
    key: str,
    radius: float,
    future: int,
    device: torch.device,
    progress: bool,
    options: QtcOptions,
) -> _Collector:
    col = _Collector()
    it = loader
    if progress:
        try:
            from tqdm.auto import tqdm

            it = tqdm(loader, desc="evaluate", leave=False, total=len(loader))
        except ImportError:  # pragma: no cover
            pass
    for batch in it:
        pred = predict_batch(
            predictor,
            batch,
            framework=key,
            radius=radius,
            future=future,
            device=device,
            options=options,
        )
        col.add(batch, pred)
    return col


def _collect(
    model_or_baseline: Any,
    test_ds: Dataset,
    batch_size: int,
    device: str | torch.device,
    num_workers: int,
    progress: bool,
) -> tuple[_Collector, str, int, int, float, torch.device]:
    """Checks, then run the predictor over ``test_ds``; (collector, key, T_h, T_f, R, device)."""
    key = _ds_attr(test_ds, "framework")
    future = int(_ds_attr(test_ds, "future"))
    history = int(_ds_attr(test_ds, "history"))
    radius = float(_ds_attr(test_ds, "radius"))
    if not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if len(test_ds) == 0:
        raise ValueError("test_ds is empty: nothing to evaluate")
    dev = torch.device("cpu")
    if isinstance(model_or_baseline, DARNN):
        m = model_or_baseline
        n_classes = _ds_attr(test_ds, "n_classes")
        if m.n_classes != n_classes or m.n_series != int(_ds_attr(test_ds, "n_series")):
            raise ValueError(
                f"the model (n_series={m.n_series}, n_classes={m.n_classes}) does not fit the "
                f"{key!r} dataset (n_series={_ds_attr(test_ds, 'n_series')}, "
                f"n_classes={n_classes})"
            )
        if m.future != future or m.history != history:
            raise ValueError(
                f"the model predicts T_f={m.future} from T_h={m.history} steps, the dataset has "
                f"T_f={future}, T_h={history}"
            )
        dev = resolve_device(device)
        was_training = m.training
        m.to(dev).eval()
    elif isinstance(model_or_baseline, ConstantVelocity):
        if key != "ts":
            raise ValueError("ConstantVelocity needs coordinates: evaluate it on a 'ts' dataset")
    elif not isinstance(model_or_baseline, Persistence):
        raise TypeError(
            "model_or_baseline must be a DARNN, ConstantVelocity or Persistence, got "
            f"{type(model_or_baseline).__name__}"
        )
    loader: Any = direct_batches(test_ds, batch_size) if num_workers == 0 else None
    if loader is None:
        loader = DataLoader(test_ds, batch_size=batch_size, shuffle=False, num_workers=num_workers)
    options = QtcOptions.of(test_ds)
    col = _run(model_or_baseline, loader, key, radius, future, dev, progress, options)
    if isinstance(model_or_baseline, DARNN) and model_or_baseline.own_frame:
        own_frame.relabel_collected(col, test_ds, model_or_baseline, dev, radius, options)
    if isinstance(model_or_baseline, DARNN) and was_training:
        model_or_baseline.train()
    return col, key, history, future, radius, dev


def evaluate(
    model_or_baseline: DARNN | ConstantVelocity | Persistence,
    test_ds: Dataset,
    *,
    batch_size: int = 64,
    device: str | torch.device = "auto",
    num_workers: int = 0,
    progress: bool = False,
    fps: float | None = None,
) -> list[dict[str, Any]]:
    """Score a trained :class:`DARNN` or a baseline on ``test_ds``; one dict per result name.

    Args:
        model_or_baseline: a DARNN trained on ``test_ds``'s framework (moved to ``device``), or
            :class:`ConstantVelocity` (needs a ``ts`` dataset) or :class:`Persistence`.
        test_ds: a ``ClusterDataset`` (or a ``torch.utils.data.Subset`` of one).
        batch_size: evaluation batch size (latency per batch is measured at this size).
        device: "auto" (CUDA when present), "cpu", "cuda", ... (the network only).
        num_workers: DataLoader workers (0: a ClusterDataset-like ``test_ds`` makes each
            batch whole itself, no DataLoader).
        progress: show a tqdm bar.
        fps: frame rate of the scene; when given, entries also hold ``horizon_s`` and
            ``history_s`` (steps / fps), otherwise those are None.
    """
    if fps is not None and not is_positive_number(fps, finite=False):
        raise ValueError(f"fps must be None or a number > 0, got {fps!r}")
    col, key, history, future, radius, dev = _collect(
        model_or_baseline, test_ds, batch_size, device, num_workers, progress
    )
    coord_scores: dict[str, Any] = {
        "ade_ego": None,
        "fde_ego": None,
        "ade_members": None,
        "fde_members": None,
    }
    if col.coords[0]:
        coord_scores = displacement_errors(*(np.concatenate(c) for c in col.coords))
    results = []
    for name, (t, p) in col.labels.items():
        variant = RESULT_VARIANT[name]
        entry: dict[str, Any] = {"framework": name, "variant": variant}
        entry.update(label_scores(np.concatenate(t), np.concatenate(p), variant))
        entry.update(coord_scores)
        entry.update(
            {
                "samples": col.samples,
                "history_steps": history,
                "horizon_steps": future,
                "history_s": history / fps if fps else None,
                "horizon_s": future / fps if fps else None,
                "radius_m": radius,
                "latency_ms_per_sample": 1e3 * col.time_s / max(col.samples, 1),
                "latency_ms_per_batch": 1e3 * col.time_s / max(col.batches, 1),
                "batch_size": batch_size,
                "device": str(dev),
            }
        )
        results.append(entry)
    return results


def predict(
    model_or_baseline: DARNN | ConstantVelocity | Persistence,
    ds: Dataset,
    *,
    rows: Any = None,
    batch_size: int = 64,
    device: str | torch.device = "auto",
) -> dict[str, Any]:
    """Predictions beside the truth, for plots (true vs predicted tracks, per-step labels).

    Args:
        model_or_baseline, ds, batch_size, device: as :func:`evaluate`.
        rows: sample indices of ``ds`` to predict (None = all).

    Returns:
        {"labels": {result name: (true (S, T_f, n*), predicted (S, T_f, n*)) int64},
        "pred_coords", "true_coords": (S, T_f, 1+n*, 2) float64 relative to the ego's last
        observed position (only for F^ts and constant velocity, else None), "coord_mask":
        (S, T_f, 1+n*) bool (true position real, series seen in the history), "rows"}.
    """
    idx = np.arange(len(ds)) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= len(ds)):
        raise ValueError(f"rows must be sample indices in 0..{len(ds) - 1}")
    col, *_ = _collect(model_or_baseline, Subset(ds, idx.tolist()), batch_size, device, 0, False)
    coords = [np.concatenate(c) for c in col.coords] if col.coords[0] else [None] * 3
    return {
        "labels": {k: (np.concatenate(t), np.concatenate(p)) for k, (t, p) in col.labels.items()},
        "pred_coords": coords[0],
        "true_coords": None if coords[1] is None else coords[1].astype(np.float64),
        "coord_mask": coords[2],
        "rows": idx,
    }


def compare_to_baselines(
    results: list[dict[str, Any]], key: str = "d_qtc_mean"
) -> dict[str, dict[str, Any]]:
    """For every model result, its margin against each baseline of the same QTC variant.

    Args:
        results: entries of :func:`evaluate` (models and baselines together) on one test set;
            pass each test set separately (the QTC and ts datasets of a scene can hold
            different samples, and a later entry of the same name replaces an earlier one).
        key: the score to compare (lower is better), e.g. "d_qtc_mean", "d_qtc_masked_mean".

    Returns:
        {model result name: {"margins": {baseline name: model - baseline}, "beats_all": bool}}
        (a negative margin means the model is better); baselines missing from ``results`` are
        left out; ``beats_all`` is False when no baseline is there to beat.
    """
    by_name = {r["framework"]: r for r in results}
    out: dict[str, dict[str, Any]] = {}
    for name, row in by_name.items():
        if name.startswith(("cv,", "persist,")) or row.get(key) is None:
            continue
        margins = {
            b: row[key] - by_name[b][key]
            for b in (f"cv,{row['variant'][1]}", f"persist,{row['variant'][1]}")
            if b in by_name and by_name[b].get(key) is not None
        }
        out[name] = {"margins": margins, "beats_all": bool(margins) and max(margins.values()) < 0}
    return out


__all__ = [
    "BatchPrediction",
    "compare_to_baselines",
    "coords_to_labels",
    "evaluate",
    "predict",
    "predict_batch",
]
