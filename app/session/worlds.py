"""Worlds: the class world (the one the projector shows) and, on demand, a private live world for
each student's tab, each a full :class:`app.session.live.LiveSession` with its own real-time
thread and lock (a slow or failing world never holds another's lock).

A private world is named by a server-issued, unguessable id (:data:`WORLD_ID_BYTES` random
bytes, URL-safe); whoever holds the id flies that world. :class:`WorldRegistry` caps the worlds
(``max_worlds`` in all, ``per_client`` per client address), counts the tabs attached to each
(:meth:`WorldRegistry.attach`, and :attr:`World.watchers`), and runs a reaper: a world with no tab attached is paused after
:data:`UNWATCHED_PAUSE_S` without a call, and freed after ``idle_s``; its finished episodes go
to the class results first (:attr:`WorldRegistry.results`). A tab that attaches again resumes a
world the reaper paused.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from app.session.live import LiveSession
from app.session.manual import DEFAULT_PILOT

log = logging.getLogger(__name__)

WORLD_ID_BYTES = 24
"""Random bytes of a world id (192 bits; at least 128 are asked for)."""
MAX_WORLDS = 10
"""Default cap on private worlds running at once (``--max-worlds``): what one free core holds at 1x, a
watched world costing about 8 % of a core by ``bench/class_capacity.py`` (10 flying held every goal, 15 did not)."""
WORLDS_PER_CLIENT = 3
"""Default cap on the private worlds one client address holds at once."""
WORLD_IDLE_S = 600.0
"""Default time a world with no tab attached and no call is kept before it is freed [s] (``--world-idle``)."""
UNWATCHED_PAUSE_S = 5.0
"""A world with no tab attached and no call for this long is paused [s] (a reload is quicker)."""
REAP_PERIOD_S = 1.0
"""How often the reaper looks at the worlds [s]."""
CLASS_RESULTS = 500
"""Finished episodes of freed worlds kept in the class results."""


class WorldRefused(Exception):
    """A world cannot be created now; ``status`` is the HTTP status that says why (429, 503)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


@dataclass
class World:
    """A private world: its id, its session, who made it, and who watches it."""

    id: str
    number: int
    """A small number for people (``world 3``); never used to find a world."""
    session: LiveSession
    client: str
    attached: int = 0
    """Tabs showing the world's viewer (:meth:`WorldRegistry.attach`)."""
    watchers: list[Callable[[], int]] = field(default_factory=list)
    """Other counts of tabs following the world (e.g. its telemetry stream's clients)."""
    last_call: float = field(default_factory=time.monotonic)
    """When the world was last called or left by a tab [s, time.monotonic()]."""
    paused_by_reaper: bool = False

    @property
    def tabs(self) -> int:
        """Tabs attached now: showing its viewer or following its telemetry."""
        return self.attached + sum(count() for count in self.watchers)

    def row(self) -> dict:
        """The world as the instructor's list shows it (pilot, status, time, outcome, return, policy, lab condition)."""
        snap = self.session.snapshot()
        return {
            "id": self.id,
            "number": self.number,
            "pilot": self.session.manual.pilot,
            "status": snap["status"],
            "phase": snap["phase"],
            "time": snap["time"],
            "outcome": snap["outcome"],
            "episode_return": snap["episode_return"],
            "policy": snap["policy"],
            "lab_condition": self.session.realism.name,
            "initial_condition": snap["initial_condition"],
            "paused": snap["paused"],
            "realtime_factor": snap["realtime_factor"],
            "tabs": self.tabs,
            "episodes": len(self.session.episodes()),
        }


class WorldRegistry:
    """The class world and the private worlds (see the module docstring).

    ``session_options``: keyword arguments of every private world's :class:`LiveSession`;
    ``max_worlds``, ``per_client``: the caps; ``idle_s``: how long an unwatched world is kept."""

    def __init__(
        self,
        class_world: LiveSession,
        session_options: Mapping | None = None,
        *,
        max_worlds: int = MAX_WORLDS,
        per_client: int = WORLDS_PER_CLIENT,
        idle_s: float = WORLD_IDLE_S,
    ):
        for name, value in (("max_worlds", max_worlds), ("per_client", per_client)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a whole number >= 0, got {value!r}")
        if not idle_s > 0:
            raise ValueError(f"the world idle time must be > 0 s, got {idle_s!r}")
        self.class_world = class_world
        self.max_worlds, self.per_client, self.idle_s = max_worlds, per_client, float(idle_s)
        self._options = dict(session_options or {})
        self._worlds: dict[str, World] = {}
        self._lock = threading.Lock()
        self._numbers = 0
        self.results: deque[dict] = deque(maxlen=CLASS_RESULTS)
        """Finished episodes of freed worlds (each summary with the world's ``pilot`` and ``world`` number)."""
        self.spotlight: str | None = None
        """The id of the world the class world's view follows, or None."""
        self._on_create: list[Callable[[World], None]] = []
        self._on_free: list[Callable[[World], None]] = []
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None

    # ----------------------------------------------------------------------------------
    def on_create(self, hook: Callable[[World], None]) -> None:
        """Call ``hook(world)`` for every new world, before its id is handed out (a hook that
        raises refuses the world)."""
        self._on_create.append(hook)

    def on_free(self, hook: Callable[[World], None]) -> None:
        """Call ``hook(world)`` for every world freed, after its session stopped."""
        self._on_free.append(hook)

    def create(self, client: str) -> World:
        """A new private world for ``client`` (its address), started; :class:`WorldRefused` beyond a cap."""
        with self._lock:
            if len(self._worlds) >= self.max_worlds:
                raise WorldRefused(
                    503,
                    f"the class is full: {len(self._worlds)} private worlds are flying (at most {self.max_worlds}); "
                    "watch the class world, or ask the instructor to free a world",
                )
            held = sum(1 for w in self._worlds.values() if w.client == client)
            if held >= self.per_client:
                raise WorldRefused(
                    429,
                    f"this computer already has {held} private worlds (at most {self.per_client} each); "
                    "fly one of them or free one (DELETE /api/worlds/{id})",
                )
            self._numbers += 1
            world = World(secrets.token_urlsafe(WORLD_ID_BYTES), self._numbers, LiveSession(**self._options), client)
            world.session.manual.set_pilot(f"{DEFAULT_PILOT} {world.number}")  # one name per world until renamed
            self._worlds[world.id] = world  # holds the place against the caps while the hooks run
        try:
            for hook in self._on_create:
                hook(world)
            world.session.start()
        except BaseException:
            self._release(world)
            raise
        return world

    def get(self, world_id, *, call: bool = True) -> World:
        """The world ``world_id`` (KeyError for any other value); ``call``: it counts as a call to it
        (which keeps it from the reaper; the instructor's board looks without calling)."""
        world = self._worlds.get(world_id) if isinstance(world_id, str) else None
        if world is None:
            raise KeyError("no such world")
        if call:
            world.last_call = time.monotonic()
        return world

    def worlds(self) -> list[World]:
        """The private worlds, oldest first."""
        with self._lock:
            return list(self._worlds.values())

    def free(self, world_id: str) -> None:
        """Stop and forget world ``world_id``, its finished episodes kept in the class results (KeyError if unknown)."""
        with self._lock:
            world = self._worlds.get(world_id)
            if world is None:
                raise KeyError("no such world")
        self._release(world)

    def _release(self, world: World) -> None:
        world.session.stop()
        with self._lock:
            if self._worlds.pop(world.id, None) is None:
                return  # freed by another caller meanwhile
        self.results.extend(self.tagged(world, summary) for summary in world.session.episodes())
        for hook in self._on_free:
            try:
                hook(world)
            except Exception:
                log.exception("freeing world %s: a hook failed", world.number)

    def spotlit(self) -> tuple[str, LiveSession] | None:
        """The spotlit world as (its label for a person, e.g. "world 3 (Ada)", its session), or None
        (no spotlight, or its world was freed: the spotlight goes out)."""
        world = self._worlds.get(self.spotlight) if self.spotlight is not None else None
        if world is None:
            self.spotlight = None
            return None
        return f"world {world.number} ({world.session.manual.pilot})", world.session

    @staticmethod
    def tagged(world: World, summary: dict) -> dict:
        """An episode summary of ``world`` with the world's number and pilot."""
        return {**summary, "world": world.number, "pilot": world.session.manual.pilot}

    # ----------------------------------------------------------------------------------
    # tabs and the reaper
    def attach(self, world: World) -> None:
        """A tab shows ``world``: it is kept, and resumed if the reaper paused it."""
        with self._lock:
            world.attached += 1
            world.last_call = time.monotonic()
            resume, world.paused_by_reaper = world.paused_by_reaper, False
        if resume:
            world.session.resume()

    def detach(self, world: World) -> None:
        """A tab showing ``world`` went away."""
        with self._lock:
            world.attached = max(0, world.attached - 1)
            world.last_call = time.monotonic()

    def reap(self, now: float | None = None) -> list[World]:
        """Pause the worlds unwatched for :data:`UNWATCHED_PAUSE_S`, free those unwatched for
        ``idle_s`` (``now``: time.monotonic()); returns the worlds freed."""
        now = time.monotonic() if now is None else now
        freed = []
        for world in self.worlds():
            if world.tabs:
                world.last_call = now
                if world.paused_by_reaper:  # a tab follows it again
                    world.paused_by_reaper = False
                    world.session.resume()
                continue
            quiet = now - world.last_call
            if quiet >= self.idle_s:
                self._release(world)
                freed.append(world)
            elif quiet >= UNWATCHED_PAUSE_S and not world.paused_by_reaper and not world.session.snapshot()["paused"]:
                world.session.pause()
                world.paused_by_reaper = True
        return freed

    def start(self) -> WorldRegistry:
        """Start the reaper thread (idempotent)."""
        if self._reaper is None:
            self._reaper = threading.Thread(target=self._reap_loop, name="capturelab-worlds", daemon=True)
            self._reaper.start()
        return self

    def _reap_loop(self) -> None:
        while not self._stop.wait(REAP_PERIOD_S):
            try:
                self.reap()
            except Exception:
                log.exception("the world reaper failed")

    def stop(self) -> None:
        """Stop the reaper and free every private world."""
        self._stop.set()
        if self._reaper is not None:
            self._reaper.join(5.0)
        for world in self.worlds():
            self._release(world)
