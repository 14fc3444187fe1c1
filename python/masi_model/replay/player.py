"""The html replay: one self-contained page, the pictures' data and a canvas player
(``masi_model/replay/player.html``) that draws them, with a time slider and a play button."""

from __future__ import annotations

import html
import json
from importlib import resources
from typing import Any

import numpy as np

from masi_fast.atomic import write_text

from .panel import panel_text
from .records import Replay
from .style import COLORS, EGO, OBJECT, PATHS, PERSON, ROBOT, TRAIL_S


def write_html(result: Replay) -> None:
    """Write the pictures of ``result`` as the html player's page (atomically)."""
    scene, title, caption, fps, every = (
        result.scene,
        result.title,
        result.caption,
        result.fps,
        result.every,
    )
    kinds = np.asarray(scene.kinds)
    objs = np.flatnonzero(kinds == "object")

    def r(a: Any) -> Any:
        arr = np.round(np.asarray(a, dtype=float), 2)
        return np.where(np.isnan(arr), None, arr).tolist()

    frames = []
    for pic in result.pictures:
        movers = [k != "object" for k in pic.kinds]
        frames.append(
            {
                "t": round(pic.time, 2),
                "f": pic.frame,
                "agents": [
                    [i, k[0], *r(xy)]
                    for i, k, xy, m in zip(pic.ids, pic.kinds, pic.xy, movers)
                    if m
                ],
                "ego": None if pic.ego is None else r(pic.ego_xy),
                "links": [
                    [*r(ln.xy), ln.color, ln.index] for ln in pic.links if np.isfinite(ln.xy).all()
                ],
                "paths": {name: [r(p) for p in arr] for name, arr in pic.paths.items()},
                "panel": panel_text(pic, result.ego, result.near_m),
            }
        )
        result.drawn.append(
            {
                "agents": len(frames[-1]["agents"]) + len(objs),
                "links": len(frames[-1]["links"]),
                "paths": sum(len(v) for v in pic.paths.values()),
            }
        )
    data = {
        "title": title,
        "caption": caption,
        "view": result.view,
        "radius": result.radius,
        "delay": int(round(1000 * every / fps)),
        "trail": max(1, int(round(TRAIL_S * fps))),
        "objects": [[str(scene.ids[j]), *r(scene.tracks[0, j])] for j in objs],
        "styles": {n: [c, d] for n, (c, _, d) in PATHS.items()},
        "colors": COLORS,
        "kinds": {"person": PERSON, "robot": ROBOT, "object": OBJECT, "ego": EGO},
        "frames": frames,
    }
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = resources.files("masi_model.replay").joinpath("player.html").read_text("utf-8")
    write_text(
        result.path, page.replace("__TITLE__", html.escape(title)).replace("__DATA__", payload)
    )


__all__ = ["write_html"]
