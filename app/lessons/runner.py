"""The lesson in progress: one state machine per playground, shared by every tab and the web API.

:class:`LessonRunner` steps through :data:`app.lessons.content.STEPS`. Starting a lesson sets the world
up (auto-restart off, paused, the first run's policy, start and spin, the lesson's speed); the
next step asks the question; the next resumes the world and runs the lesson's episodes (a push
is applied when due, the next run starts when one is done: :meth:`tick`, called a few times a
second by the panel); the reveal, allowed once every run is done, measures them
(:func:`app.lessons.measures.measure`) and judges which choice they bore out; then the explanation;
the step after it ends the lesson.

Who may do what is decided outside: the web API lets only the token steer (start, advance,
stop), the viewer lets only steering tabs press those buttons, and every tab may answer.
Answers are counted per choice, at most one per connected viewer tab (a tab's later answer
replaces its earlier one; a tab that leaves while the question is asked takes its answer with
it); nothing names who answered. A script answers for a tab with that tab's answer key
(:meth:`LessonRunner.answer_key`, shown to the tab alone), so no client can answer more often than
the tabs it has open. An answer is taken only while the question is asked, and must be a choice
index in range: anything else is refused with ``ValueError``.

A lesson that runs in every world is led by the class world's
(:class:`app.lessons.classwide.ClassLesson`): it brings each private world's runner to its step
(:meth:`LessonRunner.follow`), so each world flies the runs itself; a led runner refuses its own
start, advance and stop (:class:`Led`), reveals whatever it has at the class's reveal (runs not
done are left out, and say so), and shows beside its own run what the class was shown
(:attr:`LessonRunner.shared`: every world's answers and the spread of the figures over worlds).
"""

from __future__ import annotations

import secrets
import threading
from collections.abc import Hashable
from dataclasses import dataclass
from typing import ClassVar

from app.lessons.content import COAST_S, LESSONS, LETTERS, STEP_TITLES, STEPS, Lesson
from app.lessons.measures import measure
from app.lessons.spread import tally
from app.session.limits import excerpt
from app.session.live import LiveSession
from app.session.telemetry import json_safe

MAX_ANSWERS = 1000
"""Most answers one question takes (one per connected tab)."""
PREDICT, RUN, REVEAL = STEPS.index("predict"), STEPS.index("run"), STEPS.index("reveal")


class NotAsking(ValueError):
    """An answer came while no question is being asked."""


class Led(ValueError):
    """This world's lesson is stepped by the class lesson, not by its own controls."""


LED = "the class lesson leads this world: the instructor steps it"
UNFINISHED = "This world's runs were not done when the class revealed, so it has no figures of its own this time."


@dataclass
class RunProgress:
    """One run of the lesson so far: its episode, when the chaser was pushed [s], whether it is done."""

    episode_id: int
    push_time: float | None = None
    done: bool = False


class LessonRunner:
    """The lesson in progress on ``session`` (see the module docstring). Thread-safe."""

    places: ClassVar[dict[str, str]] = {}
    """Where a lesson's runs may fly, by key (what a person reads): a class lesson's choice; one world's runs in it."""

    def __init__(self, session: LiveSession, lessons: tuple[Lesson, ...] = LESSONS):
        self.session = session
        self.lessons = lessons
        self._by_key = {lesson.key: lesson for lesson in lessons}
        self._lock = threading.RLock()
        self.lesson: Lesson | None = None
        self.step = 0
        self._counts: list[int] = []
        self._voters: dict[Hashable, int] = {}
        self._keys: dict[str, Hashable] = {}
        """Answer keys issued, with the tab each answers for."""
        self._runs: list[RunProgress] = []
        self._measures: list[dict] = []
        self._judged: int | None = None
        self._version = 0
        self.led = False
        """A class lesson steps this one (:meth:`follow`); its own start, advance and stop are refused."""
        self._followed: object = None
        """Which class lesson this one follows (the class's start it was led by)."""
        self.shared: dict | None = None
        """What the class was shown at the reveal: ``answers`` (every world's tabs, per choice),
        ``spread`` (:func:`app.lessons.spread.spread`) and its ``text``; None outside a class lesson."""
        self._unfinished = False
        """The class revealed before this world's runs were done."""

    @property
    def version(self) -> object:
        """Changes whenever what the panel shows changes (a lesson, a step, an answer, a run's progress)."""
        return self._version

    @property
    def counts(self) -> list[int]:
        """The answers to the question asked so far, per choice (a copy)."""
        with self._lock:
            return list(self._counts)

    @property
    def voters(self) -> dict[Hashable, int]:
        """The choice of each tab that answered, by the tab (a copy; no names are kept)."""
        with self._lock:
            return dict(self._voters)

    # ----------------------------------------------------------------------------------
    def catalogue(self) -> list[dict]:
        """The lessons: key, title and the number of runs."""
        return [{"key": x.key, "title": x.title, "runs": len(x.runs)} for x in self.lessons]

    def check_lesson(self, key) -> Lesson:
        """The lesson named ``key``; ValueError listing the keys otherwise."""
        lesson = self._by_key.get(key) if isinstance(key, str) else None
        if lesson is None:
            raise ValueError(f"unknown lesson {excerpt(key)}; expected one of {list(self._by_key)}")
        return lesson

    def _refuse_if_led(self) -> None:
        if self.led:
            raise Led(LED)

    def start(self, key: str, where: str | None = None) -> dict:
        """Start lesson ``key`` at its set-up (the world paused at its first run's start); ``where``
        is the class lesson's choice (:class:`app.lessons.classwide.ClassLesson`): one world's lesson
        runs in that world alone. :class:`Led` while the class lesson leads this world."""
        lesson = self.check_lesson(key)
        with self._lock:
            self._refuse_if_led()
            return self._start(lesson)

    def _start(self, lesson: Lesson) -> dict:
        with self._lock:
            self.lesson, self.step = lesson, 0
            self.shared, self._unfinished = None, False
            self._counts, self._voters = [0] * len(lesson.choices), {}
            self._runs, self._measures, self._judged = [], [], None
            self.session.set_auto_restart(False)
            self.session.pause()
            self.session.set_speed(lesson.speed)
            self._set_up_run(0)
            self._version += 1
            return self.state()

    def _set_up_run(self, index: int) -> None:
        run = self.lesson.runs[index]
        self.session.set_policy(run.policy)
        snap = self.session.reset(run.start, target_spin=run.target_spin)
        self._runs.append(RunProgress(snap["episode_id"]))

    def advance(self) -> dict:
        """The next step; ValueError with no lesson, or at the reveal while a run is still going
        (:class:`Led` while the class lesson leads this world)."""
        with self._lock:
            self._refuse_if_led()
            return self._advance()

    def runs_done(self) -> bool:
        """Whether every run of the lesson is done."""
        with self._lock:
            return self.lesson is not None and len(self._runs) == len(self.lesson.runs) and self._runs[-1].done

    def _advance(self, *, led: bool = False) -> dict:
        with self._lock:
            if self.lesson is None:
                raise ValueError("no lesson is running; start one first")
            if self.step + 1 == REVEAL and led:
                self._reveal_led()
            elif self.step + 1 == REVEAL:
                if not self.runs_done():
                    snap = self.session.snapshot()
                    raise ValueError(
                        f"run {len(self._runs)} of {len(self.lesson.runs)} is still going (t = {snap['time']:.1f} s); "
                        "reveal once it is done"
                    )
                self._reveal()
            if self.step + 1 >= len(STEPS):
                self.lesson = None
                self._version += 1
                return self.state()
            self.step += 1
            if self.step == RUN:
                self._runs[-1].episode_id = self.session.snapshot()["episode_id"]
                self.session.resume()
            self._version += 1
            return self.state()

    def stop(self) -> dict:
        """End the lesson (the world stays as it is); :class:`Led` while the class lesson leads this world."""
        with self._lock:
            self._refuse_if_led()
            return self._stop()

    def _stop(self) -> dict:
        with self._lock:
            self.lesson = None
            self._version += 1
            return self.state()

    def follow(self, leader: object, key: str, step: int) -> None:
        """Be led by the class lesson ``leader`` (one object per class start): its lesson ``key`` here,
        brought up to step ``step`` (this world's runs start at the run step; at the reveal what is
        not done is left out)."""
        with self._lock:
            if not self.led or self._followed is not leader:
                self.led, self._followed = True, leader
                self._start(self.check_lesson(key))
            while self.lesson is not None and self.step < step:
                self._advance(led=True)

    def follows(self, leader: object) -> bool:
        """Whether this lesson is led by the class lesson ``leader`` now."""
        with self._lock:
            return self.led and self._followed is leader and self.lesson is not None

    def unfollow(self) -> None:
        """The class lesson ended: this world's lesson ends too, and its own controls work again."""
        with self._lock:
            if self.led:
                self.led, self._followed, self.shared = False, None, None
                self._stop()

    def share(self, shared: dict) -> None:
        """What the class was shown at the reveal (see :attr:`shared`)."""
        with self._lock:
            self.shared = shared
            self._version += 1

    def answer(self, choice, voter: Hashable) -> dict:
        """Count ``choice`` (an index of the question's choices) from ``voter`` (a connected tab's
        id: its earlier answer is replaced). ValueError unless the question is being asked and
        ``choice`` is an index in range."""
        with self._lock:
            if self.lesson is None or self.step != PREDICT:
                raise NotAsking("answers are taken only while a lesson asks its question")
            n = len(self.lesson.choices)
            if isinstance(choice, bool) or not isinstance(choice, int) or not 0 <= choice < n:
                raise ValueError(f"choice {excerpt(choice)} is not a choice index from 0 to {n - 1}")
            if voter is None:
                raise ValueError("an answer comes from a connected tab")
            previous = self._voters.get(voter)
            if previous is None and sum(self._counts) >= MAX_ANSWERS:
                raise ValueError(f"this question has taken its {MAX_ANSWERS} answers")
            if previous is not None:
                self._counts[previous] -= 1
            self._voters[voter] = choice
            self._counts[choice] += 1
            self._version += 1
            return self.state()

    def answer_key(self, voter: Hashable) -> str:
        """The key by which a script answers for tab ``voter`` (the same key while the tab stays)."""
        with self._lock:
            for key, owner in self._keys.items():
                if owner == voter:
                    return key
            key = secrets.token_urlsafe(12)
            self._keys[key] = voter
            return key

    def voter_of(self, key) -> Hashable:
        """The tab an answer key answers for; ValueError for a key no connected tab holds."""
        with self._lock:
            voter = self._keys.get(key) if isinstance(key, str) else None
            if voter is None:
                raise ValueError("this answer key belongs to no connected viewer tab (each tab shows its own)")
            return voter

    def forget(self, voter: Hashable) -> None:
        """Tab ``voter`` left: its key stops answering and, while the question is asked, its answer goes."""
        with self._lock:
            self._keys = {k: v for k, v in self._keys.items() if v != voter}
            previous = self._voters.pop(voter, None)
            if previous is not None and self.lesson is not None and self.step == PREDICT:
                self._counts[previous] -= 1
                self._version += 1

    # ----------------------------------------------------------------------------------
    def tick(self) -> None:
        """Drive the runs: follow the episode the instructor may have reset to, push the chaser
        when due, and when a run is done start the next or pause the world after the last."""
        with self._lock:
            if self.lesson is None or self.step != RUN or not self._runs or self._runs[-1].done:
                return
            progress, spec = self._runs[-1], self.lesson.runs[len(self._runs) - 1]
            snap = self.session.snapshot()
            if snap["episode_id"] != progress.episode_id:
                progress.episode_id, progress.push_time = snap["episode_id"], None
            if (
                spec.push_at is not None
                and progress.push_time is None
                and snap["phase"] == "running"
                and snap["time"] >= spec.push_at
            ):
                self.session.push_chaser()
                progress.push_time = snap["time"]
                self._version += 1
            if not self._finished(snap):
                return
            progress.done = True
            self._version += 1
            if len(self._runs) < len(self.lesson.runs):
                self._set_up_run(len(self._runs))
                self.session.resume()
            else:
                self.session.pause()

    def _finished(self, snap: dict) -> bool:
        """Whether the current run is over (ended, or captured, its detumble over, and watched for COAST_S)."""
        if snap["outcome"] is None or snap["phase"] == "detumbling":
            return False
        if snap["outcome"] != "captured" or snap["phase"] == "finished":
            return True
        summary = next((e for e in self.session.episodes() if e["id"] == snap["episode_id"]), None)
        return summary is None or snap["time"] >= summary["capture_time"] + COAST_S

    def _reveal(self) -> None:
        try:
            self._measures = [measure(self.session.episode(r.episode_id), r.push_time) for r in self._runs]
        except KeyError:
            raise ValueError("a run's episode is no longer kept (the history is too short): start again") from None
        self._judged = self.lesson.judge(self._measures)

    def _reveal_led(self) -> None:
        """The class reveals: this world's figures if its runs are done (and kept), else none, and it waits."""
        try:
            if not self.runs_done():
                raise ValueError("not done")
            self._reveal()
        except ValueError:
            self._unfinished, self._measures, self._judged = True, [], None
            self.session.pause()

    def measures(self) -> list[dict] | None:
        """This world's figures from the reveal on, one dict per run (None before, or when its runs were not done)."""
        with self._lock:
            return None if self.step < REVEAL or self._unfinished else list(self._measures)

    # ----------------------------------------------------------------------------------
    def state(self) -> dict:
        """What every tab shows now (JSON-safe): the lesson and step, the step's text, the
        choices, the number of answers (per choice from the reveal on), the runs' progress and,
        from the reveal on, the measured figures and the judged choice."""
        with self._lock:
            lesson = self.lesson
            if lesson is None:
                return {"lesson": None, "lessons": self.catalogue(), "led": self.led}
            step = STEPS[self.step]
            revealed = self.step >= REVEAL
            return json_safe(
                {
                    "lesson": lesson.key,
                    "title": lesson.title,
                    "step": step,
                    "step_index": self.step,
                    "steps": list(STEPS),
                    "text": self.text(),
                    "question": lesson.question,
                    "choices": list(lesson.choices),
                    "answers_total": sum(self._counts),
                    "answers": list(self._counts) if revealed else None,
                    "runs": [
                        {"episode_id": r.episode_id, "push_time": r.push_time, "done": r.done} for r in self._runs
                    ],
                    "runs_total": len(lesson.runs),
                    "measures": self._measures if revealed and not self._unfinished else None,
                    "judged": self._judged if revealed else None,
                    "led": self.led,
                    "runs_done_at_reveal": not self._unfinished if revealed else None,
                    "class_answers": self.shared["answers"] if revealed and self.shared else None,
                    "spread": self.shared["spread"] if revealed and self.shared else None,
                }
            )

    def text(self) -> str:
        """The current step as Markdown (the panel shows it to every tab)."""
        with self._lock:
            lesson = self.lesson
            if lesson is None:
                return ""
            step = STEPS[self.step]
            head = f"### {lesson.title}\n\n**Step {self.step + 1} of {len(STEPS)} · {STEP_TITLES[step]}**\n\n"
            choices = "\n".join(f"- **{LETTERS[i]}.** {c}" for i, c in enumerate(lesson.choices))
            if step == "set_up":
                return head + lesson.set_up
            if step == "predict":
                return f"{head}{lesson.question}\n\n{choices}\n\nAnswers so far: {self._answers_so_far()}."
            if step == "run":
                done = sum(r.done for r in self._runs)
                status = "done: reveal the result" if done == len(lesson.runs) else "running"
                return (
                    f"{head}{lesson.question}\n\n{choices}\n\nRun {min(done + 1, len(lesson.runs))} of "
                    f"{len(lesson.runs)}: {status}. Answers: {self._answers_so_far()}.{self._worlds_line()}"
                )
            if step == "reveal":
                own = UNFINISHED
                if not self._unfinished:
                    own = (
                        f"{lesson.reveal(self._measures)}\n\n"
                        f"**This run bore out {LETTERS[self._judged]}**: {lesson.choices[self._judged]}."
                    )
                return f"{head}{own}\n\n{self._class_lines()}"
            return head + (UNFINISHED if self._unfinished else lesson.explain(self._measures))

    def _answers_so_far(self) -> int:
        """The answers counted so far (a class lesson adds every world's)."""
        return sum(self._counts)

    def _worlds_line(self) -> str:
        """How far the other worlds' runs are (a class lesson's; none here)."""
        return ""

    def _class_lines(self) -> str:
        """The spread over worlds (when the class shared one) and the answers."""
        if self.shared is None:
            return f"The class answered {tally(self._counts)}."
        spread = f"{self.shared['text']}\n\n" if self.shared.get("text") else ""
        return (
            f"{spread}The class answered {tally(self.shared['answers'])} (every world's tabs together; "
            f"this world's: {tally(self._counts)})."
        )
