"""Report figures (matplotlib, PNG, written atomically). Needs the ``plot`` extra."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write

_SIGN = {-1: "-", 0: "0", 1: "+"}


def _plt() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("plots need matplotlib: pip install 'masi[plot]'") from exc
    return plt


def _save(fig: Any, path: Path) -> Path:
    plt = _plt()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110), binary=True)
    plt.close(fig)
    return path


def training_curves(histories: dict[str, list[dict[str, Any]]], path: Path) -> Path:
    """Training and validation loss per epoch, one panel per trained model."""
    plt = _plt()
    names = sorted(histories)
    cols = min(3, max(1, len(names)))
    rows = max(1, -(-len(names) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        hist = histories[name]
        epochs = [h.get("epoch", i + 1) for i, h in enumerate(hist)]
        for key, style in (("train_loss", "-o"), ("val_loss", "--s")):
            vals = [h.get(key) for h in hist]
            if any(v is not None for v in vals):
                ax.plot(epochs, [np.nan if v is None else v for v in vals], style, label=key, ms=3)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("epoch")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.tight_layout()
    return _save(fig, path)


def dqtc_per_step(results: Sequence[dict[str, Any]], fps: float, path: Path) -> Path:
    """d_QTC mean against the prediction step, a line per result, a panel per (R, T_f)."""
    plt = _plt()
    keys = sorted({(e["radius_m"], e["horizon_s"], e.get("test_on", "split")) for e in results})
    fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 3.4), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        for e in results:
            if (e["radius_m"], e["horizon_s"], e.get("test_on", "split")) != key:
                continue
            steps = e.get("d_qtc_per_step")
            if not steps:
                continue
            t = (np.arange(len(steps)) + 1) / fps
            ax.plot(t, [np.nan if v is None else v for v in steps], label=e["framework"], lw=1.2)
        ax.set_title(f"R = {key[0]:g} m, T_f = {key[1]:g} s ({key[2]})", fontsize=9)
        ax.set_xlabel("prediction time (s)")
        ax.set_ylabel("mean d_QTC")
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def scene_snapshot(
    tracks: np.ndarray,
    kinds: Sequence[str],
    step: int,
    radius: float,
    egos: Sequence[int],
    labels: dict[tuple[int, int], np.ndarray],
    path: Path,
    *,
    objects: dict[str, tuple[float, float]] | None = None,
    title: str = "",
) -> Path:
    """Agents at one step, a circle of radius R around each ego, QTC_C1 labels on the links.

    ``labels`` maps (ego, member) to the member's C1 symbols at ``step``.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    pos = tracks[step]
    kinds = np.asarray(kinds)
    for kind, marker, color in (
        ("person", "o", "tab:blue"),
        ("robot", "s", "tab:red"),
        ("object", "^", "tab:green"),
    ):
        sel = (kinds == kind) & ~np.isnan(pos[:, 0])
        if sel.any():
            ax.scatter(pos[sel, 0], pos[sel, 1], marker=marker, c=color, s=28, label=kind, zorder=3)
    # Short trails show where people come from.
    lo = max(0, step - 15)
    for j in range(tracks.shape[1]):
        trail = tracks[lo : step + 1, j]
        ax.plot(trail[:, 0], trail[:, 1], "-", color="0.7", lw=0.8, zorder=1)
    for name, (ox, oy) in (objects or {}).items():
        ax.annotate(
            name,
            (ox, oy),
            xytext=(3, -9),
            textcoords="offset points",
            fontsize=6,
            color="tab:green",
        )
    for ego in egos:
        ax.add_patch(plt.Circle(pos[ego], radius, fill=False, ls="--", color="tab:orange", lw=1.2))
    for (ego, member), sym in labels.items():
        a, b = pos[ego], pos[member]
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:orange", lw=0.8, zorder=2)
        text = "(" + "".join(_SIGN.get(int(q), "x") for q in sym) + ")"
        ax.annotate(text, (a + b) / 2, fontsize=7, color="black", ha="center")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        title or f"step {step}: clusters (R = {radius:g} m) and QTC_C1 relations", fontsize=9
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return _save(fig, path)


def predicted_tracks(
    history: np.ndarray,
    truth: np.ndarray,
    predictions: dict[str, np.ndarray],
    path: Path,
    *,
    title: str = "",
) -> Path:
    """True vs predicted future of a few samples. Arrays (S, T, series, 2), NaN where absent."""
    plt = _plt()
    n = history.shape[0]
    fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 4.0), squeeze=False)
    styles = {"ts": ("tab:red", "-"), "cv": ("tab:purple", ":")}
    for s, ax in enumerate(axes.flat):
        for j in range(history.shape[2]):
            h, t = history[s, :, j], truth[s, :, j]
            if np.isnan(h).all() and np.isnan(t).all():
                continue
            ax.plot(h[:, 0], h[:, 1], "-", color="0.4", lw=1.2)
            ax.plot(t[:, 0], t[:, 1], "-", color="tab:green", lw=1.2)
            for name, pred in predictions.items():
                color, ls = styles.get(name, ("tab:blue", "--"))
                ax.plot(pred[s, :, j, 0], pred[s, :, j, 1], ls=ls, color=color, lw=1.0)
        ax.plot([], [], "-", color="0.4", label="history")
        ax.plot([], [], "-", color="tab:green", label="true future")
        for name in predictions:
            color, ls = styles.get(name, ("tab:blue", "--"))
            ax.plot([], [], ls=ls, color=color, label=name)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"sample {s}", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(title or "F^ts and constant velocity: true vs predicted tracks", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
