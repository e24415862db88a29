"""The live playground session: one pymunk world flown by a policy in real time, shared by
every browser tab and by the web API.

:class:`LiveSession` is a facade with one lock over collaborators with one job each: the
episode in flight and its control step (:mod:`app.session.control`), real-time pacing
(:mod:`app.session.pacing`) and the thread (:mod:`app.session.loop`), starts
(:mod:`app.session.starts`), perturbations (:mod:`app.session.perturbations`), the read views
(:mod:`app.session.snapshot`), the ghost run (:mod:`app.session.ghost`), the episode history, the
events and the leaderboard. Every public method takes the one lock, so GUI callbacks, the web
API and the loop never interleave inside the world; mutating methods raise ``ValueError`` naming
a bad value, and nothing invalid reaches the physics. The policy acts at 5 Hz (0.2 s control
steps, as in training); the walk of one control step is told in ``docs/architecture.md``.

After a capture the combined body is shown for ``post_capture_s`` simulated seconds (after the
detumble of a policy that has one, :mod:`app.session.control`); with ``auto_restart`` a new
episode starts after that, or ``restart_delay_s`` wall seconds after any other ending.
Listeners (:meth:`LiveSession.subscribe`) receive the events of :data:`app.session.telemetry.Event`
in the thread that caused them, after the lock is released.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping

import numpy as np

from app.session.control import ControlStep
from app.session.episodes import EpisodeHistory, Phase
from app.session.events import EventBus, Listener
from app.session.frame import SceneFrame
from app.session.ghost import GhostFrame, check_guidance
from app.session.guidance import DEFAULT_POLICY, LAB_POLICY, Guidance
from app.session.limits import DEMO_START, HISTORY_LIMIT
from app.session.loop import FRAME_PERIOD, RealTimeLoop
from app.session.manual import ManualGuidance, ManualSpeed
from app.session.pacing import PacingClock, checked_speed
from app.session.perturbations import Perturbations
from app.session.runs import RecordedRun
from app.session.score import Leaderboard
from app.session.settings import RunSettings, flag
from app.session.snapshot import RELEASED, SnapshotBuilder
from app.session.starts import Starts, checked_spin, checked_start_name
from app.session.telemetry import EpisodeSummary, EpisodeTelemetry, Snapshot, StepRecord, builtin
from sim.realism import Realism, configured_realism
from sim.twin import TwinConfig, TwinWorld
from sim.validation import finite_scalar

__all__ = ["FRAME_PERIOD", "RELEASED", "LiveSession"]


class LiveSession:
    """One live world, its policy and its real-time loop (see the module docstring).

    Parameters
    ----------
    policy: a name of the catalogue or a weights file (:class:`app.session.guidance.Guidance`).
    initial_condition: one of :data:`app.session.limits.INITIAL_CONDITIONS` for the first and later episodes.
    seed: seed of the first Table 3 draw (later random episodes draw fresh seeds, recorded).
    speed: simulated seconds per wall second, within :data:`app.session.limits.SPEED_RANGE`.
    auto_restart, post_capture_s, restart_delay_s: :class:`app.session.settings.RunSettings`.
    history_limit: finished episodes kept (oldest dropped).
    world_options: keyword arguments for :class:`sim.twin.TwinWorld`.
    lab_policy: the policy that flies in place of ``d4pg`` under a lab condition, where it is in the
        catalogue (:data:`app.session.guidance.LAB_POLICY`; None: never swap).
    """

    def __init__(
        self,
        policy: str = DEFAULT_POLICY,
        *,
        initial_condition: str = DEMO_START,
        seed: int | None = None,
        speed: float = 1.0,
        auto_restart: bool = False,
        history_limit: int = HISTORY_LIMIT,
        post_capture_s: float = 10.0,
        restart_delay_s: float = 3.0,
        world_options: Mapping | None = None,
        lab_policy: str | None = LAB_POLICY,
    ):
        self.lock = threading.RLock()
        """The session lock; hold it to read several values consistently."""
        self._settings = RunSettings(
            auto_restart=flag("auto_restart", auto_restart),
            post_capture_s=finite_scalar("post_capture_s", post_capture_s),
            restart_delay_s=finite_scalar("restart_delay_s", restart_delay_s),
        )
        self._events = EventBus()
        self._world = TwinWorld(**dict(world_options or {}))
        self._clock = PacingClock(self._world.config.substep, speed)
        self._manual_speed = ManualSpeed()
        self._control = ControlStep(
            self._world, Guidance(policy, lab_policy), EpisodeHistory(history_limit), self._events.emit
        )
        self._guidance = self._control.guidance
        self._gain_before_lab: float | None = None
        """The tracking gain flown before the lab policy swapped in with its own (None: not swapped in)."""
        self._starts = Starts()
        self._perturb = Perturbations(self._control, self._events.emit)
        self._view = SnapshotBuilder(self._control, self._clock, self._settings, self._starts, self._perturb.drag)
        self._loop = RealTimeLoop(self.lock, self._tick, self._failed, self._events.flush)
        self._mutate(self._reset_locked, initial_condition, seed)
        self._events.discard()  # nobody listens yet
        self.leaderboard = Leaderboard(self)
        """The manual runs since the start, beside the learned policy's (:mod:`app.session.score`)."""

    # ----------------------------------------------------------------------------------
    # lifecycle
    def start(self) -> LiveSession:
        """Start the real-time thread (idempotent)."""
        self._loop.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the real-time thread and wait for it."""
        self._loop.stop(timeout)
        self.leaderboard.close()

    @property
    def drag_force_limit(self) -> float:
        """Largest force a mouse drag's spring applies [N] (the twin's grab cap)."""
        return float(self._world.config.drag_max_force)

    @property
    def running(self) -> bool:
        """The real-time thread is alive."""
        return self._loop.running

    def __enter__(self) -> LiveSession:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ----------------------------------------------------------------------------------
    # events
    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(event)`` for every event (:data:`app.session.telemetry.Event`); returns an
        unsubscribe function. Listeners must return quickly; one that raises is logged."""
        return self._events.subscribe(listener)

    def _changed(self, **changes) -> None:
        self._events.emit({"type": "settings", "changes": changes})

    def _mutate(self, fn, *args):
        """Run ``fn(*args)`` under the lock, then deliver the events it queued."""
        try:
            with self.lock:
                return fn(*args)
        finally:
            self._events.flush()

    # ----------------------------------------------------------------------------------
    # the real-time loop
    def _failed(self, exc: Exception) -> None:
        """The loop's tick raised: pause the world and say so."""
        self._settings.paused = True
        self._guidance.notice = f"The live loop stopped on an error and paused: {exc}"

    def _tick(self, elapsed: float, now: float) -> None:
        """One loop iteration: advance what the clock owes for ``elapsed`` wall seconds, restart if due."""
        settings, episode = self._settings, self._control.episode
        if settings.paused:
            return
        if episode.phase is Phase.FINISHED:
            if settings.auto_restart and now >= episode.finished_at + settings.restart_delay_s:
                self._reset_locked(None, None)
            return
        simulated = self._control.advance(self._clock.owed(elapsed))
        self._clock.measure(elapsed, simulated)
        if self._control.hold_over(settings.post_capture_s):
            if settings.auto_restart:
                self._reset_locked(None, None)
            else:
                episode.freeze(now)  # hold the picture: the twin is not meant for long post-capture runs

    # ----------------------------------------------------------------------------------
    # episodes
    def reset(self, initial_condition=None, seed: int | None = None, target_spin: float | None = None) -> Snapshot:
        """Start a new episode (the unfinished one is dropped); returns the new :meth:`snapshot`.

        ``initial_condition`` and ``seed``: :meth:`app.session.starts.Starts.resolve` (None: the current
        choice; a name also becomes the choice of auto-restarts); ``target_spin`` [rad/s]: start the
        target at this spin instead of the start's own (within +/-:data:`app.session.limits.TARGET_SPIN_LIMIT`)."""
        rate = None if target_spin is None else checked_spin(target_spin)
        self._mutate(self._reset_locked, initial_condition, seed, rate)
        return self.snapshot()

    def _reset_locked(self, initial_condition, seed, target_spin: float | None = None) -> None:
        episode = self._starts.begin(self._world, initial_condition, seed, target_spin, self._guidance.name)
        self._control.begin_episode(episode)
        self._clock.restart()
        self._perturb.drag.clear()
        self._guidance.manual.clear()
        self._events.emit(
            {"type": "reset", "episode_id": episode.id, "initial_condition": episode.label, "seed": episode.seed}
        )

    def set_initial_condition(self, name: str) -> None:
        """Choose the start of later resets and auto-restarts (a name of :data:`app.session.limits.INITIAL_CONDITIONS`)."""
        checked_start_name(name)
        with self.lock:
            self._starts.choice = name

    # ----------------------------------------------------------------------------------
    # run controls
    def set_paused(self, paused: bool) -> None:
        """Pause or resume the real-time loop."""
        value = flag("paused", paused)

        def apply():
            self._settings.paused = value
            self._changed(paused=value)

        self._mutate(apply)

    def pause(self) -> None:
        self.set_paused(True)

    def resume(self) -> None:
        self.set_paused(False)

    def step_once(self) -> StepRecord:
        """Pause, then advance to the end of the next 0.2 s guidance step; returns its record (ValueError once finished)."""

        def apply():
            episode = self._control.episode
            if episode.phase is Phase.FINISHED:
                raise ValueError(f"episode {episode.id} is over ({episode.summary['outcome']}); reset first")
            if not self._settings.paused:
                self._settings.paused = True
                self._changed(paused=True)
            before = episode.control_steps
            self._control.finish_step()
            if episode.control_steps == before:  # the episode ended inside the step
                raise ValueError(f"episode {episode.id} is over; reset first")
            return dict(episode.records[-1])

        return self._mutate(apply)

    def set_speed(self, speed: float) -> None:
        """Simulated seconds per wall second, within :data:`app.session.limits.SPEED_RANGE`."""
        x = checked_speed(speed)

        def apply():
            self._changed(speed=self._clock.set_speed(x))

        self._mutate(apply)

    def set_auto_restart(self, enabled: bool) -> None:
        """Start a new episode by itself after one ends."""
        value = flag("auto_restart", enabled)

        def apply():
            self._settings.auto_restart = value
            if self._control.episode.phase is Phase.FINISHED:
                self._control.episode.finished_at = time.monotonic()  # show it for the restart delay from now
            self._changed(auto_restart=value)

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # policy
    def policy_names(self) -> list[str]:
        """The policies a tab or an API call may choose (:meth:`app.session.guidance.Guidance.names`)."""
        return self._guidance.names()

    @property
    def commanded(self) -> np.ndarray:
        """The desired accelerations (6,) of the guidance step in progress (a cheap read of the snapshot's ``last_action``)."""
        with self.lock:
            return self._control.action.copy()

    @property
    def manual(self) -> ManualGuidance:
        """The manual command state (:mod:`app.session.manual`); it takes commands while ``manual`` flies."""
        return self._guidance.manual

    def check_policy(self, name) -> str:
        """``name`` if :meth:`set_policy` accepts it, else ValueError listing the allowed names."""
        return self._guidance.check(name)

    def set_policy(self, name: str) -> None:
        """Fly ``name`` (one of :meth:`policy_names`) from the next guidance step."""
        self._guidance.check(name)

        def apply():  # a person flies in slow motion by default; the speed before comes back after
            speed = self._manual_speed.switch(self._clock, self._guidance.name, name)
            self._guidance.select(name)
            self._changed(policy=name, **({} if speed is None else {"speed": speed}))

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # recorded runs and the ghost run ("Replay beside")
    def recorded_run(self, episode_id: int) -> RecordedRun:
        """The start and commands of episode ``episode_id`` (kept or current; a copy), else KeyError."""
        with self.lock:
            current = self._control.episode
            episode = current if episode_id == current.id else self._control.history.get(episode_id)
            return episode.run.copy()

    @staticmethod
    def check_ghost_guidance(name) -> str:
        """``name`` if a ghost can fly it (:data:`app.session.ghost.GHOST_GUIDANCE`), else ValueError naming it."""
        return check_guidance(name)

    def start_ghost(self, episode_id: int, guidance: str) -> Snapshot:
        """Replay beside: a new live episode from finished episode ``episode_id``'s start, and a
        ghost flying ``guidance`` (:data:`app.session.ghost.GHOST_GUIDANCE`) from the same start, in step.
        KeyError for an episode not kept; ValueError (nothing changed) for an unknown guidance or
        a policy that cannot be loaded. The next reset clears the ghost."""
        check_guidance(guidance)

        def apply():
            ghost, start = self._control.ghost_from(episode_id, guidance)
            self._reset_locked(
                start.initial_conditions if start.label == "custom" else start.label, start.seed, start.target_spin
            )
            self._control.ghost = ghost
            self._changed(ghost=guidance)

        self._mutate(apply)
        return self.snapshot()

    def clear_ghost(self) -> None:
        """Remove the ghost run (nothing happens without one)."""

        def apply():
            self._control.ghost = None
            self._changed(ghost=None)

        self._mutate(apply)

    def ghost_frame(self) -> GhostFrame | None:
        """The ghost's bodies now, for drawing, or None without a ghost."""
        with self.lock:
            ghost = self._control.ghost
            return None if ghost is None else ghost.frame()

    # ----------------------------------------------------------------------------------
    # the lab's imperfections (sim.realism)
    def set_realism(self, bundle: str | None = None, changes: Mapping | None = None) -> Realism:
        """Switch the twin's evaluation condition live: ``bundle`` (default: the present one) with
        ``changes`` to its levels (:func:`sim.realism.configured_realism`); returns the condition flown.
        Where a lab policy ships, ``d4pg`` gives way to it when a lab condition comes on and back
        again under ``ideal`` (:meth:`app.session.guidance.Guidance.follow`). While it flies so, the
        controller flies as its card says, where it does (:attr:`~app.session.guidance.Guidance.lab_flight`): its
        tracking feedback from the swap on (the gain before comes back with ``ideal`` unless someone
        changed it meanwhile), and its plume avoidance in every bundle chosen (unless ``changes`` set one)."""

        def apply():
            guidance = self._guidance
            condition = configured_realism(self._world.realism, bundle, changes)
            # the policy first: one that cannot load changes nothing
            swapped = guidance.follow(self._world.realism.name, condition.name)
            flight = guidance.lab_flight if guidance.lab_swapped else None
            if flight is not None and bundle is not None and "plume_avoidance" not in (changes or {}):
                condition = flight.realism(condition)
            self._world.set_realism(condition)
            gain = self._follow_lab_gain() if swapped else {}
            self._changed(realism=condition.name, **({"policy": guidance.name} if swapped else {}), **gain)
            return condition

        return self._mutate(apply)

    def _follow_lab_gain(self) -> dict:
        """The tracking gain as the lab policy just swapped in (or out) wants it; the change event's entries."""
        flight, world = self._guidance.lab_flight, self._world
        if flight is None:
            return {}
        before = world.tracking_gain
        if self._guidance.lab_swapped:
            self._gain_before_lab = world.tracking_gain
            world.set_tracking_gain(flight.tracking_gain)
        elif self._gain_before_lab is not None:
            if world.tracking_gain == flight.tracking_gain:  # nobody changed it meanwhile
                world.set_tracking_gain(self._gain_before_lab)
            self._gain_before_lab = None
        return {} if world.tracking_gain == before else {"tracking_gain": world.tracking_gain}

    def set_tracking_gain(self, gain) -> float:
        """Fly the controller's tracking feedback ``gain`` (k in [0, 1]; 0 is the paper's controller;
        ``docs/realism.md``) from the next guidance step; ValueError naming ``tracking_gain``, nothing
        changed, for a bad value. Returns the gain flown."""

        def apply():
            self._world.set_tracking_gain(gain)
            self._changed(tracking_gain=self._world.tracking_gain)
            return self._world.tracking_gain

        return self._mutate(apply)

    @property
    def tracking_gain(self) -> float:
        """The controller's tracking feedback k flown now."""
        with self.lock:
            return self._world.tracking_gain

    @property
    def config(self) -> TwinConfig:
        """The live twin's physics settings (fixed for the session, but for ``tracking_gain``: :meth:`set_tracking_gain`)."""
        return self._world.config

    @property
    def realism(self) -> Realism:
        """The twin's evaluation condition now."""
        with self.lock:
            return self._world.realism

    def lab_readout(self) -> dict:
        """The lab physics now (:meth:`sim.twin.TwinWorld.lab_readout`) plus the last guidance step's
        ``desired_acceleration`` and ``achieved_acceleration`` (6,) [m/s^2, rad/s^2] (None before one)."""
        with self.lock:
            return self._view.lab_readout()

    def jets(self) -> dict:
        """The thrusters open now and the plume settings (:meth:`sim.twin.TwinWorld.jets`), for drawing them."""
        with self.lock:
            return self._view.jets()

    # ----------------------------------------------------------------------------------
    # perturbations (:mod:`app.session.perturbations`; ValueError naming a bad value, world unchanged)
    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin [rad/s], within +/-:data:`app.session.limits.TARGET_SPIN_LIMIT`; refused once captured."""
        self._mutate(self._perturb.set_target_spin, rad_s)

    def push_chaser(self) -> None:
        """The paper's perturbation experiment 1: the chaser base gets :data:`sim.params.PUSH_DELTA_V`."""
        self._mutate(self._perturb.push_chaser)

    def stop_target_spin(self) -> None:
        """The paper's experiment 2: stop the target, turned by :data:`sim.params.TARGET_TURN` (refused once captured)."""
        self._mutate(self._perturb.stop_target_spin)

    def release_capture(self) -> None:
        """Open the pin joint and the arm locks (ValueError when nothing is captured)."""
        self._mutate(self._perturb.release_capture)

    def grab(self, body: str, point) -> None:
        """Pull ``body`` (one of ``BODY_NAMES``) at ``point`` (x, y) [m] with the twin's force-capped spring."""
        self._mutate(self._perturb.grab, body, point)

    def drag_to(self, point) -> None:
        """Move the spring's free end to ``point`` (x, y) [m] on the table (ValueError if nothing is grabbed)."""
        self._mutate(self._perturb.drag_to, point)

    def release_grab(self) -> bool:
        """Let go of the pulled body; returns whether anything was grabbed."""
        return self._mutate(self._perturb.release_grab)

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Move ``assembly`` (``"chaser"`` with its arm, or ``"target"``) rigidly to base pose (x, y) [m],
        ``angle`` [rad]; refused off the table or overlapping the other body."""
        self._mutate(self._perturb.set_pose, assembly, x, y, angle)

    def apply_impulse(self, body: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body`` at ``point`` (2,) [m] (default: its centre of mass)."""
        self._mutate(self._perturb.apply_impulse, body, impulse, point)

    # ----------------------------------------------------------------------------------
    # reading (:mod:`app.session.snapshot`)
    def generalised_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q (6,), qd (6,), target_pose (3,), target_vel (3,))`` measured from the twin's bodies now."""
        with self.lock:
            return self._world.generalised_state()

    @property
    def time(self) -> float:
        """Simulated time since the episode's reset [s]."""
        with self.lock:
            return self._world.time

    def frame(self) -> SceneFrame:
        """The state to draw now (a copy)."""
        with self.lock:
            return self._view.frame()

    def snapshot(self) -> Snapshot:
        """Everything the readouts show, as plain data (:class:`app.session.telemetry.Snapshot`; SI units, radians)."""
        with self.lock:
            return self._view.snapshot()

    def records(self) -> list[StepRecord]:
        """The current episode's per-control-step records (:class:`app.session.telemetry.StepRecord`, copies), oldest first."""
        with self.lock:
            return [dict(r) for r in self._control.episode.records]

    def episodes(self) -> list[EpisodeSummary]:
        """Summaries of the finished episodes kept (:class:`app.session.telemetry.EpisodeSummary`), oldest first."""
        with self.lock:
            return self._control.history.summaries()

    def current_episode(self) -> EpisodeTelemetry:
        """The current episode's summary so far and its records (copies)."""
        with self.lock:
            episode = self._control.episode
            return {"episode": builtin(episode.summary), "records": [dict(r) for r in episode.records]}

    def episode(self, episode_id: int) -> EpisodeTelemetry:
        """One finished episode's summary and records (copies); KeyError for an id not kept."""
        with self.lock:
            kept = self._control.history.get(episode_id)
            return {"episode": builtin(kept.summary), "records": [dict(r) for r in kept.records]}
