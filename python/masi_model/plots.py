"""Report figures (matplotlib, PNG, written atomically). Needs the ``plot`` extra."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from masi_fast.atomic import atomic_write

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
    if not histories:
        raise ValueError("histories is empty: no training curve to plot")
    plt = _plt()
    from matplotlib.ticker import MaxNLocator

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
        ax.set_ylabel("loss", fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # epochs are whole
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.tight_layout()
    return _save(fig, path)


def dqtc_per_step(results: Sequence[dict[str, Any]], fps: float, path: Path) -> Path:
    """d_QTC mean against the prediction step, a line per result, a panel per (R, T_f); one
    legend for all panels, under them (inside a panel it would hide curves)."""
    keys = sorted({(e["radius_m"], e["horizon_s"], e.get("test_on", "split")) for e in results})
    if not keys:
        raise ValueError("results is empty: no d_QTC curve to plot")
    plt = _plt()
    fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 3.6), squeeze=False)
    names: list[str] = []
    lines: dict[str, Any] = {}
    for ax, key in zip(axes.flat, keys):
        for e in results:
            if (e["radius_m"], e["horizon_s"], e.get("test_on", "split")) != key:
                continue
            steps = e.get("d_qtc_per_step")
            if not steps:
                continue
            name = e["framework"]
            if name not in names:
                names.append(name)
            t = (np.arange(len(steps)) + 1) / fps
            color = f"C{names.index(name) % 10}"
            style = ":" if name.startswith(("cv,", "persist,")) else "-"
            (line,) = ax.plot(
                t, [np.nan if v is None else v for v in steps], style, color=color, lw=1.3
            )
            lines.setdefault(name, line)
        ax.set_title(f"R = {key[0]:g} m, T_f = {key[1]:g} s ({key[2]})", fontsize=9)
        ax.set_xlabel("prediction time (s)")
        ax.set_ylabel("mean d_QTC")
        ax.grid(True, color="0.92", lw=0.6)
    if names:
        fig.legend(
            [lines[n] for n in names],
            names,
            loc="lower center",
            ncol=min(8, len(names)),
            fontsize=8,
            frameon=False,
            title="dotted: baselines",
            title_fontsize=7,
        )
    fig.tight_layout(rect=(0, 0.11, 1, 1))
    return _save(fig, path)


def _frame(
    pos: np.ndarray, egos: Sequence[int], members: Sequence[int], radius: float
) -> tuple[float, float, float, float]:
    """The area of the clusters: the egos' circles and their members, a margin of max(1 m,
    R / 2) around them and at least 6 m x 4 m (centred)."""
    pts = [pos[e] + d for e in egos for d in ((-radius, -radius), (radius, radius))]
    pts += [pos[m] for m in members if not np.isnan(pos[m, 0])]
    if not pts:
        pts = list(pos[~np.isnan(pos[:, 0])]) or [np.zeros(2)]
    arr = np.asarray(pts, dtype=float)
    margin = max(1.0, radius / 2)
    lo, hi = arr.min(axis=0) - margin, arr.max(axis=0) + margin
    mid, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, (3.0, 2.0))
    return (mid[0] - half[0], mid[0] + half[0], mid[1] - half[1], mid[1] + half[1])


def _spread(points: list[np.ndarray], candidates: list[list[np.ndarray]], gap: float) -> list:
    """For each label the first of its candidate positions at least ``gap`` from the labels
    placed before it (or the one farthest from them)."""
    placed: list[np.ndarray] = []
    for cands in candidates:
        best, best_d = cands[0], -1.0
        for c in cands:
            d = min((float(np.hypot(*(c - q))) for q in placed + points), default=np.inf)
            if d >= gap:
                best = c
                break
            if d > best_d:
                best, best_d = c, d
        placed.append(best)
    return placed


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
    ids: Sequence[str] | None = None,
    title: str = "",
) -> Path:
    """Agents at one step, a circle of radius R around each ego and its QTC_C1 relations.

    ``labels`` maps (ego, member) to the member's C1 symbols at ``step``. The view is the
    area of the clusters (a far-away agent does not shrink them; how many agents lie outside
    is said in the title); each relation is numbered on its link and spelled out in the table
    beside the map, so that labels never pile up.
    """
    plt = _plt()
    pos = tracks[step]
    kinds = np.asarray(kinds)
    names = [str(i) for i in (ids if ids is not None else range(tracks.shape[1]))]
    pairs = sorted(labels, key=lambda p: (list(egos).index(p[0]) if p[0] in egos else 0, p[1]))
    x0, x1, y0, y1 = _frame(pos, egos, [m for _, m in pairs], radius)
    map_w = 6.0
    map_h = min(6.0, max(3.0, map_w * (y1 - y0) / (x1 - x0)))
    fig = plt.figure(figsize=(map_w + 3.6, map_h + 1.2))
    ax = fig.add_axes(
        (0.7 / (map_w + 3.6), 0.75 / (map_h + 1.2), map_w / (map_w + 3.6), map_h / (map_h + 1.2))
    )
    side = fig.add_axes((0.72, 0.05, 0.27, 0.85))
    side.axis("off")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    _draw_agents(ax, tracks, kinds, step, objects, (x0, x1, y0, y1))
    _draw_egos(plt, ax, pos, egos, radius, names)
    rows = _draw_relations(ax, pos, egos, pairs, labels, names, radius, (x0, x1, y0, y1))
    side.text(0, 1, "\n".join(rows), va="top", family="monospace", fontsize=7.5)
    handles, texts = ax.get_legend_handles_labels()
    here = ~np.isnan(pos[:, 0])
    outside = int(
        (here & ((pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1))).sum()
    )
    view = "view: the clusters" + (
        f"; {outside} of {int(here.sum())} agents outside it" if outside else ""
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        (title or f"step {step}: clusters (R = {radius:g} m) and QTC_C1 relations") + f"\n{view}",
        fontsize=9,
    )
    side.legend(handles, texts, fontsize=7.5, loc="lower left", frameon=False)
    return _save(fig, path)


def _draw_agents(
    ax: Any,
    tracks: np.ndarray,
    kinds: np.ndarray,
    step: int,
    objects: dict[str, tuple[float, float]] | None,
    view: tuple[float, float, float, float],
) -> None:
    """The agents at ``step`` by kind, their short trails and the names of the key objects
    in ``view``."""
    pos = tracks[step]
    x0, x1, y0, y1 = view
    for kind, marker, color in (
        ("person", "o", "tab:blue"),
        ("robot", "s", "tab:red"),
        ("object", "^", "tab:brown"),
    ):
        sel = (kinds == kind) & ~np.isnan(pos[:, 0])
        if sel.any():
            ax.scatter(pos[sel, 0], pos[sel, 1], marker=marker, c=color, s=30, label=kind, zorder=3)
    lo = max(0, step - 15)  # short trails show where people come from
    for j in range(tracks.shape[1]):
        trail = tracks[lo : step + 1, j]
        ax.plot(trail[:, 0], trail[:, 1], "-", color="0.75", lw=0.8, zorder=1)
    for name, (ox, oy) in (objects or {}).items():
        if x0 <= ox <= x1 and y0 <= oy <= y1:
            ax.annotate(
                name,
                (ox, oy),
                xytext=(3, -9),
                textcoords="offset points",
                fontsize=6.5,
                color="tab:brown",
                annotation_clip=True,
            )


def _draw_egos(
    plt: Any, ax: Any, pos: np.ndarray, egos: Sequence[int], radius: float, names: list[str]
) -> None:
    """A circle of radius R around each ego, its name on top."""
    for ego in egos:
        ax.add_patch(plt.Circle(pos[ego], radius, fill=False, ls="--", color="tab:orange", lw=1.2))
        ax.text(
            pos[ego][0],
            pos[ego][1] + radius,
            names[ego],
            fontsize=7,
            weight="bold",
            color="tab:orange",
            ha="center",
            va="bottom",
            clip_on=True,
        )


def _draw_relations(
    ax: Any,
    pos: np.ndarray,
    egos: Sequence[int],
    pairs: list[tuple[int, int]],
    labels: dict[tuple[int, int], np.ndarray],
    names: list[str],
    radius: float,
    view: tuple[float, float, float, float],
) -> list[str]:
    """Each (ego, member) link with its number; the rows of the table of relations."""
    x0, x1, y0, y1 = view
    # Numbers on the links, moved along / off a link when they would touch another number.
    spots = []
    for ego, member in pairs:
        a, b = pos[ego], pos[member]
        normal = np.array([a[1] - b[1], b[0] - a[0]])
        normal = normal / (np.hypot(*normal) or 1.0) * 0.25 * radius
        spots.append([a + f * (b - a) + k * normal for f in (0.5, 0.35, 0.65) for k in (0, 1, -1)])
    gap = 0.06 * max(x1 - x0, y1 - y0)
    marks = _spread([pos[e] for e in egos], spots, gap)
    width = max([len(names[k]) for p in pairs for k in p] + [6])
    rows = [f"{'#':<3} {'ego':<{width}} → {'member':<{width}} QTC_C1"]
    for n, ((ego, member), at) in enumerate(zip(pairs, marks), start=1):
        a, b = pos[ego], pos[member]
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:orange", lw=0.9, zorder=2)
        ax.text(
            at[0],
            at[1],
            str(n),
            fontsize=7,
            ha="center",
            va="center",
            zorder=4,
            bbox={
                "boxstyle": "circle,pad=0.15",
                "facecolor": "white",
                "edgecolor": "0.6",
                "lw": 0.5,
            },
        )
        sym = "(" + ", ".join(_SIGN.get(int(q), "x") for q in labels[(ego, member)]) + ")"
        rows.append(f"{n:<3} {names[ego]:<{width}} → {names[member]:<{width}} {sym}")
    return rows


def predicted_tracks(
    history: np.ndarray,
    truth: np.ndarray,
    predictions: dict[str, np.ndarray],
    path: Path,
    *,
    title: str = "",
) -> Path:
    """True vs predicted future of a few samples. Arrays (S, T, series, 2), NaN where absent,
    relative to the ego's last observed position (the cross); one legend under the panels."""
    plt = _plt()
    from matplotlib.lines import Line2D

    n = history.shape[0]
    fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 4.3), squeeze=False)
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
        ax.plot([0], [0], "k+", ms=9, mew=1.2, zorder=5)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"sample {s}", fontsize=9)
        ax.set_xlabel("x from the ego (m)", fontsize=8)
        ax.set_ylabel("y from the ego (m)", fontsize=8)
        ax.grid(True, color="0.93", lw=0.6)
    handles = [
        Line2D([], [], color="0.4", label="history"),
        Line2D([], [], color="tab:green", label="true future"),
        *[
            Line2D(
                [],
                [],
                ls=styles.get(k, ("tab:blue", "--"))[1],
                color=styles.get(k, ("tab:blue", "--"))[0],
                label=k,
            )
            for k in predictions
        ],
        Line2D([], [], ls="", marker="+", color="k", label="ego, last observed"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(title or "F^ts and constant velocity: true vs predicted tracks", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return _save(fig, path)
