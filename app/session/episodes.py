"""Episodes of the live session: the phase machine of the current one and the history of
finished ones (with their per-step records, for download and recording).

Phases: :attr:`Phase.RUNNING` (guidance on), :attr:`Phase.DETUMBLING` (captured, and the
policy declares a post-capture phase: its detumble law flies until the combined body is at rest,
:func:`sim.twin.measures.detumble_verdict`), :attr:`Phase.POST_CAPTURE` (captured: no
guidance, the combined body keeps the spin the physics gives it for a while), and
:attr:`Phase.FINISHED` (collided, off the table, timed out, or the post-capture time is over:
the picture is frozen until a reset).
"""

from __future__ import annotations

import math
from collections import deque
from enum import StrEnum

import numpy as np

from app.session.runs import RecordedRun, RunStart
from app.session.telemetry import EpisodeSummary, InitialFields, StepRecord, builtin
from sim.task import Collision, Outcome


class Phase(StrEnum):
    RUNNING = "running"
    DETUMBLING = "detumbling"
    POST_CAPTURE = "post_capture"
    FINISHED = "finished"

    @property
    def flying(self) -> bool:
        """The physics advances (the guidance acts only while :attr:`RUNNING`)."""
        return self is not Phase.FINISHED


class Episode:
    """One episode's bookkeeping: its identity, phase, records and summary.

    ``label`` is the start's name (``random``, ``ic1``..``ic3``, or ``custom``); ``fields`` the
    explicit start, if any; ``policy`` the policy's name at the reset; ``start`` how the world
    was started (the recorded run, :attr:`run`, begins there).
    """

    def __init__(
        self,
        episode_id: int,
        label: str,
        seed: int | None,
        policy: str,
        fields: InitialFields | None,
        start: RunStart | None = None,
    ):
        self.id = episode_id
        self.phase = Phase.RUNNING
        self.records: list[StepRecord] = []
        """Every control step so far (it keeps growing through the post-capture time)."""
        self.run = RecordedRun(start or RunStart(label, None, seed))
        """The start and the command of every guidance step so far (:mod:`app.session.runs`)."""
        self.detumble_steps = 0
        """Post-capture guidance steps flown so far."""
        self.fuel_at_capture: float | None = None
        """Thruster impulse spent when a detumble began [N s]; None: no detumble phase."""
        self.hold_from = math.inf
        """Simulated time from which the post-capture time counts [s] (the capture, or the end of the detumble)."""
        self.perturbations = 0
        self.perturbation_log: list[dict] = []
        """Each perturbation of the episode as queued: {kind, time [s], ...} (for :mod:`app.session.failure`)."""
        self.finished_at = math.inf
        """Wall time [s, time.monotonic()] at which the episode froze; inf while it flies."""
        self.summary: EpisodeSummary = {
            "id": episode_id,
            "initial_condition": label,
            "seed": seed,
            "policy": policy,
            "initial_fields": fields,
            "outcome": None,
            "detail": "",
            "duration": 0.0,
            "steps": 0,
            "episode_return": 0.0,
            "return_terms": None,
            "fuel": None,
            "capture_time": None,
            "post_capture_rate_predicted": None,
            "post_capture_rate_measured": None,
            "rest_time": None,
            "detumble_fuel": None,
            "perturbations": 0,
            "why": None,
        }

    @property
    def control_steps(self) -> int:
        return len(self.records)

    @property
    def seed(self) -> int | None:
        return self.summary["seed"]

    @property
    def label(self) -> str:
        return self.summary["initial_condition"]

    def add(self, record: StepRecord) -> None:
        """Append a control step's record; after a capture, update the measured spin (their mean)."""
        self.records.append(record)
        if self.phase is Phase.POST_CAPTURE and self.fuel_at_capture is None:  # the spin the physics gives
            measured = [r["measured_spin"] for r in self.records if r["measured_spin"] is not None]
            if measured:
                self.summary["post_capture_rate_measured"] = float(np.mean(measured))

    def end(self, info: dict, telemetry: dict, now: float) -> None:
        """The task ended (``info`` of the twin's transition): fill the summary; a capture
        continues in :attr:`Phase.POST_CAPTURE`, anything else freezes at wall time ``now``."""
        capture = telemetry["capture"]
        self.summary.update(
            outcome=Outcome(info["outcome"]).label,
            detail=Collision(info["collision"]).name.lower().replace("_", " ") if info["collision"] else "",
            duration=telemetry["state"]["time"],
            steps=info["episode_length"],
            episode_return=info["episode_return"],
            return_terms=telemetry["episode"]["return_terms"],
            fuel=telemetry["fuel"],
            capture_time=capture["time"] if capture else None,
            post_capture_rate_predicted=capture["predicted_rate"] if capture else None,
            post_capture_rate_measured=telemetry["post_capture_rate"]["measured"],
            perturbations=self.perturbations,
        )
        if capture:
            self.phase = Phase.POST_CAPTURE
            self.hold_from = capture["time"]
        else:
            self.freeze(now)

    def start_detumble(self, fuel: float) -> None:
        """The policy flies its post-capture phase from now (``fuel``: thruster impulse so far [N s])."""
        self.phase = Phase.DETUMBLING
        self.fuel_at_capture = fuel

    def end_detumble(self, rest_time: float, fuel: float, now: float) -> None:
        """The detumble is over at simulated time ``now`` [s]: ``rest_time`` from capture [s] (NaN:
        not at rest in time, or released), ``fuel`` the thruster impulse so far [N s]; the
        combined body is then shown for the post-capture time."""
        self.summary.update(
            rest_time=None if math.isnan(rest_time) else rest_time, detumble_fuel=fuel - self.fuel_at_capture
        )
        self.phase = Phase.POST_CAPTURE
        self.hold_from = now

    def freeze(self, now: float) -> None:
        """Stop the physics (the post-capture time is over, or the task ended without a capture)."""
        self.phase = Phase.FINISHED
        self.finished_at = now


class EpisodeHistory:
    """The last ``limit`` finished episodes (oldest dropped first), with their records."""

    def __init__(self, limit: int):
        if isinstance(limit, bool) or int(limit) != limit or limit < 1:
            raise ValueError(f"history_limit must be a positive integer, got {limit!r}")
        self._episodes: deque[Episode] = deque(maxlen=int(limit))

    def add(self, episode: Episode) -> None:
        self._episodes.append(episode)

    def summaries(self) -> list[EpisodeSummary]:
        """Copies of the kept summaries, oldest first."""
        return [builtin(e.summary) for e in self._episodes]

    def get(self, episode_id: int) -> Episode:
        """The kept episode ``episode_id``; KeyError when it is not (or no longer) kept."""
        for episode in self._episodes:
            if episode.id == episode_id:
                return episode
        raise KeyError(f"no finished episode {episode_id!r} is kept")

    def __len__(self) -> int:
        return len(self._episodes)
