"""A lesson in every world: the class world's lesson leads each private world's.

:class:`ClassLesson` is the class world's :class:`app.lessons.runner.LessonRunner` (the projector's
Learn tab and ``/api/lessons/...``). Started for ``every`` world (the default), it brings the
lesson runner of each private world (:meth:`ClassLesson.runner_of`, one per world, also that
world's Learn tab and ``/api/worlds/{id}/lessons/...``) to its own step: each world is set up and
flies the lesson's runs itself; its tabs answer there. At the reveal each world that finished its
runs gives its own figures and judged choice, and every world is shown the same spread
(:func:`app.lessons.spread.spread`, the class world included) and every world's answers together
beside its own run. Started for the ``class`` world only, it runs as a single world's lesson did
and leaves the private worlds alone.

Worlds made during a lesson join it at its step while it has not revealed yet (made during the
run step, their runs start at once; they count at the reveal only if done by then); made at the
reveal or later, they wait for the next lesson. A world freed during a lesson drops out: its
answers and its runs are no longer counted; a spread once revealed stays as the class saw it.
The class lesson's :meth:`tick` (the class viewer's panel calls it a few times a second) drives
every private world's runs, watched or not.
"""

from __future__ import annotations

import logging

from app.lessons.content import LESSONS, STEPS, Lesson
from app.lessons.runner import LessonRunner
from app.lessons.spread import WorldRuns, spread, spread_text
from app.session.live import LiveSession
from app.session.telemetry import json_safe
from app.session.worlds import World, WorldRegistry

log = logging.getLogger(__name__)

WHERE = {"every": "Every world: each its own runs", "class": "The class world only"}
"""Where a class lesson's runs fly (key: what a person reads)."""
REVEAL = STEPS.index("reveal")


class ClassLesson(LessonRunner):
    """The class world's lesson (``session``), leading the private worlds of ``registry`` (see the module docstring)."""

    places = WHERE

    def __init__(self, session: LiveSession, registry: WorldRegistry, lessons: tuple[Lesson, ...] = LESSONS):
        super().__init__(session, lessons)
        self.registry = registry
        self.where = "every"
        self._leader: object = object()
        """One object per start: what the private worlds' runners follow."""
        self._runners: dict[str, tuple[World, LessonRunner]] = {}
        registry.on_free(self._freed)

    def runner_of(self, world: World) -> LessonRunner:
        """World ``world``'s lesson runner (made on first asking; its viewer and its API use it)."""
        with self._lock:
            entry = self._runners.get(world.id)
            if entry is None:
                entry = self._runners[world.id] = (world, LessonRunner(world.session, self.lessons))
            return entry[1]

    def _freed(self, world: World) -> None:
        with self._lock:
            if self._runners.pop(world.id, None) is not None:
                self._version += 1

    @property
    def version(self) -> object:
        """Changes with this lesson and with each following world's (their answers and runs show here)."""
        with self._lock:
            return (self._version, tuple((w.number, r.version) for w, r in self._following()))

    @staticmethod
    def check_where(where) -> str:
        """``where`` (None: ``every``) if it is one of :data:`WHERE`, else ValueError listing them."""
        where = "every" if where is None else where
        if not isinstance(where, str) or where not in WHERE:
            raise ValueError(f"where the runs fly must be one of {list(WHERE)}")
        return where

    # ----------------------------------------------------------------------------------
    def start(self, key: str, where: str | None = None) -> dict:
        """Start lesson ``key`` in the class world and, for ``where="every"``, in every private world."""
        lesson, where = self.check_lesson(key), self.check_where(where)
        with self._lock:
            self.where, self._leader = where, object()
            self._start(lesson)
            self._lead()
            return self.state()

    def advance(self) -> dict:
        """The next step here and in every private world following; the reveal waits for the class
        world's runs only, and shares the spread over the worlds that finished theirs."""
        with self._lock:
            revealing = self.lesson is not None and self.step + 1 == REVEAL
            self._advance()
            self._lead()
            if revealing:
                self._share()
            return self.state()

    def stop(self) -> dict:
        """End the lesson here and in every private world following (the worlds stay as they are)."""
        with self._lock:
            self._stop()
            self._lead()
            return self.state()

    def tick(self) -> None:
        """Drive the class world's runs and every following world's (worlds made since join here)."""
        super().tick()
        with self._lock:
            self._lead()
            for _, runner in self._following():
                runner.tick()

    # ----------------------------------------------------------------------------------
    def _worlds(self) -> list[tuple[World, LessonRunner]]:
        """Every private world that runs now, with its runner."""
        return [(w, self.runner_of(w)) for w in self.registry.worlds() if w.session.running]

    def _following(self) -> list[tuple[World, LessonRunner]]:
        return [(w, r) for w, r in self._worlds() if r.follows(self._leader)]

    def _lead(self) -> None:
        """Bring every private world to this lesson's step (joining those made since, while it has
        not revealed), or release them when it ended or runs in the class world only."""
        for world, runner in self._worlds():
            joins = self.step < REVEAL or runner.follows(self._leader)
            try:
                if self.lesson is not None and self.where == "every" and joins:
                    runner.follow(self._leader, self.lesson.key, self.step)
                elif runner.led:
                    runner.unfollow()
            except Exception:  # one world's refusal must not stop the class's lesson
                log.exception("world %s could not follow the class lesson", world.number)

    def _share(self) -> None:
        """At the reveal: the spread over the worlds and every world's answers, shown in each."""
        following = self._following()
        worlds = [WorldRuns(None, self.measures()), *(WorldRuns(w.number, r.measures()) for w, r in following)]
        figures = spread(self.lesson, worlds)
        shared = {
            "answers": self._all_counts(),
            "spread": json_safe(figures) if self.where == "every" else None,
            "text": spread_text(self.lesson, figures) if following else "",
        }
        self.share(shared)
        for _, runner in following:
            runner.share(shared)

    def _all_counts(self) -> list[int]:
        counts = list(self._counts)
        for _, runner in self._following():
            counts = [a + b for a, b in zip(counts, runner.counts, strict=True)]
        return counts

    def _answers_so_far(self) -> int:
        return sum(self._all_counts())

    def _worlds_line(self) -> str:
        following = self._following()
        if not following:
            return ""
        done = sum(r.runs_done() for _, r in following)
        return f" Private worlds done: {done} of {len(following)}."

    # ----------------------------------------------------------------------------------
    def state(self) -> dict:
        """As :meth:`LessonRunner.state`, with ``where``, the answers of every world's tabs together
        (``answers_total``, and per choice from the reveal on) and each following world's progress
        (``worlds``: its number, step, runs done and whether all are)."""
        with self._lock:
            state = super().state()
            if state["lesson"] is None:
                return state
            state["where"] = self.where
            state["answers_total"] = self._answers_so_far()
            if state["answers"] is not None and self.shared is not None:
                state["answers"] = self.shared["answers"]
            state["worlds"] = [
                {"world": w.number, "step": r.state().get("step"), "runs_done": r.runs_done()}
                for w, r in self._following()
            ]
            return state
