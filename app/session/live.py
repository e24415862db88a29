"""The live playground session: one pymunk world flown by a policy in real time, shared by
every browser tab and by the web API.

:class:`LiveSession` owns the world (:class:`sim.twin.TwinWorld`), the guidance
(:class:`app.session.guidance.Guidance`), the current episode and the history of finished ones
(:mod:`app.session.episodes`), and a real-time thread. Every public method takes the session's one
lock, so GUI callbacks, the web API and the loop never interleave inside the world. Mutating
methods validate their input first and raise ``ValueError`` naming the bad value; nothing
invalid reaches the physics.

Timing: the policy acts at 5 Hz (one action per 0.2 s control step, as in training); the
loop advances the physics in slices of whole physics sub-steps so the picture moves smoothly,
``speed`` simulated seconds per wall second (:data:`app.session.limits.SPEED_RANGE`). The walk of
one control step, from the policy to the scene, is told in ``docs/architecture.md``.

After a capture, a policy that declares a post-capture phase (``policy.post_capture``, the
classical guidance) goes on flying its detumble law until the combined body is at rest, as
:func:`policies.evaluation.evaluate.detumble` does in the twin (phase ``detumbling``); the learned policy
stops at capture. Then the combined body is shown for ``post_capture_s`` simulated seconds; with
``auto_restart`` a new episode starts after that, or ``restart_delay_s`` wall seconds after any
other ending.

Every episode records its start and each guidance step's command (:mod:`app.session.runs`), and a
ghost run (:mod:`app.session.ghost`) can fly another guidance from a finished episode's start beside
the live world, in step with it.

Listeners (:meth:`LiveSession.subscribe`) receive the events of :data:`app.session.telemetry.Event`
in the thread that caused them, after the lock is released.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping

import numpy as np

from app.session.episodes import Episode, EpisodeHistory, Phase
from app.session.events import EventBus, Listener
from app.session.frame import SceneFrame
from app.session.ghost import GhostFrame, GhostRun, check_guidance
from app.session.guidance import DEFAULT_POLICY, Guidance
from app.session.limits import (
    DEMO_START,
    EASY_START,
    EASY_START_FIELDS,
    HISTORY_LIMIT,
    INITIAL_CONDITIONS,
    MAX_SEED,
    SPEED_RANGE,
    TARGET_SPIN_LIMIT,
    excerpt,
)
from app.session.manual import MANUAL, MANUAL_SPEED, ManualGuidance
from app.session.runs import ACT, POST_CAPTURE, RecordedRun, RunStart, guidance_step
from app.session.score import Leaderboard
from app.session.telemetry import EpisodeSummary, EpisodeTelemetry, Event, Snapshot, StepRecord, builtin, step_record
from sim import params as P
from sim.initial_conditions import InitialConditions
from sim.kinematics import rotate
from sim.momentum import angular_momentum, linear_momentum
from sim.realism import Realism, configured_realism
from sim.twin import ASSEMBLIES, TwinConfig, TwinWorld
from sim.twin.measures import detumble_verdict, fuel_spent
from sim.twin.scene import BODY_NAMES
from sim.validation import finite_scalar

log = logging.getLogger(__name__)

FRAME_PERIOD = 1.0 / 60.0
"""Wall period of the real-time loop [s]."""
MAX_FRAME_WALL = 0.1
"""Longest wall interval one loop iteration catches up on [s]; longer stalls slow the sim down."""
REALTIME_WINDOW = 60
"""Loop iterations over which the achieved speed is measured (about one second)."""
RELEASED = "released"
"""The status once a capture was released: two free bodies, drifting on with the velocity they shared."""


class DragLine:
    """Where a mouse drag's spring is drawn: the grab point, fixed in the pulled body's frame,
    and the pointer, both in the table frame [m]."""

    def __init__(self):
        self.body: str | None = None
        self.local = np.zeros(2)
        self.pointer = np.zeros(2)

    def start(self, body: str, pose: Mapping, point: np.ndarray) -> None:
        """Grab ``body`` (``pose``: its position and angle from the twin's state) at ``point``."""
        self.body = body
        self.local = rotate(np.array([-pose["angle"]]), point - np.array(pose["position"]))[0]
        self.pointer = point

    def clear(self) -> None:
        self.body = None

    def segment(self, bodies: Mapping) -> tuple[np.ndarray, np.ndarray] | None:
        """``(grab point, pointer)`` now (``bodies``: the twin's state of every body), or None."""
        if self.body is None:
            return None
        pose = bodies[self.body]
        anchor = np.array(pose["position"]) + rotate(np.array([pose["angle"]]), self.local)[0]
        return anchor, self.pointer.copy()


def _point(name: str, value) -> tuple[float, float]:
    """A finite 2-D point, else ValueError naming ``name``."""
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair in metres, got {excerpt(value)}") from None
    return finite_scalar(f"{name}[0]", x), finite_scalar(f"{name}[1]", y)


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {excerpt(value)}")
    return bool(value)


class LiveSession:
    """One live world, its policy and its real-time loop (see the module docstring).

    Parameters
    ----------
    policy: a name of the catalogue or a weights file (:class:`app.session.guidance.Guidance`); ``"d4pg"``
        falls back to ``"zero"`` with a notice (``snapshot()["policy_notice"]``) when no weights ship.
    initial_condition: one of :data:`app.session.limits.INITIAL_CONDITIONS` for the first and later episodes.
    seed: seed of the first Table 3 draw (later random episodes draw fresh seeds, recorded).
    speed: simulated seconds per wall second, within :data:`app.session.limits.SPEED_RANGE`.
    auto_restart: start a new episode by itself after one ends (default: hold the result on
        screen until the next action).
    history_limit: finished episodes kept (oldest dropped).
    post_capture_s: simulated seconds the combined body is shown after a capture.
    restart_delay_s: wall seconds a frozen finished episode is shown before auto-restart.
    world_options: keyword arguments for :class:`sim.twin.TwinWorld`.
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
    ):
        self.lock = threading.RLock()
        """The session lock; hold it to read several values consistently."""
        self._history = EpisodeHistory(history_limit)
        self._post_capture_s = finite_scalar("post_capture_s", post_capture_s)
        self._restart_delay_s = finite_scalar("restart_delay_s", restart_delay_s)
        self._world = TwinWorld(**dict(world_options or {}))
        self._guidance = Guidance(policy)
        self._events = EventBus()
        self._rng = np.random.default_rng()
        # settings
        self._paused = False
        self._speed = self._checked_speed(speed)
        self._auto_restart = _flag("auto_restart", auto_restart)
        self._initial_condition = "ic1"
        # the loop
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._substep = self._world.config.substep
        self._substeps_left = 0
        """Physics sub-steps until the current control step ends (0: a new one is due)."""
        self._substep_debt = 0.0
        """Fraction of a sub-step owed to real time."""
        self._realtime_window: deque[tuple[float, float]] = deque(maxlen=REALTIME_WINDOW)
        self._realtime_factor = 1.0
        # the current episode
        self._episodes_started = 0
        self._episode = Episode(0, "ic1", None, self._guidance.name, None)
        self._action = np.zeros(len(P.ACTION_BOUNDS))
        self._tracking: tuple[np.ndarray, np.ndarray] | None = None
        self._drag = DragLine()
        self._ghost: GhostRun | None = None
        self._mutate(self._reset_locked, initial_condition, seed)
        self._events.discard()  # nobody listens yet
        self.leaderboard = Leaderboard(self)
        """The manual runs since the start, beside the learned policy's (:mod:`app.session.score`)."""

    # ----------------------------------------------------------------------------------
    # lifecycle
    def start(self) -> LiveSession:
        """Start the real-time thread (idempotent)."""
        with self.lock:
            if self._thread is None or not self._thread.is_alive():
                self._stop.clear()
                self._thread = threading.Thread(target=self._run, name="capturelab-live", daemon=True)
                self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the real-time thread and wait for it."""
        self._stop.set()
        self.leaderboard.close()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)
        self._thread = None

    @property
    def drag_force_limit(self) -> float:
        """Largest force a mouse drag's spring applies [N] (the twin's grab cap)."""
        return float(self._world.config.drag_max_force)

    @property
    def running(self) -> bool:
        """The real-time thread is alive."""
        return self._thread is not None and self._thread.is_alive()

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

    def _emit(self, event: Event) -> None:
        self._events.emit(event)

    def _settings(self, **changes) -> None:
        self._emit({"type": "settings", "changes": changes})

    def _perturbed(self, kind: str, **details) -> None:
        self._episode.perturbations += 1
        self._emit({"type": "perturbation", "kind": kind, "time": self._world.time, **details})

    def _mutate(self, fn, *args):
        """Run ``fn(*args)`` under the lock, then deliver the events it queued."""
        try:
            with self.lock:
                return fn(*args)
        finally:
            self._events.flush()

    # ----------------------------------------------------------------------------------
    # the real-time loop
    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            elapsed, last = now - last, now
            with self.lock:
                try:
                    self._tick(elapsed, now)
                except Exception as exc:  # a bug must not kill the shared world: pause and say so
                    log.exception("live loop failed; pausing")
                    self._paused = True
                    self._guidance.notice = f"The live loop stopped on an error and paused: {exc}"
            self._events.flush()
            self._stop.wait(max(0.0, last + FRAME_PERIOD - time.monotonic()))

    def _tick(self, elapsed: float, now: float) -> None:
        """One loop iteration: advance ``speed * wall_dt`` simulated seconds (``elapsed`` wall
        seconds since the last one, capped at ``MAX_FRAME_WALL``), restart if due. The real-time
        factor compares with the uncapped ``elapsed``, so a loop that falls behind shows it."""
        wall_dt = min(elapsed, MAX_FRAME_WALL)
        if self._paused:
            return
        episode = self._episode
        if episode.phase is Phase.FINISHED:
            if self._auto_restart and now >= episode.finished_at + self._restart_delay_s:
                self._reset_locked(None, None)
            return
        self._substep_debt += wall_dt * self._speed / self._substep
        n = int(self._substep_debt)
        self._substep_debt -= n
        simulated = self._advance_substeps(n)
        self._measure_realtime(elapsed, simulated)
        if episode.phase is Phase.POST_CAPTURE and self._world.time - episode.hold_from >= self._post_capture_s:
            if self._auto_restart:
                self._reset_locked(None, None)
            else:
                episode.freeze(now)  # hold the picture: the twin is not meant for long post-capture runs

    def _measure_realtime(self, wall_dt: float, simulated: float) -> None:
        """Achieved / requested speed over about the last second of unpaused running."""
        self._realtime_window.append((wall_dt * self._speed, simulated))
        requested = sum(w for w, _ in self._realtime_window)
        if requested > 0:
            self._realtime_factor = sum(s for _, s in self._realtime_window) / requested

    def _advance_substeps(self, n: int) -> float:
        """Run up to ``n`` physics sub-steps, starting a guidance step at each 0.2 s boundary.
        Returns the simulated time advanced [s]."""
        done = 0
        while done < n and self._episode.phase.flying:
            if self._substeps_left == 0:
                self._begin_control_step()
            k = min(n - done, self._substeps_left)
            transition = self._world.advance(k * self._substep)
            self._ghost_call(GhostRun.advance, k * self._substep)
            done += k
            self._substeps_left -= k
            if self._substeps_left == 0:
                if transition is None:
                    raise RuntimeError("the twin did not finish its guidance step at the 0.2 s boundary")
                self._end_control_step(transition)
        return done * self._substep

    def _begin_control_step(self) -> None:
        episode, world = self._episode, self._world
        self._action = np.zeros(len(P.ACTION_BOUNDS))
        step = None
        if episode.phase is Phase.RUNNING:
            self._action = self._guidance.act(world.observation(), world.act)
            step = guidance_step(ACT, self._action)
        elif episode.phase is Phase.DETUMBLING and self._detumble_goes_on():
            effort = self._guidance.act_post_capture(world.observation(), world.act_post_capture)
            if effort is None:  # the policy now flying has no post-capture phase (or failed)
                episode.end_detumble(math.nan, fuel_spent(world), world.time)
            else:
                step = guidance_step(POST_CAPTURE, effort)
                episode.detumble_steps += 1
        if step is None:  # captured: no (more) guidance
            world.act(self._action)
            step = guidance_step(ACT, self._action)
        episode.run.steps.append(step)
        self._ghost_call(GhostRun.begin_step)
        self._substeps_left = world.config.substeps_per_step

    def _detumble_goes_on(self) -> bool:
        """Whether the detumble continues for another step; else record its end."""
        verdict = detumble_verdict(self._world, self._episode.detumble_steps)
        if verdict is not None:
            self._episode.end_detumble(verdict, fuel_spent(self._world), self._world.time)
        return verdict is None

    def _ghost_call(self, method, *args) -> None:
        """``method(ghost, *args)`` on the ghost run if there is one; a ghost that fails is dropped
        (logged; the snapshot's ``ghost`` becomes None), never the live world."""
        if self._ghost is None:
            return
        try:
            method(self._ghost, *args)
        except Exception:
            log.exception("ghost run failed; dropping it")
            self._ghost = None

    def _end_control_step(self, transition) -> None:
        _, reward, terminated, truncated, info = transition
        episode = self._episode
        telemetry = self._world.telemetry()
        record = step_record(
            episode.id,
            episode.control_steps + 1,
            episode.phase.value,
            telemetry,
            self._action,
            reward,
            episode.perturbations,
        )
        episode.add(record)
        self._tracking = (info["desired_acceleration"], info["achieved_acceleration"])
        self._emit({"type": "step", "record": record})
        if episode.phase is Phase.RUNNING and (terminated or truncated):
            episode.end(info, telemetry, time.monotonic())
            if episode.phase is Phase.POST_CAPTURE and self._guidance.policy.post_capture is not None:
                episode.start_detumble(fuel_spent(self._world))
            self._history.add(episode)
            self._emit({"type": "episode_end", "episode": builtin(episode.summary)})

    # ----------------------------------------------------------------------------------
    # episodes
    def _resolve_start(self, initial_condition, seed) -> tuple[str, InitialConditions | None, int | None]:
        """(label, explicit starts or None for a Table 3 draw, seed) for a reset request."""
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED
        ):
            raise ValueError(f"seed must be an integer from 0 to {MAX_SEED}, got {excerpt(seed)}")
        if initial_condition is None:
            initial_condition = self._initial_condition
        if isinstance(initial_condition, InitialConditions):
            return "custom", initial_condition, None
        if isinstance(initial_condition, Mapping):
            return "custom", InitialConditions.from_fields(**initial_condition), None
        if initial_condition not in INITIAL_CONDITIONS:
            raise ValueError(
                f"unknown initial condition {excerpt(initial_condition)}; expected one of {INITIAL_CONDITIONS}, "
                "InitialConditions or a mapping of its fields"
            )
        if initial_condition == "random":
            return "random", None, int(self._rng.integers(2**31)) if seed is None else int(seed)
        if initial_condition == EASY_START:
            return EASY_START, InitialConditions.from_fields(**EASY_START_FIELDS), None
        return initial_condition, InitialConditions.table4(initial_condition), None

    def reset(self, initial_condition=None, seed: int | None = None, target_spin: float | None = None) -> Snapshot:
        """Start a new episode; returns the new :meth:`snapshot`.

        ``initial_condition``: ``None`` (the current choice), a name of
        :data:`app.session.limits.INITIAL_CONDITIONS` (which also becomes the choice for auto-restarts),
        :class:`InitialConditions` (one start) or a mapping of its named fields [m, rad, rad/s].
        ``seed`` seeds a ``"random"`` draw (``None``: a fresh seed, reported in the snapshot).
        ``target_spin`` [rad/s]: start the target at this spin instead of the start's own
        (within +/-:data:`app.session.limits.TARGET_SPIN_LIMIT`). The unfinished episode is dropped.
        """
        rate = None if target_spin is None else self._checked_spin(target_spin)
        self._mutate(self._reset_locked, initial_condition, seed, rate)
        return self.snapshot()

    def _reset_locked(self, initial_condition, seed, target_spin: float | None = None) -> None:
        label, ic, seed = self._resolve_start(initial_condition, seed)
        start = RunStart(label, ic, seed, target_spin)
        start.apply(self._world)  # validates; the world is unchanged on error
        self._ghost = None
        if label != "custom":
            self._initial_condition = label
        self._episodes_started += 1
        fields = ic.as_fields() if ic is not None else None
        if fields is not None and target_spin is not None:
            fields["qd_t"] = target_spin
        self._episode = Episode(self._episodes_started, label, seed, self._guidance.name, fields, start)
        self._substeps_left = 0
        self._substep_debt = 0.0
        self._action = np.zeros(len(P.ACTION_BOUNDS))
        self._tracking = None
        self._realtime_window.clear()
        self._drag.clear()
        self._guidance.manual.clear()
        self._emit({"type": "reset", "episode_id": self._episode.id, "initial_condition": label, "seed": seed})

    def set_initial_condition(self, name: str) -> None:
        """Choose the start of later resets and auto-restarts (a name of :data:`app.session.limits.INITIAL_CONDITIONS`)."""
        if name not in INITIAL_CONDITIONS:
            raise ValueError(f"unknown initial condition {excerpt(name)}; expected one of {INITIAL_CONDITIONS}")
        with self.lock:
            self._initial_condition = name

    # ----------------------------------------------------------------------------------
    # run controls
    def set_paused(self, paused: bool) -> None:
        """Pause or resume the real-time loop."""
        flag = _flag("paused", paused)

        def apply():
            self._paused = flag
            self._settings(paused=flag)

        self._mutate(apply)

    def pause(self) -> None:
        self.set_paused(True)

    def resume(self) -> None:
        self.set_paused(False)

    def step_once(self) -> StepRecord:
        """Pause, then advance to the end of the next 0.2 s guidance step; returns that step's record.

        ValueError once the episode is finished (reset first)."""

        def apply():
            episode = self._episode
            if episode.phase is Phase.FINISHED:
                raise ValueError(f"episode {episode.id} is over ({episode.summary['outcome']}); reset first")
            if not self._paused:
                self._paused = True
                self._settings(paused=True)
            before = episode.control_steps
            self._advance_substeps(self._substeps_left or self._world.config.substeps_per_step)
            if episode.control_steps == before:  # the episode ended inside the step
                raise ValueError(f"episode {episode.id} is over; reset first")
            return dict(episode.records[-1])

        return self._mutate(apply)

    @staticmethod
    def _checked_speed(speed) -> float:
        x = finite_scalar("speed", speed)
        if not SPEED_RANGE[0] <= x <= SPEED_RANGE[1]:
            raise ValueError(f"speed {x} is outside {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")
        return x

    def set_speed(self, speed: float) -> None:
        """Simulated seconds per wall second, within :data:`app.session.limits.SPEED_RANGE`."""
        x = self._checked_speed(speed)

        def apply():
            self._speed = x
            self._settings(speed=x)

        self._mutate(apply)

    def set_auto_restart(self, enabled: bool) -> None:
        """Start a new episode by itself after one ends."""
        flag = _flag("auto_restart", enabled)

        def apply():
            self._auto_restart = flag
            if self._episode.phase is Phase.FINISHED:
                self._episode.finished_at = time.monotonic()  # show it for the restart delay from now
            self._settings(auto_restart=flag)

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
            return self._action.copy()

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

        def apply():
            self._guidance.select(name)
            self._settings(policy=name)
            if name == MANUAL:  # a person flies: slow motion by default
                self._speed = MANUAL_SPEED
                self._settings(speed=MANUAL_SPEED)

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # recorded runs and the ghost run ("Replay beside")
    def recorded_run(self, episode_id: int) -> RecordedRun:
        """The start and guidance commands of episode ``episode_id`` (a finished one kept, or the
        current one), a copy; KeyError for any other id."""
        with self.lock:
            episode = self._episode if episode_id == self._episode.id else self._history.get(episode_id)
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
            kept = self._history.get(episode_id)
            run = kept.run.copy()
            ghost = GhostRun(run, guidance, episode_id, self._world.config, self._world.realism, kept.perturbations)
            start = run.start
            self._reset_locked(
                start.initial_conditions if start.label == "custom" else start.label, start.seed, start.target_spin
            )
            self._ghost = ghost
            self._settings(ghost=guidance)

        self._mutate(apply)
        return self.snapshot()

    def clear_ghost(self) -> None:
        """Remove the ghost run (nothing happens without one)."""

        def apply():
            self._ghost = None
            self._settings(ghost=None)

        self._mutate(apply)

    def ghost_frame(self) -> GhostFrame | None:
        """The ghost's bodies now, for drawing, or None without a ghost."""
        with self.lock:
            return None if self._ghost is None else self._ghost.frame()

    def _detumble_state(self) -> dict | None:
        episode = self._episode
        if episode.fuel_at_capture is None:
            return None
        active = episode.phase is Phase.DETUMBLING
        return {
            "active": active,
            "elapsed": episode.detumble_steps * P.CONTROL_DT,
            "rest_time": episode.summary["rest_time"],
            "fuel": fuel_spent(self._world) - episode.fuel_at_capture if active else episode.summary["detumble_fuel"],
        }

    # ----------------------------------------------------------------------------------
    # the lab's imperfections (sim.realism)
    def set_realism(self, bundle: str | None = None, changes: Mapping | None = None) -> Realism:
        """Switch the twin's evaluation condition live: the named ``bundle`` (default: the present
        condition) with ``changes`` to its levels (:func:`sim.realism.configured_realism`, the rule
        the web API and the panel share; ValueError naming the bad value, the world unchanged).
        Applied under the lock, between physics slices; returns the condition now flown."""

        def apply():
            condition = configured_realism(self._world.realism, bundle, changes)
            self._world.set_realism(condition)
            self._settings(realism=condition.name)
            return condition

        return self._mutate(apply)

    @property
    def config(self) -> TwinConfig:
        """The live twin's physics settings (fixed for the session)."""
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
            desired, achieved = (None, None) if self._tracking is None else self._tracking
            return builtin(
                {**self._world.lab_readout(), "desired_acceleration": desired, "achieved_acceleration": achieved}
            )

    # ----------------------------------------------------------------------------------
    # the target and the two perturbation experiments
    @staticmethod
    def _checked_spin(rad_s) -> float:
        rate = finite_scalar("target spin", rad_s)
        if abs(rate) > TARGET_SPIN_LIMIT:
            raise ValueError(
                f"target spin {math.degrees(rate):.2f} deg/s is beyond +/-{math.degrees(TARGET_SPIN_LIMIT):.0f} deg/s"
            )
        return rate

    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin [rad/s], within +/-:data:`app.session.limits.TARGET_SPIN_LIMIT`; refused once captured."""
        rate = self._checked_spin(rad_s)

        def apply():
            self._world.set_target_spin(rate)
            self._settings(target_spin=rate)

        self._mutate(apply)

    def push_chaser(self) -> None:
        """The paper's perturbation experiment 1: an impulse giving the chaser base the velocity
        change :data:`sim.params.PUSH_DELTA_V` (the policy must recover)."""

        def apply():
            impulse = P.CHASER_MASS * P.PUSH_DELTA_V
            self._world.apply_impulse("chaser", impulse)
            self._perturbed("push_chaser", impulse=impulse.tolist())

        self._mutate(apply)

    def stop_target_spin(self) -> None:
        """The paper's perturbation experiment 2: stop the target and turn it by
        :data:`sim.params.TARGET_TURN` (the other way, or not at all, where the arm is in the
        way). Refused once captured."""

        def apply():
            self._world.stop_target()
            x, y, angle = self._world.generalised_state()[2]
            applied = 0.0
            for turn in (P.TARGET_TURN, -P.TARGET_TURN):
                try:
                    self._world.set_pose("target", x, y, angle + turn)
                except ValueError:
                    continue
                applied = turn
                break
            self._perturbed("stop_target", turn=applied)
            self._settings(target_spin=0.0)

        self._mutate(apply)

    def release_capture(self) -> None:
        """Open the pin joint and the arm locks (ValueError when nothing is captured)."""

        def apply():
            self._world.release_capture()
            self._perturbed("release_capture")

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # direct perturbations (mouse drags, the web API)
    def grab(self, body: str, point) -> None:
        """Start pulling ``body`` (one of ``BODY_NAMES``) at ``point`` (x, y) [m] with the twin's
        force-capped spring; the policy keeps flying."""
        if body not in BODY_NAMES:
            raise ValueError(f"unknown body {excerpt(body)}; expected one of {BODY_NAMES}")
        p = np.array(_point("grab point", point))

        def apply():
            self._world.grab(body, p)
            self._drag.start(body, self._world.state()["bodies"][body], p)
            self._perturbed("grab", body=body, point=p.tolist())

        self._mutate(apply)

    def drag_to(self, point) -> None:
        """Move the spring's free end to ``point`` (x, y) [m] on the table (ValueError if nothing is grabbed)."""
        p = np.array(_point("drag point", point))

        def apply():
            self._world.drag_to(p)
            self._drag.pointer = p

        self._mutate(apply)

    def release_grab(self) -> bool:
        """Let go of the pulled body; returns whether anything was grabbed."""

        def apply():
            self._drag.clear()
            return self._world.release_grab()

        return self._mutate(apply)

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Move ``assembly`` (``"chaser"`` with its arm, or ``"target"``) rigidly so that its
        base lands at (x, y) [m] with attitude ``angle`` [rad]; rejected (ValueError, world
        unchanged) off the table or overlapping the other body."""
        if assembly not in ASSEMBLIES:
            raise ValueError(f"unknown assembly {excerpt(assembly)}; expected one of {ASSEMBLIES}")
        pose = tuple(finite_scalar(n, v) for n, v in (("x", x), ("y", y), ("angle", angle)))

        def apply():
            self._world.set_pose(assembly, *pose)
            if self._drag.body is not None and self._world.telemetry()["grab"] is None:
                self._drag.clear()  # the twin let go of a body it moved
            self._perturbed("set_pose", assembly=assembly, pose=list(pose))

        self._mutate(apply)

    def apply_impulse(self, body: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body`` at ``point`` (2,) [m] (default: its centre of mass)."""
        if body not in BODY_NAMES:
            raise ValueError(f"unknown body {excerpt(body)}; expected one of {BODY_NAMES}")
        j = np.array(_point("impulse", impulse))
        p = None if point is None else np.array(_point("impulse point", point))

        def apply():
            self._world.apply_impulse(body, j, p)
            self._perturbed("impulse", body=body, impulse=j.tolist())

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # reading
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
            q, qd, tp, tv = self._world.generalised_state()
            p = linear_momentum(q[None], qd[None], tv[None])
            h = angular_momentum(q[None], qd[None], tp[None], tv[None])
            drag = None if self._drag.body is None else self._drag.segment(self._world.state()["bodies"])
            captured = self._world.captured
            status = self._world.status
            return SceneFrame(
                time=self._world.time,
                q=q,
                qd=qd,
                target_pose=tp,
                target_vel=tv,
                linear_momentum={k: v[0] for k, v in p.items()},
                status=RELEASED if status == "captured" and not captured else status,
                captured=captured,
                combined_spin=float(h["total"][0] / h["inertia_total"][0]),
                measured_spin=float(tv[2]) if captured else None,
                episode_id=self._episode.id,
                drag=drag,
            )

    def snapshot(self) -> Snapshot:
        """Everything the readouts show, as plain data (:class:`app.session.telemetry.Snapshot`; SI units, radians)."""
        with self.lock:
            t = self._world.telemetry()
            st = t["state"]
            q, qd, tp, tv = st["q"], st["qd"], st["target_pose"], st["target_velocity"]
            episode = self._episode
            return builtin(
                {
                    "time": st["time"],
                    "episode_id": episode.id,
                    "step": episode.control_steps,
                    "phase": episode.phase.value,
                    "status": RELEASED if t["status"] == "captured" and not self._world.captured else t["status"],
                    "outcome": episode.summary["outcome"],
                    "paused": self._paused,
                    "speed": self._speed,
                    "realtime_factor": self._realtime_factor,
                    "policy": self._guidance.name,
                    "policy_notice": self._guidance.notice,
                    "auto_restart": self._auto_restart,
                    "initial_condition": self._initial_condition,
                    "seed": episode.seed,
                    "episode_return": t["episode"]["return"],
                    "return_terms": t["episode"]["return_terms"],
                    "target_spin": tv[2],
                    "angular_momentum": t["angular_momentum"],
                    "post_capture_rate_predicted": t["post_capture_rate"]["predicted"],
                    "post_capture_rate_measured": t["post_capture_rate"]["measured"],
                    "linear_momentum": t["linear_momentum"],
                    "kinetic_energy": t["kinetic_energy"],
                    "fuel": {
                        "force": t["fuel"]["force"],
                        "torque": t["fuel"]["base_torque"] + t["fuel"]["joint_torque"],
                    },
                    "joints": q[3:6],
                    "joint_limit": P.JOINT_LIMIT,
                    "docking_distance": t["docking_distance"],
                    "chaser": {"x": q[0], "y": q[1], "angle": q[2], "vx": qd[0], "vy": qd[1], "omega": qd[2]},
                    "target": {"x": tp[0], "y": tp[1], "angle": tp[2], "vx": tv[0], "vy": tv[1], "omega": tv[2]},
                    "last_action": self._action,
                    "grabbed": t["grab"]["body"] if t["grab"] else None,
                    "contacts": len(t["contacts"]),
                    "detumble": self._detumble_state(),
                    "ghost": None if self._ghost is None else self._ghost.summary(),
                }
            )

    def records(self) -> list[StepRecord]:
        """The current episode's per-control-step records (:class:`app.session.telemetry.StepRecord`, copies), oldest first."""
        with self.lock:
            return [dict(r) for r in self._episode.records]

    def episodes(self) -> list[EpisodeSummary]:
        """Summaries of the finished episodes kept (:class:`app.session.telemetry.EpisodeSummary`), oldest first."""
        with self.lock:
            return self._history.summaries()

    def current_episode(self) -> EpisodeTelemetry:
        """The current episode's summary so far and its records (copies)."""
        with self.lock:
            episode = self._episode
            return {"episode": builtin(episode.summary), "records": [dict(r) for r in episode.records]}

    def episode(self, episode_id: int) -> EpisodeTelemetry:
        """One finished episode's summary and records (copies); KeyError for an id not kept."""
        with self.lock:
            kept = self._history.get(episode_id)
            return {"episode": builtin(kept.summary), "records": [dict(r) for r in kept.records]}
