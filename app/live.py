"""The live playground session: one pymunk world flown by a policy in real time, shared by
every browser tab and by the web API.

:class:`LiveSession` owns the world (:class:`sim.twin.TwinWorld`), the guidance policy and a
real-time thread. Every public method takes the session's one lock, so GUI callbacks, the web
API and the loop never interleave inside the world. Mutating methods validate their input
first and raise ``ValueError`` naming the bad value; nothing invalid reaches the physics.

Timing: the policy acts at 5 Hz (one action per 0.2 s control step, as in training); the
loop advances the physics in slices of whole physics sub-steps so the picture moves smoothly,
``speed`` simulated seconds per wall second (0.25 to 10).

Episode phases: ``"running"`` (guidance on), ``"post_capture"`` (captured: no guidance, the
combined body keeps the spin the physics gives it, for ``post_capture_s`` simulated seconds),
``"finished"`` (collided, off table, timed out, or the post-capture time is over: frozen).
With ``auto_restart`` a new episode starts after the post-capture time or ``restart_delay_s``
wall seconds.

Listeners (:meth:`LiveSession.subscribe`) receive plain dicts, called in the thread that
caused them, after the lock is released:

* ``{"type": "step", "record": {...}}`` after every control step (see :meth:`LiveSession.records`);
* ``{"type": "episode_end", "episode": {...}}`` when an episode ends (the summary of :meth:`episodes`);
* ``{"type": "reset", "episode_id": int, "initial_condition": str, "seed": int | None}``;
* ``{"type": "settings", "changes": {name: value}}`` after a setting changed (paused, speed,
  policy, auto_restart, target_spin);
* ``{"type": "perturbation", "kind": str, ...}`` after a perturbation was applied.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from policies.experiments import PUSH_DELTA_V, TARGET_TURN
from policies.registry import available_policies, load_policy
from sim import params as P
from sim.initial_conditions import InitialConditions
from sim.kinematics import rotate
from sim.momentum import linear_momentum
from sim.task import Collision, Outcome
from sim.twin import ASSEMBLIES, TwinWorld
from sim.twin_scene import BODY_NAMES
from sim.validation import finite_scalar

log = logging.getLogger(__name__)

SPEED_RANGE = (0.25, 10.0)
"""Allowed simulation speed, simulated seconds per wall second."""
TARGET_SPIN_LIMIT = 2 * P.TARGET_SPIN_TRAINING_RANGE
"""The playground lets the target spin up to twice the training range, +/-20 deg/s [rad/s]."""
INITIAL_CONDITIONS = ("random", "ic1", "ic2", "ic3")
"""Named starts: a seeded Table 3 draw, or one of the paper's Table 4 cases."""
FRAME_PERIOD = 1.0 / 60.0
"""Wall period of the real-time loop [s]."""
MAX_FRAME_WALL = 0.1
"""Longest wall interval one loop iteration catches up on [s]; longer stalls slow the sim down."""
DEFAULT_POLICY = "d4pg"

ACTION_NAMES = ("a_x", "a_y", "a_c", "a_1", "a_2", "a_3")
"""Record keys of the six desired accelerations [m/s^2, rad/s^2]."""
EFFORT_NAMES = ("u_x", "u_y", "u_c", "u_1", "u_2", "u_3")
"""Record keys of the held controller effort [N, N m]."""

Listener = Callable[[dict], None]


@dataclass
class Frame:
    """The physical state at one instant, for drawing.

    ``q``, ``qd`` (6,) chaser coordinates [m, rad] and rates; ``target_pose`` (3,) and
    ``target_vel`` (3,) [m, rad, m/s, rad/s]; ``linear_momentum`` maps chaser/target/total to
    (2,) [kg m/s]; ``drag`` is ``(grab point (2,), pointer (2,))`` [m] while a body is being
    pulled, else None; ``captured`` says the pin joint holds.
    """

    episode_id: int
    time: float
    q: np.ndarray
    qd: np.ndarray
    target_pose: np.ndarray
    target_vel: np.ndarray
    linear_momentum: dict[str, np.ndarray]
    captured: bool
    drag: tuple[np.ndarray, np.ndarray] | None


def _point(name: str, value) -> tuple[float, float]:
    """A finite 2-D point, else ValueError naming ``name``."""
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair in metres, got {value!r}") from None
    return finite_scalar(f"{name}[0]", x), finite_scalar(f"{name}[1]", y)


def _to_builtin(value):
    """numpy scalars/arrays inside dicts and lists as plain Python (JSON-able)."""
    if isinstance(value, dict):
        return {k: _to_builtin(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_builtin(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


class LiveSession:
    """One live world, its policy and its real-time loop (see the module docstring).

    Parameters
    ----------
    policy: name or weights path for :func:`policies.registry.load_policy`; ``"d4pg"`` falls
        back to ``"zero"`` with a notice (``snapshot()["policy_notice"]``) when no weights ship.
    initial_condition: one of :data:`INITIAL_CONDITIONS` for the first and later episodes.
    seed: seed of the first Table 3 draw (later random episodes draw fresh seeds, recorded).
    speed: simulated seconds per wall second, within :data:`SPEED_RANGE`.
    auto_restart: start a new episode by itself after one ends.
    history_limit: finished episodes kept (oldest dropped).
    post_capture_s: simulated seconds the combined body is shown after a capture.
    restart_delay_s: wall seconds a frozen finished episode is shown before auto-restart.
    world_options: keyword arguments for :class:`sim.twin.TwinWorld`.
    """

    def __init__(
        self,
        policy: str = DEFAULT_POLICY,
        *,
        initial_condition: str = "ic1",
        seed: int | None = None,
        speed: float = 1.0,
        auto_restart: bool = True,
        history_limit: int = 50,
        post_capture_s: float = 10.0,
        restart_delay_s: float = 3.0,
        world_options: Mapping | None = None,
    ):
        if int(history_limit) != history_limit or history_limit < 1:
            raise ValueError(f"history_limit must be a positive integer, got {history_limit!r}")
        self.lock = threading.RLock()
        """The session lock; hold it to read several values consistently."""
        self._world = TwinWorld(**dict(world_options or {}))
        self._rng = np.random.default_rng()
        self._listeners: list[Listener] = []
        self._outbox: list[dict] = []
        self._dispatch_lock = threading.Lock()
        self._history: deque[dict] = deque(maxlen=int(history_limit))
        self._episode_counter = 0
        self._post_capture_s = finite_scalar("post_capture_s", post_capture_s)
        self._restart_delay_s = finite_scalar("restart_delay_s", restart_delay_s)
        self._paused = False
        self._speed = 1.0
        self._auto_restart = bool(auto_restart)
        self._policy_notice = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._realtime_factor = 1.0
        self._initial_condition = "ic1"
        self.set_speed(speed)
        self._set_policy_locked(policy, fallback=True)
        self._outbox.clear()
        self.reset(initial_condition, seed)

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
    # listeners
    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(event)`` for every event (see module docstring); returns an unsubscribe function.

        Listeners must return quickly; an exception in one is logged and does not stop the loop.
        """
        if not callable(listener):
            raise ValueError(f"listener must be callable, got {listener!r}")
        with self.lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self.lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def _emit(self, event: dict) -> None:
        """Queue an event (lock held); it is delivered by :meth:`_flush` after the lock is released."""
        self._outbox.append(event)

    def _flush(self) -> None:
        with self._dispatch_lock:
            with self.lock:
                events, self._outbox = self._outbox, []
                listeners = list(self._listeners)
            for event in events:
                for listener in listeners:
                    try:
                        listener(event)
                    except Exception:  # a listener's bug must not stop the live loop
                        log.exception("playground listener %r failed on %s", listener, event.get("type"))

    def _mutate(self, fn, *args):
        """Run ``fn(*args)`` under the lock, then deliver the events it queued."""
        try:
            with self.lock:
                return fn(*args)
        finally:
            self._flush()

    # ----------------------------------------------------------------------------------
    # the real-time loop
    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            wall_dt = min(now - last, MAX_FRAME_WALL)
            last = now
            with self.lock:
                try:
                    self._tick(wall_dt, now)
                except Exception as exc:  # a bug must not kill the shared world: pause and say so
                    log.exception("live loop failed; pausing")
                    self._paused = True
                    self._policy_notice = f"The live loop stopped on an error and paused: {exc}"
            self._flush()
            self._stop.wait(max(0.0, last + FRAME_PERIOD - time.monotonic()))

    def _tick(self, wall_dt: float, now: float) -> None:
        """One loop iteration: advance ``speed * wall_dt`` simulated seconds, restart if due."""
        if self._paused:
            return
        if self._phase == "finished":
            if self._auto_restart and now >= self._restart_at:
                self._reset_locked(None, None)
            return
        self._substep_debt += wall_dt * self._speed / self._substep
        n = int(self._substep_debt)
        self._substep_debt -= n
        simulated = self._advance_substeps(n)
        self._measure_realtime(wall_dt, simulated)
        if self._phase == "post_capture" and self._world.time - self._summary["capture_time"] >= self._post_capture_s:
            if self._auto_restart:
                self._reset_locked(None, None)
            else:
                self._phase = "finished"  # hold the picture; the twin is not meant for long post-capture runs
                self._restart_at = now

    def _measure_realtime(self, wall_dt: float, simulated: float) -> None:
        """Achieved / requested speed over about the last second of unpaused running."""
        self._rt_window.append((wall_dt * self._speed, simulated))
        requested = sum(w for w, _ in self._rt_window)
        if requested > 0:
            self._realtime_factor = sum(s for _, s in self._rt_window) / requested

    def _advance_substeps(self, n: int) -> float:
        """Run up to ``n`` physics sub-steps, starting a guidance step at each 0.2 s boundary.
        Returns the simulated time advanced [s]."""
        done = 0
        while done < n and self._phase in ("running", "post_capture"):
            if self._substeps_left == 0:
                self._begin_control_step()
            k = min(n - done, self._substeps_left)
            transition = self._world.advance(k * self._substep)
            done += k
            self._substeps_left -= k
            if self._substeps_left == 0:
                if transition is None:
                    raise RuntimeError("the twin did not finish its guidance step at the 0.2 s boundary")
                self._end_control_step(transition)
        return done * self._substep

    def _begin_control_step(self) -> None:
        action = np.zeros(len(P.ACTION_BOUNDS))
        if self._phase == "running":
            obs = self._world.observation()
            try:
                action = np.asarray(self._policy(obs[None]), dtype=float).reshape(-1)
                self._world.act(action)
            except ValueError as exc:  # e.g. a weights file producing NaN: fly on without guidance
                self._policy_notice = f"Policy {self._policy_name!r} failed ({exc}); switched to 'zero'."
                self._policy, self._policy_name = load_policy("zero"), "zero"
                action = np.zeros(len(P.ACTION_BOUNDS))
                self._world.act(action)
        else:
            self._world.act(action)
        self._action = action
        self._substeps_left = self._world.config.substeps_per_step

    def _end_control_step(self, transition) -> None:
        _, reward, terminated, truncated, info = transition
        self._control_steps += 1
        telemetry = self._world.telemetry()
        record = self._record(telemetry, reward)
        self._records.append(record)
        self._emit({"type": "step", "record": record})
        if self._phase == "post_capture":
            measured = [r["measured_spin"] for r in self._records if r["measured_spin"] is not None]
            if measured:
                self._summary["post_capture_rate_measured"] = float(np.mean(measured))
        elif terminated or truncated:
            self._end_episode(info, telemetry)

    def _record(self, telemetry: dict, reward: float) -> dict:
        """One control step's telemetry as a flat dict (SI units, radians); see :meth:`records`."""
        st = telemetry["state"]
        q, qd, tp, tv = st["q"], st["qd"], st["target_pose"], st["target_velocity"]
        h, p = telemetry["angular_momentum"], telemetry["linear_momentum"]
        rates = telemetry["post_capture_rate"]
        record = {
            "episode_id": self._episode_id,
            "step": self._control_steps,
            "time": st["time"],
            "phase": self._phase,
            "status": telemetry["status"],
            **dict(zip(("x_c", "y_c", "q_c", "q1", "q2", "q3"), q, strict=False)),
            **dict(zip(("xd_c", "yd_c", "qd_c", "qd1", "qd2", "qd3"), qd, strict=False)),
            **dict(zip(("x_t", "y_t", "q_t"), tp, strict=False)),
            **dict(zip(("xd_t", "yd_t", "qd_t"), tv, strict=False)),
            **dict(zip(ACTION_NAMES, self._action.tolist(), strict=False)),
            **dict(zip(EFFORT_NAMES, telemetry["effort"], strict=False)),
            "reward": float(reward),
            "episode_return": telemetry["episode"]["return"],
            "h_chaser": h["chaser"],
            "h_target": h["target"],
            "h_total": h["total"],
            "post_capture_rate": rates["predicted"],
            "measured_spin": rates["measured"],
            "p_x": p["total"][0],
            "p_y": p["total"][1],
            "kinetic_energy": telemetry["kinetic_energy"],
            "docking_distance": telemetry["docking_distance"],
            "fuel_force": telemetry["fuel"]["force"],
            "fuel_torque": telemetry["fuel"]["base_torque"] + telemetry["fuel"]["joint_torque"],
            "grabbed": telemetry["grab"]["body"] if telemetry["grab"] else None,
            "perturbations": self._perturbations,
        }
        return record

    def _end_episode(self, info: dict, telemetry: dict) -> None:
        outcome = Outcome(info["outcome"]).label
        capture = telemetry["capture"]
        detail = ""
        if info["collision"]:
            detail = Collision(info["collision"]).name.lower().replace("_", " ")
        self._summary.update(
            outcome=outcome,
            detail=detail,
            duration=telemetry["state"]["time"],
            steps=info["episode_length"],
            episode_return=info["episode_return"],
            fuel=telemetry["fuel"],
            capture_time=capture["time"] if capture else None,
            post_capture_rate_predicted=capture["predicted_rate"] if capture else None,
            post_capture_rate_measured=telemetry["post_capture_rate"]["measured"],
            perturbations=self._perturbations,
        )
        self._summary["_records"] = self._records  # keeps growing through the post-capture time
        self._history.append(self._summary)
        self._emit({"type": "episode_end", "episode": _public(self._summary)})
        if capture:
            self._phase = "post_capture"
        else:
            self._phase = "finished"
            self._restart_at = time.monotonic() + self._restart_delay_s

    # ----------------------------------------------------------------------------------
    # episodes
    def _resolve_start(self, initial_condition, seed) -> tuple[str, InitialConditions | None, int | None]:
        """(label, explicit starts or None for a Table 3 draw, seed) for a reset request."""
        if seed is not None and (isinstance(seed, bool) or int(seed) != seed or seed < 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if initial_condition is None:
            initial_condition = self._initial_condition
        if isinstance(initial_condition, InitialConditions):
            return "custom", initial_condition, None
        if isinstance(initial_condition, Mapping):
            return "custom", InitialConditions.from_fields(**initial_condition), None
        if initial_condition not in INITIAL_CONDITIONS:
            raise ValueError(
                f"unknown initial condition {initial_condition!r}; expected one of {INITIAL_CONDITIONS}, "
                "InitialConditions or a mapping of its fields"
            )
        if initial_condition == "random":
            return "random", None, int(self._rng.integers(2**31)) if seed is None else int(seed)
        return initial_condition, InitialConditions.table4(initial_condition), None

    def reset(self, initial_condition=None, seed: int | None = None) -> dict:
        """Start a new episode; returns the new :meth:`snapshot`.

        ``initial_condition``: ``None`` (the current choice), a name of :data:`INITIAL_CONDITIONS`
        (which also becomes the choice for auto-restarts), :class:`InitialConditions` (one start)
        or a mapping of its named fields [m, rad, rad/s]. ``seed`` seeds a ``"random"`` draw
        (``None``: a fresh seed, reported in the snapshot). The unfinished episode is dropped.
        """
        self._mutate(self._reset_locked, initial_condition, seed)
        return self.snapshot()

    def _reset_locked(self, initial_condition, seed) -> None:
        label, ic, seed = self._resolve_start(initial_condition, seed)
        self._world.reset(initial_conditions=ic, seed=seed)  # validates; the world is unchanged on error
        if label != "custom":
            self._initial_condition = label
        self._episode_counter += 1
        self._episode_id = self._episode_counter
        self._seed = seed
        self._substep = self._world.config.substep
        self._substeps_left = 0
        self._substep_debt = 0.0
        self._control_steps = 0
        self._perturbations = 0
        self._phase = "running"
        self._action = np.zeros(len(P.ACTION_BOUNDS))
        self._records: list[dict] = []
        self._rt_window = deque(maxlen=60)
        self._drag_anchor: tuple[str, np.ndarray] | None = None
        self._drag_goal: np.ndarray | None = None
        self._summary = {
            "id": self._episode_id,
            "initial_condition": label,
            "seed": seed,
            "policy": self._policy_name,
            "initial_fields": (ic.as_fields() if ic is not None else None),
            "outcome": None,
            "detail": "",
            "duration": 0.0,
            "steps": 0,
            "episode_return": 0.0,
            "fuel": None,
            "capture_time": None,
            "post_capture_rate_predicted": None,
            "post_capture_rate_measured": None,
            "perturbations": 0,
        }
        self._emit({"type": "reset", "episode_id": self._episode_id, "initial_condition": label, "seed": seed})

    def set_initial_condition(self, name: str) -> None:
        """Choose the start of later resets and auto-restarts (a name of :data:`INITIAL_CONDITIONS`)."""
        if name not in INITIAL_CONDITIONS:
            raise ValueError(f"unknown initial condition {name!r}; expected one of {INITIAL_CONDITIONS}")
        with self.lock:
            self._initial_condition = name

    # ----------------------------------------------------------------------------------
    # run controls
    def _settings(self, **changes) -> None:
        self._emit({"type": "settings", "changes": changes})

    def set_paused(self, paused: bool) -> None:
        """Pause or resume the real-time loop."""
        if not isinstance(paused, (bool, np.bool_)):
            raise ValueError(f"paused must be a bool, got {paused!r}")

        def apply():
            self._paused = bool(paused)
            self._settings(paused=self._paused)

        self._mutate(apply)

    def pause(self) -> None:
        self.set_paused(True)

    def resume(self) -> None:
        self.set_paused(False)

    def step_once(self) -> dict:
        """Pause, then advance to the end of the next 0.2 s guidance step; returns that step's record.

        ValueError once the episode is finished (reset first)."""

        def apply():
            if self._phase == "finished":
                raise ValueError(f"episode {self._episode_id} is over ({self._summary['outcome']}); reset first")
            if not self._paused:
                self._paused = True
                self._settings(paused=True)
            before = self._control_steps
            self._advance_substeps(self._substeps_left or self._world.config.substeps_per_step)
            if self._control_steps == before:  # the episode ended inside the step
                raise ValueError(f"episode {self._episode_id} is over; reset first")
            return dict(self._records[-1])

        return self._mutate(apply)

    def set_speed(self, speed: float) -> None:
        """Simulated seconds per wall second, within :data:`SPEED_RANGE`."""
        x = finite_scalar("speed", speed)
        if not SPEED_RANGE[0] <= x <= SPEED_RANGE[1]:
            raise ValueError(f"speed {x} is outside {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")

        def apply():
            self._speed = x
            self._settings(speed=x)

        self._mutate(apply)

    def set_auto_restart(self, enabled: bool) -> None:
        """Start a new episode by itself after one ends."""
        if not isinstance(enabled, (bool, np.bool_)):
            raise ValueError(f"auto_restart must be a bool, got {enabled!r}")

        def apply():
            self._auto_restart = bool(enabled)
            if self._phase == "finished":
                self._restart_at = time.monotonic() + self._restart_delay_s
            self._settings(auto_restart=self._auto_restart)

        self._mutate(apply)

    # ----------------------------------------------------------------------------------
    # policy
    def policy_names(self) -> list[str]:
        """Policies the dropdown offers: the registry's names (the baselines and policies/trained/*.pt)."""
        return available_policies()

    def set_policy(self, name: str) -> None:
        """Fly ``name`` (one of :meth:`policy_names`, or a path to weights) from the next guidance step."""
        self._mutate(self._set_policy_locked, name, False)

    def _set_policy_locked(self, name: str, fallback: bool) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"policy must be a non-empty name, got {name!r}")
        try:
            policy = load_policy(name)
            notice = ""
        except ValueError as exc:
            if not (fallback and name == DEFAULT_POLICY):
                raise
            policy, name = load_policy("zero"), "zero"
            notice = f"No trained D4PG policy could be loaded ({exc}); flying the 'zero' baseline instead."
        self._policy, self._policy_name, self._policy_notice = policy, name, notice
        self._settings(policy=name)

    # ----------------------------------------------------------------------------------
    # the target and the two perturbation experiments
    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin [rad/s], within +/-:data:`TARGET_SPIN_LIMIT`; refused once captured."""
        rate = finite_scalar("target spin", rad_s)
        if abs(rate) > TARGET_SPIN_LIMIT:
            raise ValueError(
                f"target spin {math.degrees(rate):.2f} deg/s is beyond +/-{math.degrees(TARGET_SPIN_LIMIT):.0f} deg/s"
            )

        def apply():
            self._world.set_target_spin(rate)
            self._settings(target_spin=rate)

        self._mutate(apply)

    def _perturbed(self, kind: str, **details) -> None:
        self._perturbations += 1
        self._emit({"type": "perturbation", "kind": kind, "time": self._world.time, **details})

    def push_chaser(self) -> None:
        """Paper perturbation experiment 1, as ``capturelab evaluate --experiments`` defines it:
        an impulse giving the chaser base the velocity change
        :data:`policies.experiments.PUSH_DELTA_V` (the policy must recover)."""

        def apply():
            impulse = P.CHASER_MASS * PUSH_DELTA_V
            self._world.apply_impulse("chaser", impulse)
            self._perturbed("push_chaser", impulse=impulse.tolist())

        self._mutate(apply)

    def stop_target_spin(self) -> None:
        """Paper perturbation experiment 2, as ``capturelab evaluate --experiments`` defines it:
        stop the target and turn it by :data:`policies.experiments.TARGET_TURN` (the other way,
        or not at all, where the arm is in the way). Refused once captured."""

        def apply():
            self._world.stop_target()
            x, y, angle = self._world.generalised_state()[2]
            applied = 0.0
            for turn in (TARGET_TURN, -TARGET_TURN):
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
            raise ValueError(f"unknown body {body!r}; expected one of {BODY_NAMES}")
        p = np.array(_point("grab point", point))

        def apply():
            self._world.grab(body, p)
            pose = self._world.state()["bodies"][body]
            local = rotate(np.array([-pose["angle"]]), p - np.array(pose["position"]))[0]
            self._drag_anchor, self._drag_goal = (body, local), p
            self._perturbed("grab", body=body, point=p.tolist())

        self._mutate(apply)

    def drag_to(self, point) -> None:
        """Move the spring's free end to ``point`` (x, y) [m] on the table (ValueError if nothing is grabbed)."""
        p = np.array(_point("drag point", point))

        def apply():
            self._world.drag_to(p)
            self._drag_goal = p

        self._mutate(apply)

    def release_grab(self) -> bool:
        """Let go of the pulled body; returns whether anything was grabbed."""

        def apply():
            self._drag_anchor = self._drag_goal = None
            return self._world.release_grab()

        return self._mutate(apply)

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Move ``assembly`` (``"chaser"`` with its arm, or ``"target"``) rigidly so that its
        base lands at (x, y) [m] with attitude ``angle`` [rad]; rejected (ValueError, world
        unchanged) off the table or overlapping the other body."""
        if assembly not in ASSEMBLIES:
            raise ValueError(f"unknown assembly {assembly!r}; expected one of {ASSEMBLIES}")
        pose = tuple(finite_scalar(n, v) for n, v in (("x", x), ("y", y), ("angle", angle)))

        def apply():
            self._world.set_pose(assembly, *pose)
            if self._drag_anchor and self._world.telemetry()["grab"] is None:
                self._drag_anchor = self._drag_goal = None  # the twin let go of a body it moved
            self._perturbed("set_pose", assembly=assembly, pose=list(pose))

        self._mutate(apply)

    def apply_impulse(self, body: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body`` at ``point`` (2,) [m] (default: its centre of mass)."""
        if body not in BODY_NAMES:
            raise ValueError(f"unknown body {body!r}; expected one of {BODY_NAMES}")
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

    def frame(self) -> Frame:
        """The state to draw now (a copy)."""
        with self.lock:
            q, qd, tp, tv = self._world.generalised_state()
            p = linear_momentum(q[None], qd[None], tv[None])
            drag = None
            if self._drag_anchor is not None and self._drag_goal is not None:
                body, local = self._drag_anchor
                pose = self._world.state()["bodies"][body]
                anchor = np.array(pose["position"]) + rotate(np.array([pose["angle"]]), local)[0]
                drag = (anchor, self._drag_goal.copy())
            return Frame(
                self._episode_id,
                self._world.time,
                q,
                qd,
                tp,
                tv,
                {k: v[0] for k, v in p.items()},
                self._world.captured,
                drag,
            )

    def snapshot(self) -> dict:
        """Everything the readouts show, as JSON-able plain data (SI units, radians).

        Keys: time [s], episode_id, step (control steps this episode, post-capture included),
        phase (running | post_capture | finished), status (approaching | mid_way | captured |
        collided | off_table | timeout), outcome (None while running), paused, speed,
        realtime_factor (achieved / requested speed), policy, policy_notice, auto_restart,
        initial_condition, seed, episode_return, target_spin [rad/s], angular_momentum
        {chaser, target, total} [N m s] about the combined centre of mass,
        post_capture_rate_predicted and post_capture_rate_measured [rad/s] (None before capture),
        linear_momentum {chaser, target, total} (2,) [kg m/s], kinetic_energy [J],
        fuel {force [N s], torque [N m s]}, joints (3,) [rad], joint_limit [rad],
        docking_distance [m], chaser {x, y, angle, vx, vy, omega}, target {same},
        last_action (6,) [m/s^2, rad/s^2], grabbed (body name or None), contacts (count).
        """
        with self.lock:
            t = self._world.telemetry()
            st = t["state"]
            q, qd, tp, tv = st["q"], st["qd"], st["target_pose"], st["target_velocity"]
            return _to_builtin(
                {
                    "time": st["time"],
                    "episode_id": self._episode_id,
                    "step": self._control_steps,
                    "phase": self._phase,
                    "status": t["status"],
                    "outcome": self._summary["outcome"],
                    "paused": self._paused,
                    "speed": self._speed,
                    "realtime_factor": self._realtime_factor,
                    "policy": self._policy_name,
                    "policy_notice": self._policy_notice,
                    "auto_restart": self._auto_restart,
                    "initial_condition": self._initial_condition,
                    "seed": self._seed,
                    "episode_return": t["episode"]["return"],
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
                }
            )

    def records(self) -> list[dict]:
        """The current episode's per-control-step records (copies), oldest first.

        Each record: episode_id, step, time [s], phase, status; the state x_c, y_c, q_c, q1, q2,
        q3, xd_c, yd_c, qd_c, qd1, qd2, qd3, x_t, y_t, q_t, xd_t, yd_t, qd_t [m, rad, m/s, rad/s];
        the action a_x, a_y, a_c, a_1, a_2, a_3 [m/s^2, rad/s^2] and effort u_x, u_y [N],
        u_c, u_1, u_2, u_3 [N m]; reward, episode_return; h_chaser, h_target, h_total [N m s];
        post_capture_rate (h/I now) and measured_spin (after capture, else None) [rad/s];
        p_x, p_y (total linear momentum) [kg m/s]; kinetic_energy [J]; docking_distance [m];
        fuel_force [N s], fuel_torque [N m s]; grabbed (body or None); perturbations (count so far).
        """
        with self.lock:
            return [dict(r) for r in self._records]

    def episodes(self) -> list[dict]:
        """Summaries of the finished episodes kept (oldest first): id, initial_condition, seed,
        initial_fields, policy, outcome, detail, duration [s], steps, episode_return, fuel,
        capture_time [s], post_capture_rate_predicted / _measured [rad/s], perturbations."""
        with self.lock:
            return [_public(e) for e in self._history]

    def episode(self, episode_id: int) -> dict:
        """One finished episode's summary plus its ``records``; KeyError for an id not kept."""
        with self.lock:
            for e in self._history:
                if e["id"] == episode_id:
                    out = _public(e)
                    out["records"] = [dict(r) for r in e["_records"]]
                    return out
        raise KeyError(f"no finished episode {episode_id!r} is kept")


def _public(summary: dict) -> dict:
    """An episode summary without its private entries, as plain data."""
    return _to_builtin({k: v for k, v in summary.items() if not k.startswith("_")})
