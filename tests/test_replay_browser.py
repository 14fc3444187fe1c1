"""The HTML replay player in a real headless browser (Chromium; skipped where none is
installed): the page loads without a script error, play advances the frames and pause stops
them, the slider seeks to a frame, and the ego's whole cluster (its radius-R circle, the
members' markers and numbers) and every key object's label lie inside the canvas, with no two
member numbers on top of each other, in a scene made to provoke it: the ego near the room's
corner, a key object at its edge, two members standing on the same spot.

No driver: a small script appended to the page drives the player's controls (the slider's
``input`` event, the play button), records what the canvas is asked to draw (arcs and texts,
with the texts' measured boxes) and writes it into the page as JSON; ``chromium --headless
--dump-dom --virtual-time-budget`` runs it (its timers on virtual time) and prints the DOM."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
import torch

import masi_fast
from masi_model.model import DARNN
from masi_model.replay import replay
from masi_model.stream import Predictor

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FPS, H, F, R, NSTAR = 10.0, 4, 6, 3.0, 4
EVERY = 2  # a picture every 0.2 s: the player's delay is 200 ms

CATCH = (
    "<script>window.__errors = []; "
    'addEventListener("error", e => __errors.push(String(e.message)));</script>'
)

HARNESS = r"""<script>
(() => {
  const cv = document.getElementById("c"), g = cv.getContext("2d");
  const slider = document.getElementById("slider"), play = document.getElementById("play");
  const text = id => document.getElementById(id).textContent;
  let calls = [];
  const fillText = g.fillText, arc = g.arc;
  g.fillText = function (t, x, y, ...rest) {
    const m = g.measureText(t);
    calls.push({kind: "text", text: String(t), font: g.font,
      box: [x - m.actualBoundingBoxLeft, y - m.actualBoundingBoxAscent,
            x + m.actualBoundingBoxRight, y + m.actualBoundingBoxDescent]});
    return fillText.call(g, t, x, y, ...rest);
  };
  g.arc = function (x, y, r, ...rest) {
    calls.push({kind: "arc", x, y, r});
    return arc.call(g, x, y, r, ...rest);
  };
  const out = {errors: window.__errors, title: text("title"), width: cv.width,
               height: cv.height, max: +slider.max, first: text("clock"), frames: []};
  const seek = i => { slider.value = i; slider.dispatchEvent(new Event("input")); };
  for (let i = 0; i <= +slider.max; i++) {
    calls = [];
    seek(i);
    out.frames.push({value: +slider.value, clock: text("clock"), panel: text("panel"), calls});
  }
  calls = [];  // the frames' records are complete: what play draws goes elsewhere
  seek(0);
  const delay = __DELAY__;
  out.before_play = {value: +slider.value, button: play.textContent};
  play.click();
  setTimeout(() => {
    out.playing = {value: +slider.value, clock: text("clock"), button: play.textContent};
    play.click();
    out.paused_at = {value: +slider.value, button: play.textContent};
    setTimeout(() => {
      out.after_pause = {value: +slider.value, clock: text("clock")};
      const pre = document.createElement("pre");
      pre.id = "harness-result";
      pre.textContent = JSON.stringify(out);
      document.body.appendChild(pre);
    }, 4 * delay);
  }, 3.5 * delay);
})();
</script>"""


def _browser() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no chromium / chromium-browser found: the player is not run in a browser")


def _scene() -> masi_fast.Scene:
    """A 12 x 8 m room. The ego p0 walks slowly along the room's top-right corner; p1 and p2
    stand on the same spot at the order point (a key object) within R of it; others walk
    about; the water station stands at the right edge of the area drawn."""
    rng = np.random.default_rng(2)
    steps = 40
    t = np.arange(steps)[:, None]
    ego = np.concatenate([9.0 + 0.03 * t, 7.0 + 0.0 * t], axis=1)
    queue = np.tile([10.2, 6.2], (steps, 1))
    walkers = rng.uniform(0.5, 11.5, (1, 5, 2)) + np.cumsum(
        rng.normal(0, 0.06, (steps, 5, 2)), axis=0
    )
    people = np.stack([ego, queue, queue.copy(), queue + [0.4, -0.5]], axis=1)
    tracks = np.concatenate([people, walkers], axis=1)
    tracks[:, 4:, 1] = np.clip(tracks[:, 4:, 1], 0.3, 7.7)
    tracks[:, 4:, 0] = np.clip(tracks[:, 4:, 0], 0.3, 11.7)
    n = tracks.shape[1]
    ids = [f"p{i}" for i in range(n)]
    scene = masi_fast.Scene(tracks, ids, ["person"] * n, FPS, name="corner")
    return scene.with_objects(
        {"order_point": (10.2, 6.2), "water_station": (16.0, 1.0), "entrance_door": (0.0, 4.0)}
    )


def _predictors():
    torch.manual_seed(0)
    common = {"radius": R, "history": H, "future": F, "n_members": NSTAR, "fps": FPS}
    ts = Predictor(DARNN(NSTAR + 1, H, F, hidden=8), framework="ts", **common)
    cv = Predictor.constant_velocity(
        fps=FPS, radius=R, history=H, horizon_s=F / FPS, n_members=NSTAR
    )
    return [ts, cv]


def _run_player(browser: str, page_path, tmp_path, delay: int) -> dict:
    page = page_path.read_text()
    page = page.replace("<body>", "<body>" + CATCH, 1)
    page = page.replace("</body>", HARNESS.replace("__DELAY__", str(delay)) + "</body>", 1)
    driven = tmp_path / "driven.html"
    driven.write_text(page)
    res = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-dev-shm-usage",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            driven.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    found = re.search(r'<pre id="harness-result">(.*?)</pre>', res.stdout, re.S)
    assert found, f"the harness wrote no result (rc {res.returncode}): {res.stderr[-2000:]}"
    return json.loads(html.unescape(found.group(1)))


def _inside(box, width, height) -> bool:
    x0, y0, x1, y1 = box
    return x0 >= 0 and y0 >= 0 and x1 <= width and y1 <= height


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _replay_page(tmp_path):
    """The replay of the test scene (3 s from 0.5 s, ego p0) and the data its page holds."""
    out = replay(
        _scene(),
        _predictors(),
        tmp_path / "r.html",
        ego="p0",
        start_s=0.5,
        duration_s=3.0,
        every=EVERY,
        progress=False,
    )
    page = out.path.read_text()
    return out, json.loads(page.split("const D = ", 1)[1].split(";\n", 1)[0])


def _drawn_area(data) -> list[float]:
    """The player's area: the scene's view grown to the ego's R circle, its members and the
    key objects in every frame."""
    x0, x1, y0, y1 = data["view"]
    points = [(o[1], o[2], 0.0) for o in data["objects"]]
    for fr in data["frames"]:
        if fr["ego"] is not None:
            points.append((fr["ego"][0], fr["ego"][1], data["radius"]))
        points += [(ln[0], ln[1], 0.0) for ln in fr["links"]]
    for x, y, r in points:
        x0, x1, y0, y1 = min(x0, x - r), max(x1, x + r), min(y0, y - r), max(y1, y + r)
    return [x0, x1, y0, y1]


def _clock(fr, area, width: int, height: int) -> str:
    """The clock line of a picture: time, agents, and how many lie beyond the canvas that
    draws ``area`` (its scale the tighter axis', a margin of 12 pixels)."""
    x0, x1, y0, y1 = area
    s = min((width - 24) / (x1 - x0), (height - 24) / (y1 - y0))
    xs = [12 + (a[2] - x0) * s for a in fr["agents"]]
    ys = [height - 12 - (a[3] - y0) * s for a in fr["agents"]]
    out = sum(not (0 <= x <= width and 0 <= y <= height) for x, y in zip(xs, ys))
    beyond = f"; {out} outside the view" if out else ""
    return f"t = {fr['t']:.1f} s  ({len(fr['agents'])} agents{beyond})"


def test_player_in_a_headless_browser(tmp_path):
    browser = _browser()
    out, data = _replay_page(tmp_path)
    frames = data["frames"]
    assert len(frames) == out.frames == 15
    got = _run_player(browser, out.path, tmp_path, data["delay"])
    # It loads: no script error, the title, the slider's range, the first frame drawn.
    assert got["errors"] == []
    assert got["title"] == data["title"] and got["max"] == len(frames) - 1
    clock = [_clock(fr, _drawn_area(data), got["width"], got["height"]) for fr in frames]
    assert got["first"] == clock[0]
    # The slider seeks: every frame, its clock and panel.
    assert [f["value"] for f in got["frames"]] == list(range(len(frames)))
    assert [f["clock"] for f in got["frames"]] == clock
    assert [f["panel"] for f in got["frames"]] == [fr["panel"] for fr in frames]
    # Play advances a frame every ``delay`` ms (3 in 3.5 delays); pause stops it there.
    assert got["before_play"] == {"value": 0, "button": "play"}
    assert got["playing"]["button"] == "pause"
    assert got["playing"]["value"] == 3 and got["playing"]["clock"] == clock[3]
    assert got["paused_at"] == {"value": 3, "button": "play"}
    assert got["after_pause"]["value"] == 3
    # The whole cluster lies inside the canvas, in every frame.
    w, h = got["width"], got["height"]
    objects = {o[0] for o in data["objects"]}
    shown = 0
    for i, (fr, drawn) in enumerate(zip(frames, got["frames"])):
        calls = drawn["calls"]
        texts = [c for c in calls if c["kind"] == "text"]
        labels = [c for c in texts if c["text"] in objects]
        assert sorted(c["text"] for c in labels) == sorted(objects), i
        for c in labels:
            assert _inside(c["box"], w, h), (i, c)
        numbers = [c for c in texts if c["text"] not in objects]
        assert sorted(c["text"] for c in numbers) == sorted(str(ln[3]) for ln in fr["links"])
        for c in numbers:
            assert _inside(c["box"], w, h), (i, c)
        for a in range(len(numbers)):
            for b in range(a):
                assert not _overlap(numbers[a]["box"], numbers[b]["box"]), (
                    i,
                    numbers[a],
                    numbers[b],
                )
        arcs = [c for c in calls if c["kind"] == "arc"]
        for c in arcs:  # markers of every agent (members, the ego) and the ego's R circle
            assert _inside(
                [c["x"] - c["r"], c["y"] - c["r"], c["x"] + c["r"], c["y"] + c["r"]], w, h
            ), (i, c)
        if fr["ego"] is not None:
            circles = [c for c in arcs if c["r"] > 20]
            assert len(circles) == 1, i
            shown += len(fr["links"]) >= 3
    assert shown >= 10  # the ego's cluster is there, with the two members on one spot


#: The page's script run by node on a stubbed canvas and document (the player's elements).
NODE_PAGE = r"""
const fs = require("fs");
const page = fs.readFileSync(process.argv[1], "utf8");
const script = page.split("<script>").pop().split("</script>")[0];
const stub = k => k === "measureText" ? (s => ({width: 6 * s.length})) : () => {};
const canvas = () => new Proxy({}, {get: (t, k) => k in t ? t[k] : stub(k),
  set: (t, k, v) => (t[k] = v, true)});
const els = {};
global.document = {getElementById: id =>
  els[id] = els[id] || {id, width: 760, height: 520, style: {}, getContext: canvas}};
global.setInterval = () => 0; global.clearInterval = () => {};
"""

NODE_TRAILS = (
    NODE_PAGE
    + r"""
const trails = [];
eval(script + `;
line = (pts, color) => { if (color === "#bbb") trails[trails.length - 1].push(
  pts.map(p => p === null ? 0 : 1)); };
for (let i = 0; i < D.frames.length; i++) { trails.push([]); draw(i); }`);
console.log(JSON.stringify(trails));
"""
)


def test_player_draws_trails_between_its_pictures(tmp_path):
    """With a picture every 2 frames the trail looked up every frame in between, found no
    position there and broke the line at each: no trail was ever drawn (the default every is
    3). Now it joins the positions of the pictures before (node runs the page's script on a
    stubbed canvas; skipped without node)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    out, data = _replay_page(tmp_path)
    run = subprocess.run(
        [node, "-e", NODE_TRAILS, str(out.path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    trails = json.loads(run.stdout)
    assert len(trails) == len(data["frames"])
    span = data["trail"] // EVERY  # pictures within the trail's frames before this one
    late = trails[span]  # every agent of the scene is present throughout
    assert late and all(points == [1] * (span + 1) for points in late), late


NODE_CLOCKS = (
    NODE_PAGE
    + r"""
const clocks = [];
eval(script + `;
for (let i = 0; i < D.frames.length; i++) { draw(i); clocks.push(els.clock.textContent); }`);
console.log(JSON.stringify(clocks));
"""
)


def test_player_counts_the_agents_outside_its_view(tmp_path):
    """The player draws the area of the ego's cluster; agents beyond it were left out without
    a word (the GIF's clock says how many). Its clock now says it too: a page whose view is
    cut to a corner of the room, without ego or key objects, counts the agents beyond it."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    out, data = _replay_page(tmp_path)
    page = out.path.read_text()
    small = dict(data, view=[0.0, 2.0, 0.0, 2.0], objects=[])
    small["frames"] = [dict(fr, ego=None, links=[]) for fr in data["frames"]]
    cut = tmp_path / "cut.html"
    head, rest = page.split("const D = ", 1)
    cut.write_text(head + "const D = " + json.dumps(small) + ";\n" + rest.split(";\n", 1)[1])
    run = subprocess.run(
        [node, "-e", NODE_CLOCKS, str(cut)], capture_output=True, text=True, timeout=60, check=True
    )
    clocks = json.loads(run.stdout)
    want = [_clock(fr, small["view"], 760, 520) for fr in small["frames"]]  # node's canvas
    assert clocks == want
    assert all("outside the view" in c for c in clocks)  # the room is larger
    # the canvas is wider than the 2 m x 2 m view: agents in that strip are drawn, not outside
    assert [_clock(fr, small["view"], 10**6, 520) for fr in small["frames"]] != want
