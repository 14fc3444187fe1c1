"""The gif and mp4 replays: a matplotlib figure (the map, the panel and its legend) whose artists
are set to each picture in turn, written as a palette gif (Pillow) or through ffmpeg."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from masi_fast.atomic import atomic_path, atomic_write

from .panel import panel_text
from .pictures import progress_bar
from .records import Replay
from .style import COLORS, DPI, EGO, OBJECT, PATHS, PERSON, ROBOT, TRAIL_S


def write_movie(result: Replay, suffix: str, progress: bool) -> None:
    """Draw the pictures of ``result`` and write them to ``result.path`` as ``suffix``
    (``.gif`` or ``.mp4``, atomically), recording what each one drew in ``result.drawn``."""
    from ..plots import _plt

    plt = _plt()
    fig, ax, side = _figure(plt, result)
    objs = _objects(ax, result.scene)
    artists = _artists(plt, ax, side, result, objs)
    _legend(side)
    n = len(result.pictures)
    bar = progress_bar(n, progress, "draw")
    try:
        if suffix == ".gif":
            _write_gif(fig, artists.draw, result, n, bar)
        else:
            _write_mp4(fig, artists.draw, result, n, bar)
    finally:
        bar.close()
        plt.close(fig)


def _figure(plt: Any, result: Replay) -> tuple[Any, Any, Any]:
    """The figure, its map axes (the view, equal aspect) and the panel's axes, with the title
    and caption."""
    x0, x1, y0, y1 = result.view
    # The map keeps its aspect; the figure is as tall as the map needs (within limits).
    width, map_w = 11.0, 6.4
    map_h = min(7.0, max(3.6, map_w * (y1 - y0) / max(x1 - x0, 1e-9)))
    fig_h = map_h + 1.1
    fig = plt.figure(figsize=(width, fig_h), dpi=DPI)
    ax = fig.add_axes((0.055, 0.65 / fig_h, map_w / width, map_h / fig_h))
    side = fig.add_axes((0.66, 0.02, 0.335, 1 - 0.5 / fig_h))
    side.axis("off")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)", fontsize=8, labelpad=1)
    ax.set_ylabel("y (m)", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.93", lw=0.6)
    fig.text(0.06, 1 - 0.3 / fig_h, result.title, fontsize=10, weight="bold")
    fig.text(0.06, 0.12 / fig_h, result.caption, fontsize=7.5, color="0.3")
    return fig, ax, side


def _objects(ax: Any, scene: Any) -> np.ndarray:
    """Draw the key objects (they never move) with their names; their columns."""
    kinds = np.asarray(scene.kinds)
    objs = np.flatnonzero(kinds == "object")
    if len(objs):
        oxy = scene.tracks[0, objs]
        ax.scatter(oxy[:, 0], oxy[:, 1], marker="^", s=46, c=OBJECT, zorder=3)
        for j, (ox, oy) in zip(objs, oxy):
            ax.annotate(
                str(scene.ids[j]),
                (ox, oy),
                xytext=(4, -9),
                textcoords="offset points",
                fontsize=6.5,
                color=OBJECT,
            )
    return objs


def _artists(plt: Any, ax: Any, side: Any, result: Replay, objs: np.ndarray) -> _Artists:
    """The artists that change from picture to picture, empty (drawn by :meth:`_Artists.draw`)."""
    from matplotlib.collections import LineCollection

    trails = LineCollection([], colors="0.78", linewidths=0.9, zorder=1)
    ax.add_collection(trails)
    paths = {}
    for name, (color, style, _) in PATHS.items():
        paths[name] = LineCollection([], colors=color, linestyles=style, linewidths=1.4, zorder=4)
        ax.add_collection(paths[name])
    links = LineCollection([], linewidths=2.0, alpha=0.8, zorder=2)
    ax.add_collection(links)
    people = ax.scatter([], [], s=22, c=PERSON, zorder=5)
    robots = ax.scatter([], [], marker="s", s=40, c=ROBOT, zorder=5)
    ego_dot = ax.scatter([], [], s=70, c=EGO, edgecolors="k", linewidths=0.8, zorder=6)
    circle = plt.Circle(
        (0, 0), result.radius, fill=False, ls="--", lw=1.2, color=EGO, visible=False
    )
    ax.add_patch(circle)
    numbers = [
        ax.text(
            0,
            0,
            "",
            fontsize=8,
            weight="bold",
            ha="left",
            va="bottom",
            zorder=7,
            visible=False,
            bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 0.5},
        )
        for _ in range(max([len(p.links) for p in result.pictures] + [1]))
    ]
    clock = ax.text(
        0.01,
        0.99,
        "",
        transform=ax.transAxes,
        va="top",
        fontsize=8,
        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
    )
    panel = side.text(0.0, 1.0, "", va="top", ha="left", family="monospace", fontsize=7.5)
    return _Artists(
        result, objs, trails, paths, links, people, robots, ego_dot, circle, numbers, clock, panel
    )


def _legend(side: Any) -> None:
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], marker="o", ls="", color=PERSON, label="person"),
        Line2D([], [], marker="s", ls="", color=ROBOT, label="robot"),
        Line2D([], [], marker="^", ls="", color=OBJECT, label="key object"),
        Line2D([], [], marker="o", ls="", color=EGO, mec="k", label="ego, radius R"),
        *[
            Line2D(
                [],
                [],
                color=c,
                ls=s,
                label={"truth": "true future", "ts": "F^ts path", "cv": "const. velocity"}[n],
            )
            for n, (c, s, _) in PATHS.items()
        ],
        *[
            Line2D([], [], color=COLORS[k], lw=2.5, label=t)
            for k, t in (
                ("good", "relation: predicted = true"),
                ("close", "relation: d_QTC <= 2"),
                ("far", "relation: d_QTC > 2"),
            )
        ],
    ]
    side.legend(handles=handles, fontsize=7, loc="lower left", ncol=2, frameon=False)


@dataclass
class _Artists:
    """The map's and the panel's artists that :meth:`draw` sets to one picture."""

    result: Replay
    objs: np.ndarray  # the key objects' columns (drawn once)
    trails: Any
    paths: dict[str, Any]
    links: Any
    people: Any
    robots: Any
    ego_dot: Any
    circle: Any
    numbers: list[Any]
    clock: Any
    panel: Any

    def draw(self, i: int) -> dict[str, int]:
        """Show picture ``i``; the counts of agents, links and paths drawn."""
        result, scene = self.result, self.result.scene
        pic = result.pictures[i]
        kinds_now = np.asarray(pic.kinds)
        movers = kinds_now != "object"
        robot = kinds_now == "robot"
        self.people.set_offsets(pic.xy[movers & ~robot].reshape(-1, 2))
        self.robots.set_offsets(pic.xy[robot].reshape(-1, 2))
        trail_steps = max(1, int(round(TRAIL_S * result.fps)))
        lo = max(0, pic.frame - trail_steps)
        segs = []
        for j in np.flatnonzero(np.asarray(scene.kinds) != "object"):
            tr = scene.tracks[lo : pic.frame + 1, j]
            tr = tr[~np.isnan(tr[:, 0])]
            if len(tr) > 1:
                segs.append(tr)
        self.trails.set_segments(segs)
        if pic.ego is not None:
            self.ego_dot.set_offsets([pic.ego_xy])
            self.circle.center = pic.ego_xy
            self.circle.set_visible(True)
        else:
            self.ego_dot.set_offsets(np.zeros((0, 2)))
            self.circle.set_visible(False)
        seen = [ln for ln in pic.links if np.isfinite(ln.xy).all()]  # members here now
        self.links.set_segments([[pic.ego_xy, ln.xy] for ln in seen])
        self.links.set_colors([ln.color for ln in seen])
        for k, txt in enumerate(self.numbers):
            if k < len(seen):
                txt.set_position(seen[k].xy)
                txt.set_text(str(seen[k].index))
                txt.set_color(seen[k].color)
                txt.set_visible(True)
            else:
                txt.set_visible(False)
        shown_paths = self._draw_paths(pic)
        out = _outside(pic.xy, result.view)
        note = f"; {out} outside the view" if out else ""
        self.clock.set_text(f"t = {pic.time:5.1f} s   {int(movers.sum())} agents{note}")
        self.panel.set_text(panel_text(pic, result.ego, result.near_m))
        return {
            "agents": len(self.people.get_offsets())
            + len(self.robots.get_offsets())
            + len(self.objs),
            "links": len(seen),
            "paths": shown_paths,
        }

    def _draw_paths(self, pic: Any) -> int:
        """The true and predicted paths of the ego and its members; how many are drawn."""
        shown_paths = 0
        for name, coll in self.paths.items():
            arr = pic.paths.get(name)
            segs = []
            if arr is not None and pic.ego_xy is not None:
                for slot in arr:  # each from its series' position now
                    pts = slot[~np.isnan(slot[:, 0])]
                    if len(pts) > 1:
                        segs.append(pts)
            coll.set_segments(segs)
            shown_paths += len(segs)
        return shown_paths


def _outside(xy: np.ndarray, view: tuple[float, ...]) -> int:
    x0, x1, y0, y1 = view
    return int(((xy[:, 0] < x0) | (xy[:, 0] > x1) | (xy[:, 1] < y0) | (xy[:, 1] > y1)).sum())


def _write_gif(fig: Any, draw: Any, result: Replay, n: int, bar: Any) -> None:
    delay_ms = int(round(1000 * result.every / result.fps))
    result.drawn = []
    frames = _gif_frames(fig, draw, n, result.drawn, bar)
    first = next(frames)

    def write(fh: Any) -> None:
        first.save(
            fh,
            format="GIF",
            save_all=True,
            append_images=frames,
            duration=delay_ms,
            loop=0,
            optimize=False,
        )

    atomic_write(result.path, write, binary=True)


def _write_mp4(fig: Any, draw: Any, result: Replay, n: int, bar: Any) -> None:
    from matplotlib.animation import FFMpegWriter

    writer = FFMpegWriter(fps=result.fps / result.every)
    with atomic_path(result.path, suffix=".mp4") as tmp, writer.saving(fig, tmp, dpi=DPI):
        for i in range(n):
            result.drawn.append(draw(i))
            writer.grab_frame()
            bar.update(1)


def _gif_frames(fig: Any, draw: Any, n: int, drawn: list, bar: Any) -> Any:
    """The pictures as palette images (one palette, taken from the first, for all)."""
    from PIL import Image

    palette = None
    for i in range(n):
        drawn.append(draw(i))
        fig.canvas.draw()
        rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
        if palette is None:
            palette = rgb.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        bar.update(1)
        yield rgb.quantize(palette=palette, dither=Image.Dither.NONE)
