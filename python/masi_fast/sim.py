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

from .objects import parse_objects
from .scene import Scene

FPS = 15.0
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
    progress: bool = False,
) -> Scene:
    """Simulate a café for ``duration_s`` seconds with ``people`` visitors; a 15 Hz Scene.

    Args:
        seed: seeds every random choice (arrival times, groups, speeds, service and sitting
            times): the same seed gives the same scene.
        duration_s: simulated seconds (> 0). Arrivals are spread over the first 60%.
        people: number of visitors (>= 0); they come alone or in groups of 2-3.
        progress: show a tqdm progress bar (when tqdm is installed).

    Returns:
        Scene with one "person" column per visitor (ids "p000", ...; NaN before arrival and
        after leaving), then the café's key objects as static "object" columns.
        ``meta`` holds the seed, the groups (lists of visitor indices), per-visitor choices
        (``takeaway``, ``water``), the table each visitor sat at (``tables``, None if none)
        and each visitor's state at the end (``final_states``: "waiting" to enter,
        "ordering", "pickup", "water", "to_seat", "seated", "leaving" or "gone").
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    try:
        dur = float(duration_s)
    except (TypeError, ValueError):
        raise TypeError(f"duration_s must be a number, got {duration_s!r}") from None
    if not (math.isfinite(dur) and dur > 0):
        raise ValueError(f"duration_s must be a finite number of seconds > 0, got {duration_s!r}")
    if isinstance(people, bool) or not isinstance(people, (int, np.integer)) or people < 0:
        raise ValueError(f"people must be an int >= 0, got {people!r}")
    jps = _import_jupedsim()
    import shapely

    rng = np.random.default_rng(int(seed))
    objects = _objects()
    table_names = [k for k in objects if k.startswith("table")]
    tables = [objects[k] for k in table_names]
    order_pt, checkout, water = (
        objects["order_point"],
        objects["checkout"],
        objects["water_station"],
    )

    room = shapely.Polygon(_OUTLINE)
    for tx, ty in tables:
        h = _TABLE_HALF
        room = room.difference(shapely.box(tx - h, ty - h, tx + h, ty + h))
    sim = jps.Simulation(
        model=jps.CollisionFreeSpeedModel(), geometry=room, dt=1.0 / (FPS * _SUBSTEPS)
    )
    queue_slots = [(order_pt[0] - _QUEUE_STEP * i, order_pt[1]) for i in range(12)]
    queue_id = sim.add_queue_stage(queue_slots)
    checkout_id = sim.add_waypoint_stage(checkout, 0.3)
    water_id = sim.add_waypoint_stage(water, 0.4)
    exit_id = sim.add_exit_stage(_EXIT)
    j_order = jps.JourneyDescription([queue_id, checkout_id])
    j_order.set_transition_for_stage(queue_id, jps.Transition.create_fixed_transition(checkout_id))
    j_order_id = sim.add_journey(j_order)
    j_water_id = sim.add_journey(jps.JourneyDescription([water_id]))
    j_exit_id = sim.add_journey(jps.JourneyDescription([exit_id]))
    seats: list[tuple[int, tuple[float, float], int, int]] = []  # (table, pos, stage, journey)
    for ti, (tx, ty) in enumerate(tables):
        for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            pos = (tx + dx * _SEAT_OFFSET, ty + dy * _SEAT_OFFSET)
            st = sim.add_waypoint_stage(pos, 0.2)
            seats.append((ti, pos, st, sim.add_journey(jps.JourneyDescription([st]))))
    seat_free = [True] * len(seats)
    queue = sim.get_stage(queue_id)

    # Visitors: groups, arrival times and choices, all drawn up front from the seed.
    groups: list[list[int]] = []
    while sum(map(len, groups)) < people:
        size = min(int(rng.choice([1, 2, 3], p=[0.55, 0.3, 0.15])), people - sum(map(len, groups)))
        start = sum(map(len, groups))
        groups.append(list(range(start, start + size)))
    arrivals = np.sort(rng.uniform(0.0, 0.6 * dur, size=len(groups)))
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
    group_seats: dict[int, list[int]] = {}

    n_frames = int(math.floor(dur * FPS + 1e-9)) + 1
    tracks = np.full((n_frames, len(visitors), 2), np.nan)
    agent_to_visitor: dict[int, int] = {}
    serve_until = 0.0
    serving: int | None = None

    def reserve(g: int) -> list[int] | None:
        size = len(groups[g])
        for ti in range(len(tables)):
            free = [s for s, (t_, *_rest) in enumerate(seats) if t_ == ti and seat_free[s]]
            if len(free) >= size:
                for s in free[:size]:
                    seat_free[s] = False
                return free[:size]
        return None

    def near(a: tuple[float, float], b: tuple[float, float], r: float) -> bool:
        return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 <= r * r

    frames = range(n_frames)
    if progress:
        try:
            from tqdm import tqdm

            frames = tqdm(frames, desc="simulate_cafe", unit="frame")
        except ImportError:
            pass
    for f in frames:
        now = f / FPS
        if f:
            sim.iterate(_SUBSTEPS)
        # Arrivals: enter when the spawn point is clear.
        for i, v in enumerate(visitors):
            if v["state"] != "waiting" or v["arrive"] > now:
                continue
            if any(True for _ in sim.agents_in_range(_SPAWN, 0.55)):
                continue
            params = jps.CollisionFreeSpeedModelAgentParameters(
                position=_SPAWN,
                journey_id=j_order_id,
                stage_id=queue_id,
                desired_speed=v["speed"],
                radius=0.2,
            )
            v["agent"] = sim.add_agent(params)
            agent_to_visitor[v["agent"]] = i
            v["state"] = "ordering"
        # Serve the head of the queue one at a time.
        enq = queue.enqueued()
        if serving is None and enq:
            head = sim.agent(enq[0])
            if near(head.position, order_pt, 0.5):
                serving = enq[0]
                serve_until = now + visitors[agent_to_visitor[serving]]["serve_s"]
        if serving is not None and now >= serve_until:
            queue.pop(1)
            serving = None
        removed = set(sim.removed_agents())
        for v in visitors:
            aid = v["agent"]
            if aid is None or v["state"] in ("gone", "waiting"):
                continue
            if aid in removed or v["state"] == "leaving" and not _alive(sim, aid):
                v["state"] = "gone"
                continue
            pos = sim.agent(aid).position
            state = v["state"]
            if (
                state == "ordering"
                and sim.agent(aid).stage_id == checkout_id
                and near(pos, checkout, 0.45)
            ):
                v["state"], v["until"] = "pickup", now + v["pickup_s"]
            elif state == "pickup" and now >= v["until"]:
                if v["water"]:
                    sim.switch_agent_journey(aid, j_water_id, water_id)
                    v["state"] = "water"
                else:
                    _go_seat(sim, v, groups, group_seats, reserve, seats, j_exit_id, exit_id, now)
            elif state == "water" and near(pos, water, 0.5):
                _go_seat(sim, v, groups, group_seats, reserve, seats, j_exit_id, exit_id, now)
            elif state == "to_seat" and near(pos, seats[v["seat"]][1], 0.3):
                v["state"] = "seated"
                v["until"] = now + v["sit_s"]
            elif state == "seated" and now >= v["until"]:
                mates = [visitors[m] for m in groups[v["group"]]]
                if all(m["state"] in ("seated", "leaving", "gone") for m in mates):
                    seat_free[v["seat"]] = True
                    sim.switch_agent_journey(aid, j_exit_id, exit_id)
                    v["state"] = "leaving"
        for a in sim.agents():
            i = agent_to_visitor.get(a.id)
            if i is not None:
                tracks[f, i] = a.position

    ids = np.array([f"p{i:03d}" for i in range(len(visitors))], dtype=str)
    meta = {
        "simulator": f"jupedsim {getattr(jps, '__version__', '?')}",
        "seed": int(seed),
        "groups": groups,
        "takeaway": [v["takeaway"] for v in visitors],
        "water": [v["water"] for v in visitors],
        "final_states": [v["state"] for v in visitors],
        "tables": [
            None if v["seat"] is None else table_names[seats[v["seat"]][0]] for v in visitors
        ],
    }
    scene = Scene(
        tracks=tracks,
        ids=ids,
        kinds=np.array(["person"] * len(visitors), dtype=str),
        fps=FPS,
        name="cafe",
        source=f"simulate_cafe(seed={int(seed)}, duration_s={dur:g}, people={int(people)})",
        meta=meta,
    )
    return scene.with_objects(objects)


def _alive(sim: Any, agent_id: int) -> bool:
    try:
        sim.agent(agent_id)
    except Exception:  # JuPedSim raises its own error type for removed agents
        return False
    return True


def _go_seat(
    sim: Any,
    v: dict[str, Any],
    groups: list[list[int]],
    group_seats: dict[int, list[int]],
    reserve: Any,
    seats: list[tuple[int, tuple[float, float], int, int]],
    j_exit_id: int,
    exit_id: int,
    now: float,
) -> None:
    """After pick-up (and water): take the group's reserved seat, or leave."""
    g = v["group"]
    if not v["takeaway"]:
        if g not in group_seats:
            got = reserve(g)
            group_seats[g] = got if got is not None else []
        mine = group_seats[g]
        if mine:
            s = mine.pop(0)
            v["seat"] = s
            _, _pos, stage, journey = seats[s]
            sim.switch_agent_journey(v["agent"], journey, stage)
            v["state"] = "to_seat"
            return
    sim.switch_agent_journey(v["agent"], j_exit_id, exit_id)
    v["state"] = "leaving"
