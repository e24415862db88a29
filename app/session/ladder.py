"""The flight school: a ladder of named starts from the easy start to Table 4 IC 2, each with one
line on what it teaches, and the best manual score on each rung, per world and for the class.

A rung's start is the easy start (:data:`app.session.limits.EASY_START_FIELDS`) changed in one way,
or a Table 4 case. An episode counts on a rung when it was flown by hand (``manual``) from that
rung's start: a named start by its name, an explicit one by its fields.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from app.session.limits import EASY_START, EASY_START_FIELDS
from app.session.manual import MANUAL
from sim import params as P

FARTHER_M = 0.5
"""How much farther the chaser starts on the second rung [m]."""
SLOW_SPIN = math.radians(1.0)
FAST_SPIN = math.radians(3.0)
"""Target spins of the spinning rungs [rad/s]."""
PORT_RADIUS = float(math.hypot(*P.DOCKING_PORT))
"""Distance of the docking port from the target's centre [m]."""
BASE_ACCELERATION = float(P.ACTION_BOUNDS[0])
"""The largest base acceleration a command asks for [m/s^2]."""


@dataclass(frozen=True)
class Rung:
    name: str
    title: str
    teaches: str
    start: str | dict
    """A named start, or explicit fields [m, rad, rad/s]."""


def _port_speed(rate: float) -> str:
    return f"{1000 * abs(rate) * PORT_RADIUS:.1f} mm/s"


RUNGS = (
    Rung(
        EASY_START,
        "Easy",
        "A still target, the arm already in its cone: one short push along the cone's axis, then coast "
        "(nothing slows a free-floating base once its thrust stops).",
        EASY_START,
    ),
    Rung(
        "far",
        "Farther away",
        f"The same still target {FARTHER_M:g} m farther: only an opposite push stops what a push starts; at the "
        f"base's {BASE_ACCELERATION:g} m/s² a speed v takes v²/(2·{BASE_ACCELERATION:g}) to stop "
        f"({0.1**2 / (2 * BASE_ACCELERATION):.2f} m from 0.1 m/s).",
        {**EASY_START_FIELDS, "x_c": EASY_START_FIELDS["x_c"] - FARTHER_M},
    ),
    Rung(
        "slow-spin",
        "A slow spin",
        f"The target turns at {math.degrees(SLOW_SPIN):g} deg/s: its port, {PORT_RADIUS:.2f} m from its centre, moves "
        f"at ω·r = {_port_speed(SLOW_SPIN)}, and the cone turns with it, so the arm must follow.",
        {**EASY_START_FIELDS, "qd_t": SLOW_SPIN},
    ),
    Rung(
        "fast-spin",
        "A faster spin",
        f"At {math.degrees(FAST_SPIN):g} deg/s the port moves at {_port_speed(FAST_SPIN)}; once joined, the pair "
        "spins on at h/I, the total angular momentum over the joined inertia (the readout shows both).",
        {**EASY_START_FIELDS, "qd_t": FAST_SPIN},
    ),
    Rung(
        "ic3",
        "Table 4 IC 3",
        f"The paper's third case: the arm folded, the target spinning at "
        f"{math.degrees(P.TABLE4_INITIAL_CONDITIONS['ic3']['qd_t']):g} deg/s the other way.",
        "ic3",
    ),
    Rung(
        "ic2",
        "Table 4 IC 2",
        f"The paper's second case: the chaser faces away and the target spins at "
        f"{math.degrees(P.TABLE4_INITIAL_CONDITIONS['ic2']['qd_t']):g} deg/s.",
        "ic2",
    ),
)
RUNG_NAMES = tuple(r.name for r in RUNGS)


def rung(name) -> Rung:
    """The rung called ``name``, else ValueError naming it."""
    for r in RUNGS:
        if r.name == name:
            return r
    raise ValueError(f"unknown rung {name!r}; expected one of {RUNG_NAMES}")


def rung_of(summary: dict) -> str | None:
    """The rung an episode summary was flown on by hand, or None."""
    if summary.get("policy") != MANUAL:
        return None
    for r in RUNGS:
        if isinstance(r.start, str):
            if summary.get("initial_condition") == r.start:
                return r.name
        elif summary.get("initial_condition") == "custom" and _same_fields(summary.get("initial_fields"), r.start):
            return r.name
    return None


def _same_fields(fields: dict | None, start: dict) -> bool:
    return fields is not None and all(math.isclose(fields.get(k, math.nan), v, abs_tol=1e-9) for k, v in start.items())


def best_per_rung(summaries: list[dict]) -> dict[str, dict | None]:
    """The best (highest return) manual episode on each rung among ``summaries``: {rung: summary or None}."""
    best: dict[str, dict | None] = dict.fromkeys(RUNG_NAMES)
    for summary in summaries:
        name = rung_of(summary)
        if name is not None and (best[name] is None or summary["episode_return"] > best[name]["episode_return"]):
            best[name] = summary
    return best


def start_rung(session, name: str) -> dict:
    """A new episode of ``session`` (a :class:`app.session.live.LiveSession`) from rung ``name``'s start
    (its snapshot); ValueError naming an unknown rung. The API and the panel's School tab both start
    rungs here."""
    return session.reset(rung(name).start)


def entry(summary: dict | None) -> dict | None:
    """An episode on a rung as the ladder lists it (None for none)."""
    if summary is None:
        return None
    keys = ("id", "outcome", "episode_return", "duration", "capture_time")
    return {k: summary.get(k) for k in keys}


def class_leaderboard(registry) -> dict[str, list[dict]]:
    """Per rung, one entry per private world of ``registry`` (a :class:`app.session.worlds.WorldRegistry`):
    its best manual episode there, best return first, with the pilot and the world's number; the
    freed worlds' (the class results) included."""
    board: dict[str, dict] = {name: {} for name in RUNG_NAMES}
    tagged = list(registry.results)  # freed worlds first, then the running ones (newer names win)
    for world in registry.worlds():
        tagged += [registry.tagged(world, s) for s in world.session.episodes()]
    for summary in tagged:
        name = rung_of(summary)
        if name is None:
            continue
        held = board[name].get(summary["world"])
        if held is None or summary["episode_return"] > held["episode_return"]:
            board[name][summary["world"]] = summary
    return {
        name: [
            {"pilot": s["pilot"], "world": s["world"], **entry(s)}
            for s in sorted(entries.values(), key=lambda s: -s["episode_return"])
        ]
        for name, entries in board.items()
    }


class SharedLeaderboard:
    """:func:`class_leaderboard` of ``registry`` for every world's School tab, computed at most once
    every ``max_age_s`` [s] whoever asks (one pass over every world's history serves them all,
    where each tab's own pass made N worlds' refreshes cost N^2 history reads). Readers get the
    same dict: they must not change it."""

    def __init__(self, registry, max_age_s: float = 1.0):
        self.registry, self.max_age_s = registry, max_age_s
        self._lock = threading.Lock()
        self._board: dict[str, list[dict]] | None = None
        self._at = 0.0

    def __call__(self) -> dict[str, list[dict]]:
        with self._lock:
            now = time.monotonic()
            if self._board is None or now - self._at >= self.max_age_s:
                self._board, self._at = class_leaderboard(self.registry), now
            return self._board
