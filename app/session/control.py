"""The episode in flight and its control step: observe, ask the guidance, hand the command to
the twin, advance the physics in whole sub-steps, judge, record, and queue the events.

:class:`ControlStep` knows nothing of threads, locks or wall time: the live session calls
:meth:`ControlStep.advance` under its lock with the sub-steps the pacing clock owes
(:mod:`app.session.pacing`), and a test can call it directly on a real
:class:`sim.twin.TwinWorld`. Events go to ``emit`` (the session's
:meth:`app.session.events.EventBus.emit`, which only queues).

One guidance step (0.2 s, :data:`sim.params.CONTROL_DT`) is begun at each boundary: while the
episode runs, the policy acts on the twin's observation; while a capture is being detumbled
(a policy with a post-capture phase), its detumble law acts until
:func:`sim.twin.measures.detumble_verdict` gives a verdict; otherwise zeros. At the step's end
the twin's transition is judged: a record is kept and queued (``step``), and an ending of the
task fills the episode's summary, keeps it in the history and queues ``episode_end``. A ghost
run (:mod:`app.session.ghost`) is advanced in step; a ghost that fails is dropped, never the
live world.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from app.session.episodes import Episode, EpisodeHistory, Phase
from app.session.failure import why_it_failed
from app.session.ghost import GhostRun
from app.session.guidance import Guidance
from app.session.runs import ACT, POST_CAPTURE, RunStart, guidance_step
from app.session.telemetry import Event, builtin, step_record
from sim import params as P
from sim.twin import TwinWorld
from sim.twin.measures import detumble_verdict, fuel_spent

log = logging.getLogger(__name__)


class ControlStep:
    """The world, its guidance and the episode flown in it (see the module docstring).

    ``history``: where finished episodes are kept; ``emit``: queues an event."""

    def __init__(self, world: TwinWorld, guidance: Guidance, history: EpisodeHistory, emit: Callable[[Event], None]):
        self.world = world
        self.guidance = guidance
        self.history = history
        self._emit = emit
        self.episode = Episode(0, "ic1", None, guidance.name, None)
        self.action = np.zeros(len(P.ACTION_BOUNDS))
        """The command of the guidance step in progress (6,) [m/s^2, rad/s^2]."""
        self.tracking: tuple[np.ndarray, np.ndarray] | None = None
        """The last guidance step's (desired, achieved) accelerations, or None before one."""
        self.ghost: GhostRun | None = None
        self.substeps_left = 0
        """Physics sub-steps until the current guidance step ends (0: a new one is due)."""

    @property
    def substep(self) -> float:
        """The physics sub-step [s]."""
        return self.world.config.substep

    def begin_episode(self, episode: Episode) -> None:
        """Fly ``episode`` from now (the world was just reset to its start); drops the ghost."""
        self.episode = episode
        self.action = np.zeros(len(P.ACTION_BOUNDS))
        self.tracking = None
        self.ghost = None
        self.substeps_left = 0

    def advance(self, n: int) -> float:
        """Run up to ``n`` physics sub-steps, beginning a guidance step at each 0.2 s boundary
        (fewer once the episode is finished). Returns the simulated time advanced [s]."""
        done = 0
        while done < n and self.episode.phase.flying:
            if self.substeps_left == 0:
                self._begin()
            k = min(n - done, self.substeps_left)
            transition = self.world.advance(k * self.substep)
            self._ghost_call(GhostRun.advance, k * self.substep)
            done += k
            self.substeps_left -= k
            if self.substeps_left == 0:
                if transition is None:
                    raise RuntimeError("the twin did not finish its guidance step at the 0.2 s boundary")
                self._end(transition)
        return done * self.substep

    def finish_step(self) -> None:
        """Advance to the end of the guidance step in progress, or of the next one."""
        self.advance(self.substeps_left or self.world.config.substeps_per_step)

    def hold_over(self, post_capture_s: float) -> bool:
        """The combined body has been shown for ``post_capture_s`` simulated seconds after a capture."""
        episode = self.episode
        return episode.phase is Phase.POST_CAPTURE and self.world.time - episode.hold_from >= post_capture_s

    def ghost_from(self, episode_id: int, guidance: str) -> tuple[GhostRun, RunStart]:
        """A ghost flying ``guidance`` from kept episode ``episode_id``'s start, and that start (KeyError, ValueError)."""
        kept = self.history.get(episode_id)
        run = kept.run.copy()
        ghost = GhostRun(run, guidance, episode_id, self.world.config, self.world.realism, kept.perturbations)
        return ghost, run.start

    def perturbed(self, kind: str, **details) -> None:
        """Count a perturbation of the episode and queue its event."""
        self.episode.perturbations += 1
        self.episode.perturbation_log.append({"kind": kind, "time": self.world.time, **details})
        self._emit({"type": "perturbation", "kind": kind, "time": self.world.time, **details})

    def detumble_state(self) -> dict | None:
        """The detumble phase's progress (None for an episode without one)."""
        episode = self.episode
        if episode.fuel_at_capture is None:
            return None
        active = episode.phase is Phase.DETUMBLING
        return {
            "active": active,
            "elapsed": episode.detumble_steps * P.CONTROL_DT,
            "rest_time": episode.summary["rest_time"],
            "fuel": fuel_spent(self.world) - episode.fuel_at_capture if active else episode.summary["detumble_fuel"],
        }

    # ----------------------------------------------------------------------------------
    def _begin(self) -> None:
        """Observe and ask the guidance for this step's command; the twin takes it."""
        episode, world = self.episode, self.world
        self.action = np.zeros(len(P.ACTION_BOUNDS))
        step = None
        if episode.phase is Phase.RUNNING:
            self.action = self.guidance.act(world.observation(), world.act)
            step = guidance_step(ACT, self.action)
        elif episode.phase is Phase.DETUMBLING and self._detumble_goes_on():
            effort = self.guidance.act_post_capture(world.observation(), world.act_post_capture)
            if effort is None:  # the policy now flying has no post-capture phase (or failed)
                episode.end_detumble(math.nan, fuel_spent(world), world.time)
            else:
                step = guidance_step(POST_CAPTURE, effort)
                episode.detumble_steps += 1
        if step is None:  # captured: no (more) guidance
            world.act(self.action)
            step = guidance_step(ACT, self.action)
        episode.run.steps.append(step)
        self._ghost_call(GhostRun.begin_step)
        self.substeps_left = world.config.substeps_per_step

    def _detumble_goes_on(self) -> bool:
        """Whether the detumble continues for another step; else record its end."""
        verdict = detumble_verdict(self.world, self.episode.detumble_steps)
        if verdict is not None:
            self.episode.end_detumble(verdict, fuel_spent(self.world), self.world.time)
        return verdict is None

    def _ghost_call(self, method, *args) -> None:
        """``method(ghost, *args)`` on the ghost run if there is one; a ghost that fails is dropped
        (logged; the snapshot's ``ghost`` becomes None), never the live world."""
        if self.ghost is None:
            return
        try:
            method(self.ghost, *args)
        except Exception:
            log.exception("ghost run failed; dropping it")
            self.ghost = None

    def _end(self, transition) -> None:
        """Judge the step's transition: record it, and end the task if it ended."""
        _, reward, terminated, truncated, info = transition
        episode = self.episode
        telemetry = self.world.telemetry()
        record = step_record(
            episode.id,
            episode.control_steps + 1,
            episode.phase.value,
            telemetry,
            self.action,
            reward,
            episode.perturbations,
        )
        episode.add(record)
        self.tracking = (info["desired_acceleration"], info["achieved_acceleration"])
        self._emit({"type": "step", "record": record})
        if episode.phase is Phase.RUNNING and (terminated or truncated):
            episode.end(info, telemetry, time.monotonic())
            episode.summary["why"] = why_it_failed(
                episode.summary, info, telemetry, episode.records, episode.perturbation_log
            )
            if episode.phase is Phase.POST_CAPTURE and self.guidance.policy.post_capture is not None:
                episode.start_detumble(fuel_spent(self.world))
            self.history.add(episode)
            self._emit({"type": "episode_end", "episode": builtin(episode.summary)})
