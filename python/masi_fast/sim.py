"""A simulated café: masi's built-in scene, so the whole pipeline runs without a dataset.

People walk with JuPedSim's collision-free speed model (install with ``pip install
'masi[sim]'``); this module only decides where they go. The café (16 m x 10 m, metres, entrance
vestibule on the west wall) has a counter on the north wall with an *order point* and its queue,
a *checkout* where orders are picked up, a *water station* in the south-east corner and four
square tables with four seats each. The key objects are read from the packaged
``data/cafe_objects.toml`` and attached to the scene as static agents.

Each visitor (alone or in a group of 2-3 arriving together) enters through the door, joins the
order queue (a JuPedSim queue stage served one at a time), walks to the checkout and waits for
the order, sometimes fetches water, then either sits at a table (a group shares one) for a while
or takes away, and leaves through the door. Output is sampled at 15 Hz.
"""

from __future__ import annotations

import math
from importlib import resources
from typing import Any

import numpy as np

from .arguments import non_negative, positive
from .objects import parse_objects
from .scene import Scene

FPS = 15.0
#: Visitors one simulation may have (the config's bound too): beyond, a run takes hours.
MAX_PEOPLE = 10_000
#: Seconds one simulation may cover, warm-up included (the config's bound too): a day of café
#: is 1.3 million frames, hours of simulation; beyond, numpy's arrays cannot be made at all.
MAX_SECONDS = 86_400.0
_SUBSTEPS = 10  # JuPedSim steps per output frame (dt = 1 / 150 s)

# Walkable outline (counter notch on the north wall, vestibule west of the door at x = 0).
_OUTLINE = [
    (-1.5, 4.0), (0.0, 4.0), (0.0, 0.0), (16.0, 0.0), (16.0, 10.0), (14.4, 10.0), (14.4, 9.2),
    (10.4, 9.2), (10.4, 10.0), (0.0, 10.0), (0.0, 6.0), (-1.5, 6.0),
]  # fmt: skip
_TABLE_HALF = 0.4
_SEAT_OFFSET = 0.85
_SPAWN = (-0.9, 4.6)
_EXIT = [(-1.5, 5.1), (-1.0, 5.1), (-1.0, 5.95), (-1.5, 5.95)]
_QUEUE_STEP = 0.7


def _objects() -> dict[str, tuple[float, float]]:
    import sys

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    text = resources.files("masi_fast").joinpath("data/cafe_objects.toml").read_text("utf-8")
    return parse_objects(tomllib.loads(text), "masi_fast/data/cafe_objects.toml")


def _import_jupedsim() -> Any:
    try:
        import jupedsim
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError(
            "simulate_cafe needs JuPedSim: install the extra with pip install 'masi[sim]'"
        ) from err
    return jupedsim


def simulate_cafe(
    *,
    seed: int = 0,
    duration_s: float = 180.0,
    people: int = 40,
    warmup_s: float = 0.0,
    arrivals_until: float = 0.6,
    progress: bool = False,
) -> Scene:
    """Simulate a café for ``duration_s`` seconds with ``people`` visitors; a 15 Hz Scene.

    Args:
        seed: seeds every random choice (arrival times, groups, speeds, service and sitting
            times): the same seed gives the same scene.
        duration_s: the scene's seconds (> 0; with ``warmup_s`` at most ``MAX_SECONDS``, a
            day).
        people: number of visitors (>= 0); they come alone or in groups of 2-3, at times
            spread uniformly over the first ``arrivals_until`` of the simulated time.
        warmup_s: seconds simulated before the scene starts (>= 0, rounded to whole frames
            of 1/15 s, the value ``meta`` and ``source`` record; not in the scene): with
            ``arrivals_until = 1`` the café is already in use when the scene starts and
            people keep arriving to its end, so every part of its time is alike (a
            chronological split then tests on the café it trained on). Visitors who left
            during the warm-up are not in the scene (those not yet arrived at its end are, as
            columns without a position, as without a warm-up).
        arrivals_until: the share of the simulated time (warm-up included) over which
            arrivals are spread, in (0, 1]; the default 0.6 fills and then empties the café.
        progress: show a tqdm progress bar (when tqdm is installed).

    Returns:
        Scene with one "person" column per visitor (ids "p000", ...; NaN before arrival and
        after leaving; with a warm-up, those who left before the scene starts are left out,
        the others keep their numbers), then the café's key objects as static "object"
        columns.
        ``meta`` holds the seed, the groups (lists of person columns), per-visitor choices
        (``takeaway``, ``water``), the table each visitor sat at (``tables``, None if none)
        and each visitor's state at the end (``final_states``: "waiting" to enter,
        "ordering", "pickup", "water", "to_seat", "seated", "leaving" or "gone").
    """
    dur, warm, share = _checked(seed, duration_s, people, warmup_s, arrivals_until)
    jps = _import_jupedsim()
    rng = np.random.default_rng(int(seed))
    objects = _objects()
    cafe = _Cafe(jps, objects)
    skip = int(round(warm * FPS))  # frames simulated before the scene's first
    warm = skip / FPS  # what is simulated, and so what meta and source record
    groups, visitors = _visitors(rng, int(people), dur, share * (warm + dur))
    cafe.groups, cafe.visitors = groups, visitors
    n_frames = skip + int(math.floor(dur * FPS + 1e-9)) + 1
    tracks = np.full((n_frames, len(visitors), 2), np.nan)
    frames = range(n_frames)
    if progress:
        try:
            from tqdm import tqdm

            frames = tqdm(frames, desc="simulate_cafe", unit="frame")
        except ImportError:
            pass
    for f in frames:
        cafe.step(f, tracks)

    source = f"simulate_cafe(seed={int(seed)}, duration_s={dur:g}, people={int(people)}"
    head = {"simulator": f"jupedsim {getattr(jps, '__version__', '?')}", "seed": int(seed)}
    seen = np.isfinite(tracks[..., 0])
    gone = seen[:skip].any(axis=0) & ~seen[skip:].any(axis=0)  # left during the warm-up
    scene = _scene(tracks[skip:], np.flatnonzero(~gone), cafe, source, head, (warm, share))
    return scene.with_objects(objects)


def _checked(
    seed: Any, duration_s: Any, people: Any, warmup_s: Any, arrivals_until: Any
) -> tuple[float, float, float]:
    """``simulate_cafe``'s arguments checked: (duration, warm-up, arrivals' share) as floats."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    if not 0 <= seed < 2**32:
        raise ValueError(f"seed must be a whole number in [0, 2**32), got {seed!r}")
    dur = positive(duration_s, "duration_s", "seconds")
    warm = non_negative(warmup_s, "warmup_s")
    if dur + warm > MAX_SECONDS:
        raise ValueError(
            f"warmup_s + duration_s must be at most {MAX_SECONDS:,.0f} seconds (a day of café), "
            f"got {warm!r} + {dur!r}"
        )
    share = positive(arrivals_until, "arrivals_until")
    if share > 1.0:
        raise ValueError(f"arrivals_until must be in (0, 1], got {arrivals_until!r}")
    if isinstance(people, bool) or not isinstance(people, (int, np.integer)):
        raise TypeError(f"people must be an int, got {type(people).__name__}")
    if not 0 <= people <= MAX_PEOPLE:
        raise ValueError(f"people must be a whole number from 0 to {MAX_PEOPLE:,}, got {people!r}")
    return dur, warm, share


def _scene(
    tracks: np.ndarray,
    kept: np.ndarray,
    cafe: _Cafe,
    source: str,
    head: dict,
    options: tuple[float, float],
) -> Scene:
    """The scene of the frames kept and the visitors ``kept`` (their columns and their entries
    in ``meta``, which starts with ``head``; groups as column positions), and the options
    (warm-up, arrivals' share) that are not the defaults."""
    (warm, share), visitors = options, cafe.visitors
    kept = [int(i) for i in kept]
    column = {v: k for k, v in enumerate(kept)}
    groups = ([column[m] for m in g if m in column] for g in cafe.groups)
    meta: dict[str, Any] = {
        **head,
        "groups": [g for g in groups if g],
        "takeaway": [visitors[i]["takeaway"] for i in kept],
        "water": [visitors[i]["water"] for i in kept],
        "final_states": [visitors[i]["state"] for i in kept],
        "tables": [
            None if v["seat"] is None else cafe.table_names[cafe.seats[v["seat"]][0]]
            for v in (visitors[i] for i in kept)
        ],
    }
    if warm or share != 0.6:
        source += f", warmup_s={warm!r}, arrivals_until={share!r}"
        meta.update(warmup_s=warm, arrivals_until=share)
    return Scene(
        tracks=tracks[:, kept],
        ids=np.array([f"p{i:03d}" for i in kept], dtype=str),
        kinds=np.array(["person"] * len(kept), dtype=str),
        fps=FPS,
        name="cafe",
        source=source + ")",
        meta=meta,
    )


def _visitors(
    rng: np.random.Generator, people: int, dur: float, span: float
) -> tuple[list[list[int]], list[dict[str, Any]]]:
    """Groups (lists of visitor indices) and every visitor's arrival (within the first
    ``span`` seconds) and choices, all drawn up front from the seed, in one fixed order."""
    groups: list[list[int]] = []
    total = 0  # a running count (summing the groups each pass was quadratic in people)
    while total < people:
        size = min(int(rng.choice([1, 2, 3], p=[0.55, 0.3, 0.15])), people - total)
        groups.append(list(range(total, total + size)))
        total += size
    arrivals = np.sort(rng.uniform(0.0, span, size=len(groups)))
    visitors: list[dict[str, Any]] = []
    for g, members in enumerate(groups):
        takeaway = bool(rng.random() < (0.15 if len(members) > 1 else 0.3))
        sit_s = float(rng.uniform(0.25, 0.5) * dur)
        for k, _member in enumerate(members):
            visitors.append(
                {
                    "group": g,
                    "arrive": float(arrivals[g] + 1.2 * k),
                    "speed": float(np.clip(rng.normal(1.25, 0.15), 0.8, 1.7)),
                    "water": bool(rng.random() < 0.3),
                    "pickup_s": float(rng.uniform(2.0, 5.0)),
                    "serve_s": float(rng.uniform(2.0, 4.0)),
                    "takeaway": takeaway,
                    "sit_s": sit_s,
                    "state": "waiting",
                    "agent": None,
                    "until": 0.0,
                    "seat": None,
                }
            )
    return groups, visitors


def _near(a: tuple[float, float], b: tuple[float, float], r: float) -> bool:
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 <= r * r


class _Cafe:
    """The JuPedSim simulation of the café (geometry, stages, journeys, seats) and the visitors'
    progress through it, one output frame at a time."""

    def __init__(self, jps: Any, objects: dict[str, tuple[float, float]]) -> None:
        import shapely

        self.jps = jps
        self.table_names = [k for k in objects if k.startswith("table")]
        tables = [objects[k] for k in self.table_names]
        self.order_pt, self.checkout = objects["order_point"], objects["checkout"]
        self.water = objects["water_station"]
        room = shapely.Polygon(_OUTLINE)
        for tx, ty in tables:
            h = _TABLE_HALF
            room = room.difference(shapely.box(tx - h, ty - h, tx + h, ty + h))
        sim = jps.Simulation(
            model=jps.CollisionFreeSpeedModel(), geometry=room, dt=1.0 / (FPS * _SUBSTEPS)
        )
        queue_slots = [(self.order_pt[0] - _QUEUE_STEP * i, self.order_pt[1]) for i in range(12)]
        self.queue_id = sim.add_queue_stage(queue_slots)
        self.checkout_id = sim.add_waypoint_stage(self.checkout, 0.3)
        self.water_id = sim.add_waypoint_stage(self.water, 0.4)
        self.exit_id = sim.add_exit_stage(_EXIT)
        j_order = jps.JourneyDescription([self.queue_id, self.checkout_id])
        j_order.set_transition_for_stage(
            self.queue_id, jps.Transition.create_fixed_transition(self.checkout_id)
        )
        self.j_order_id = sim.add_journey(j_order)
        self.j_water_id = sim.add_journey(jps.JourneyDescription([self.water_id]))
        self.j_exit_id = sim.add_journey(jps.JourneyDescription([self.exit_id]))
        # (table, position, stage, journey) of every seat
        self.seats: list[tuple[int, tuple[float, float], int, int]] = []
        for ti, (tx, ty) in enumerate(tables):
            for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                pos = (tx + dx * _SEAT_OFFSET, ty + dy * _SEAT_OFFSET)
                st = sim.add_waypoint_stage(pos, 0.2)
                self.seats.append((ti, pos, st, sim.add_journey(jps.JourneyDescription([st]))))
        self.n_tables = len(tables)
        self.seat_free = [True] * len(self.seats)
        self.queue = sim.get_stage(self.queue_id)
        self.sim = sim
        self.groups: list[list[int]] = []
        self.visitors: list[dict[str, Any]] = []
        self.group_seats: dict[int, list[int]] = {}
        self.agent_to_visitor: dict[int, int] = {}
        self.serve_until = 0.0
        self.serving: int | None = None

    def step(self, f: int, tracks: np.ndarray) -> None:
        """Advance to output frame ``f`` and write every visitor's position into ``tracks``."""
        now = f / FPS
        if f:
            self.sim.iterate(_SUBSTEPS)
        self._arrivals(now)
        self._serve(now)
        removed = set(self.sim.removed_agents())
        for v in self.visitors:
            aid = v["agent"]
            if aid is None or v["state"] in ("gone", "waiting"):
                continue
            if aid in removed or v["state"] == "leaving" and not _alive(self.sim, aid):
                v["state"] = "gone"
                continue
            self._advance(v, aid, now)
        for a in self.sim.agents():
            i = self.agent_to_visitor.get(a.id)
            if i is not None:
                tracks[f, i] = a.position

    def _arrivals(self, now: float) -> None:
        """Visitors whose time has come enter when the spawn point is clear."""
        for i, v in enumerate(self.visitors):
            if v["state"] != "waiting" or v["arrive"] > now:
                continue
            if any(True for _ in self.sim.agents_in_range(_SPAWN, 0.55)):
                continue
            params = self.jps.CollisionFreeSpeedModelAgentParameters(
                position=_SPAWN,
                journey_id=self.j_order_id,
                stage_id=self.queue_id,
                desired_speed=v["speed"],
                radius=0.2,
            )
            v["agent"] = self.sim.add_agent(params)
            self.agent_to_visitor[v["agent"]] = i
            v["state"] = "ordering"

    def _serve(self, now: float) -> None:
        """Serve the head of the queue, one visitor at a time."""
        enq = self.queue.enqueued()
        if self.serving is None and enq:
            head = self.sim.agent(enq[0])
            if _near(head.position, self.order_pt, 0.5):
                self.serving = enq[0]
                self.serve_until = now + self.visitors[self.agent_to_visitor[enq[0]]]["serve_s"]
        if self.serving is not None and now >= self.serve_until:
            self.queue.pop(1)
            self.serving = None

    def _advance(self, v: dict[str, Any], aid: int, now: float) -> None:
        """One visitor's next state: pick-up, water, seat, sitting, leaving."""
        sim = self.sim
        pos = sim.agent(aid).position
        state = v["state"]
        if (
            state == "ordering"
            and sim.agent(aid).stage_id == self.checkout_id
            and _near(pos, self.checkout, 0.45)
        ):
            v["state"], v["until"] = "pickup", now + v["pickup_s"]
        elif state == "pickup" and now >= v["until"]:
            if v["water"]:
                sim.switch_agent_journey(aid, self.j_water_id, self.water_id)
                v["state"] = "water"
            else:
                self._go_seat(v)
        elif state == "water" and _near(pos, self.water, 0.5):
            self._go_seat(v)
        elif state == "to_seat" and _near(pos, self.seats[v["seat"]][1], 0.3):
            v["state"] = "seated"
            v["until"] = now + v["sit_s"]
        elif state == "seated" and now >= v["until"]:
            mates = [self.visitors[m] for m in self.groups[v["group"]]]
            if all(m["state"] in ("seated", "leaving", "gone") for m in mates):
                self.seat_free[v["seat"]] = True
                sim.switch_agent_journey(aid, self.j_exit_id, self.exit_id)
                v["state"] = "leaving"

    def _reserve(self, g: int) -> list[int] | None:
        """Seats at one table for the whole of group ``g``, or None when no table has them."""
        size = len(self.groups[g])
        for ti in range(self.n_tables):
            free = [
                s for s, (t_, *_rest) in enumerate(self.seats) if t_ == ti and self.seat_free[s]
            ]
            if len(free) >= size:
                for s in free[:size]:
                    self.seat_free[s] = False
                return free[:size]
        return None

    def _go_seat(self, v: dict[str, Any]) -> None:
        """After pick-up (and water): take the group's reserved seat, or leave."""
        g = v["group"]
        if not v["takeaway"]:
            if g not in self.group_seats:
                got = self._reserve(g)
                self.group_seats[g] = got if got is not None else []
            mine = self.group_seats[g]
            if mine:
                s = mine.pop(0)
                v["seat"] = s
                _, _pos, stage, journey = self.seats[s]
                self.sim.switch_agent_journey(v["agent"], journey, stage)
                v["state"] = "to_seat"
                return
        self.sim.switch_agent_journey(v["agent"], self.j_exit_id, self.exit_id)
        v["state"] = "leaving"


def _alive(sim: Any, agent_id: int) -> bool:
    try:
        sim.agent(agent_id)
    except Exception:  # JuPedSim raises its own error type for removed agents
        return False
    return True
