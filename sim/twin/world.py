"""``TwinWorld``: the pymunk physics twin of the capture table, chaser arm and target.

The same task as :class:`sim.env.CaptureEnv` (observation, reward and termination come from
:func:`sim.task.evaluate`, with N = 1), flown in a real physics engine: contacts are physical,
docking creates a rigid pin joint, the post-capture spin comes out of the physics, and the
world can be pushed around. The scene itself is built by :mod:`sim.twin.scene`.

Episode interface (gym-like, one episode, no auto-reset)
--------------------------------------------------------
* ``reset(initial_conditions=None, seed=None) -> obs (16,) float32``: explicit initial
  conditions (validated) or a seeded Table 3 draw, the same draw ``CaptureEnv(1)`` makes.
* ``step(action (6,)) -> (obs, reward, terminated, truncated, info)``: the feed-forward
  controller (:func:`sim.controller.control_effort`) on the state measured from the bodies,
  held over the 0.2 s step and re-applied at every physics sub-step; then the task's verdict.
* ``act(action)`` + ``advance(duration)``: the same step split for a live loop. ``act`` starts a
  0.2 s guidance step; ``advance`` runs physics in small slices and returns the step's
  transition when its 0.2 s complete (``guidance_due`` then says a new action is wanted).
  Between the end of a guidance step and the next ``act`` the last effort stays held.

After the episode ends (any outcome), guidance stops: ``act``/``step`` still advance the
physics, with zero effort, and report reward 0, ``terminated = truncated = False`` and
outcome 0, so an outcome is reported once. Capture also zeroes any held effort.

Post-capture guidance: a guidance with a detumble phase goes on after the pin with
``act_post_capture(base_effort)`` / ``step_post_capture(base_effort)``: a base force and torque
[F_x, F_y, tau_c] held over a 0.2 s step like ``act``'s effort, clipped to the controller's
effort limits, accepted only while captured (a live loop calls it in place of ``act`` when the
world is captured and the guidance declares a post-capture phase). The transitions are the
after-episode ones (h_cmt and the post-capture rate measured from the bodies); fuel goes on
accumulating in the telemetry.

Differences from the analytic model (by design)
-----------------------------------------------
* Joint limits are pymunk ``RotaryLimitJoint``s at +/-90 deg: inelastic and momentum-conserving,
  unlike the analytic model's clamp (which zeroes the joint rate with no momentum exchange).
  A joint counts as "at its limit" for the -5 penalty when ``|q_i| >= pi/2 - limit_tolerance``
  at the end of the step.
* The chaser, links and target collide physically (the arm never with itself). The episode
  still ends on the original's collision predicates (:func:`sim.task.evaluate`), and every
  physical contact is reported as an event.
* The target is a free body: contacts and perturbations can move it.
* Capture is checked at every sub-step: when the end-effector is within the docking radius
  of the port, a ``PivotJoint`` at the current end-effector point and a ``GearJoint`` weld
  link 3 to the target, and three more ``GearJoint``s lock the arm; the solver then runs
  ``capture_iterations`` sweeps for as long as the capture lasts. After
  :meth:`TwinWorld.release_capture` capture re-arms once the end-effector has left the radius.

Evaluation conditions (:mod:`sim.realism`): sensor noise and actuation delay act in
:meth:`TwinWorld.measured_state` and :meth:`TwinWorld.act`; the lab physics (thrusters, plume,
slope, drag, joint friction, centre-of-mass offsets) is :mod:`sim.twin.lab.physics`, set up with each
scene and called before every physics sub-step while the thrusters are in use.

Units are SI and radians throughout (angles in degrees appear only in error messages).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np
import pymunk

from sim import params as P
from sim.controller import control_effort
from sim.geometry import point_on_table, square_within_table
from sim.initial_conditions import InitialConditions, sample
from sim.realism import ActionDelay, Realism, get_realism, realism_generator
from sim.task import REWARD_TERMS, Outcome, evaluate, observe, wrap_angle
from sim.twin.lab.physics import LabPhysics, check_substep
from sim.twin.scene import (
    BODY_NAMES,
    CHASER_BODY_NAMES,
    DOCKING_PORT_SENSOR,
    END_EFFECTOR_SENSOR,
    Scene,
    body_momenta,
    build_scene,
    centre_of_gravity,
    docking_port_point,
    end_effector_point,
    generalised_state,
    pivot_separation,
)
from sim.validation import finite_scalar, finite_vector

ASSEMBLIES = ("chaser", "target")
"""Names accepted by :meth:`TwinWorld.set_pose`."""
MID_WAY = "mid_way"
APPROACHING = "approaching"


@dataclass(frozen=True)
class TwinConfig:
    """Settings of the twin (``docs/twin.md`` explains each default).

    substep: physics sub-step [s]; must divide the 0.2 s guidance step. pymunk integrates to
        first order in it; at 1 ms the twin and CaptureEnv fly a 60 s closed loop within
        0.01 mm at the end-effector (``bench/twin_accuracy.py``).
    iterations: solver iterations (a capture with locked joints needs >= 20 at 1 ms).
    capture_iterations: solver iterations while captured. The locked chain (link 3 is 0.11 kg
        between two 12 kg bodies) needs them: the capture shock rings for ~1.5 s at 30 iterations
        and ~0.3 s at 100, and at 30 the welded pair slowly gains energy until it blows up
        (~20 s after capture, measured: IC 1 with the shipped policy, kinetic energy 1.15 mJ ->
        58 J), while at 100 it holds 1.153 mJ and h/I to every printed digit over 30 s.
    collision_slop: allowed overlap [m] (pymunk's default 0.1 assumes pixels).
    link_radius: half thickness of the arm links' capsules [m] (a modelling choice; the
        original has no arm geometry).
    friction, elasticity: contact coefficients of every shape.
    drag_max_force: force cap of the grab joint [N].
    drag_speed: fastest the grab point moves towards its goal [m/s]. A joint separates by
        about (relative speed x substep) when a limit is hit, so a whipped light link 3 at
        1 m/s reaches ~1 mm; 0.5 m/s keeps every drag under 0.5 mm.
    grab_tolerance: how far from a body's shapes a grab or impulse point may be [m].
    limit_tolerance: a joint within this of +/-90 deg counts as at its limit [rad].
    max_impulse: largest accepted impulse [N s].
    max_target_spin: largest accepted |target spin| [rad/s].
    max_advance: longest accepted :meth:`TwinWorld.advance` slice [s].
    contact_event_limit: how many contact events are kept.
    """

    substep: float = 1.0 / 1000.0
    iterations: int = 30
    capture_iterations: int = 100
    collision_slop: float = 0.001
    link_radius: float = 0.005
    friction: float = 0.5
    elasticity: float = 0.0
    drag_max_force: float = 10.0
    drag_speed: float = 0.5
    grab_tolerance: float = 0.05
    limit_tolerance: float = 1e-3
    max_impulse: float = 1.0
    max_target_spin: float = 1.0
    max_advance: float = 10.0
    contact_event_limit: int = 1000

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"TwinConfig.{name} must be a finite non-negative number, got {value!r}")
        positive = (
            "substep",
            "iterations",
            "capture_iterations",
            "drag_max_force",
            "drag_speed",
            "max_advance",
            "contact_event_limit",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"TwinConfig.{name} must be positive, got {getattr(self, name)!r}")
        ratio = P.CONTROL_DT / self.substep
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"TwinConfig.substep = {self.substep!r} s does not divide the {P.CONTROL_DT} s guidance step"
            )

    @property
    def substeps_per_step(self) -> int:
        """Physics sub-steps per 0.2 s guidance step."""
        return round(P.CONTROL_DT / self.substep)


@dataclass
class Capture:
    """A rigid capture: when it happened [s], the pin point [m], the spin predicted just before
    [rad/s], and the joints that hold it (pin, weld, three arm locks)."""

    time: float
    pin: tuple[float, float]
    predicted_rate: float
    joints: tuple[pymunk.Constraint, ...]


@dataclass
class Grab:
    """A drag in progress: the grabbed body's name, the kinematic mouse body, its joint, the goal [m]."""

    body: str
    mouse: pymunk.Body
    joint: pymunk.PivotJoint
    goal: tuple[float, float]


class TwinWorld:
    """The pymunk twin of one capture episode (see the module docstring).

    Parameters
    ----------
    variant: task variant name or :class:`~sim.params.TaskVariant`, as for CaptureEnv.
    config: :class:`TwinConfig` (physics settings).
    seed: seed of the reset draws (``None``: fresh entropy).
    original_momentum_bugs, reject_zone_starts: as for CaptureEnv.
    realism: an evaluation condition of :mod:`sim.realism` (name or instance; default ``"ideal"``,
        the twin as it is): sensor noise on what the policy and the controller measure (one
        frame per instant, :meth:`measured_state`), actuation delay, the target's mass and
        spin draws, and the lab physics of :mod:`sim.twin.lab.physics`. Its draws use their own
        generator, seeded from ``seed`` as CaptureEnv's. :meth:`set_realism` changes it live.
    """

    def __init__(
        self,
        variant: str | P.TaskVariant = P.DEFAULT_VARIANT,
        config: TwinConfig | None = None,
        *,
        seed: int | None = None,
        original_momentum_bugs: bool = False,
        reject_zone_starts: bool = True,
        realism: str | Realism = "ideal",
    ):
        self.variant = P.get_variant(variant)
        self.config = TwinConfig() if config is None else config
        self.original_momentum_bugs = original_momentum_bugs
        self.reject_zone_starts = reject_zone_starts
        self.realism = get_realism(realism)
        check_substep(self.realism, self.config.substep)
        self.rng = np.random.default_rng(seed)
        self.realism_rng = realism_generator(seed)
        self._scene: Scene | None = None

    # ------------------------------------------------------------------ episode
    def reset(self, initial_conditions: InitialConditions | None = None, seed: int | None = None) -> np.ndarray:
        """Start a new episode; returns the observation (16,) float32.

        Explicit ``initial_conditions`` (one start) are validated and also rejected, with a
        ValueError, when an arm link or the chaser physically overlaps the target; otherwise a
        Table 3 start is drawn (``seed`` reseeds the draw), redrawing the rare ones that overlap.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.realism_rng = realism_generator(seed)
        if initial_conditions is not None:
            initial_conditions.validate()
            if len(initial_conditions) != 1:
                raise ValueError(f"initial_conditions holds {len(initial_conditions)} starts, expected 1")
            scene = self._build(initial_conditions)
            problem = self._overlap(scene, set(CHASER_BODY_NAMES))
            if problem:
                raise ValueError(f"initial conditions {initial_conditions.as_fields()} are infeasible: {problem}")
        else:
            while True:
                ic = sample(self.rng, 1, self.variant, self.reject_zone_starts, self.realism.target_spin_half_range)
                scene = self._build(ic)
                if not self._overlap(scene, set(CHASER_BODY_NAMES)):
                    break
        self._start(scene)
        return self.observation()

    def _build(self, ic: InitialConditions) -> Scene:
        c = self.config
        target_vel = np.array([0.0, 0.0, ic.target_spin[0]])
        return build_scene(
            ic.q[0],
            ic.qd[0],
            ic.target_pose[0],
            target_vel,
            iterations=int(c.iterations),
            collision_slop=c.collision_slop,
            link_radius=c.link_radius,
            friction=c.friction,
            elasticity=c.elasticity,
        )

    def _start(self, scene: Scene) -> None:
        self._scene = scene
        self._target_scale = self.realism.draw_target_scales(self.realism_rng, 1)
        self._lab = LabPhysics(self.realism, scene, self.config.substep)
        self._lab.set_mass_properties(self._target_scale[0])
        self._delay = ActionDelay(self.realism.action_delay_steps, 1)
        self._frame, self._frame_time = None, -1
        self._step_start = (np.zeros(6), np.zeros(6))
        self._substeps = 0
        self._effort = np.zeros(6)
        self._applied = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._effort_on = False
        self._active_substeps = 0
        self._fuel = np.zeros(3)
        self._period_left = 0
        self._steps = 0
        self._midway_armed = True
        self._episode_return = 0.0
        self._return_terms = np.zeros(len(REWARD_TERMS))
        self._episode_over = False
        self._status = APPROACHING
        self._status_times = {APPROACHING: 0.0}
        self._capture: Capture | None = None
        self._capture_armed = True
        self._dock_pending = False
        self._grab: Grab | None = None
        self._slice_debt = 0.0
        self._contacts: deque = deque(maxlen=int(self.config.contact_event_limit))
        self._contact_count = 0
        self._step_contacts_from = 0
        scene.space.on_collision(None, None, begin=self._contact_begin, separate=self._contact_end)
        scene.space.on_collision(
            END_EFFECTOR_SENSOR,
            DOCKING_PORT_SENSOR,
            pre_solve=self._in_docking_radius,
            separate=self._left_docking_radius,
        )

    def set_realism(self, realism: str | Realism) -> None:
        """Switch the evaluation condition live (a name or a :class:`~sim.realism.Realism`, validated
        before anything changes). Noise, the lab physics and the thrusters act from the next
        sub-step; a new delay starts empty (zero actions); the target's mass draw, the
        centre-of-mass offsets and the spin range take effect at the next reset."""
        condition = get_realism(realism)
        check_substep(condition, self.config.substep)
        self.realism = condition
        if self._scene is None:
            return
        self._lab.detach()
        self._lab = LabPhysics(condition, self._scene, self.config.substep)
        self._lab.hold(self._effort)
        self._delay = ActionDelay(condition.action_delay_steps, 1)
        self._frame_time = -1

    def lab_readout(self) -> dict:
        """The lab physics now (plain data, SI): ``realism`` (its settings), ``thrusters_open`` (8,)
        bool, ``on_times`` (8,) [s] of the present modulation period, ``desired_wrench`` and
        ``achieved_wrench`` (3,) body frame [N, N, N m], ``plume_force`` (3,) world [N, N, N m],
        ``thruster_impulse`` [N s], ``linear_impulse`` {thrusters, plume} (2,) [N s] and
        ``angular_impulse`` {thrusters, plume} about the world origin [N m s] so far this episode.
        The thrusters' layout is :data:`sim.twin.lab.thrusters.LAYOUT`."""
        self._require_scene()
        return {"realism": self.realism.settings(), **self._lab.telemetry()}

    def _require_scene(self) -> Scene:
        if self._scene is None:
            raise ValueError("the twin has no world yet: call reset() first")
        return self._scene

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._substeps * self.config.substep

    @property
    def captured(self) -> bool:
        """The target is rigidly pinned to the end-effector."""
        return self._capture is not None

    @property
    def status(self) -> str:
        """approaching, mid_way, captured, collided, off_table or timeout. The task's verdict comes
        at the end of each guidance step; a pin that forms inside a step reads captured at once."""
        if self._capture is not None and not self._episode_over:
            return Outcome.CAPTURED.label
        return self._status

    @property
    def episode_over(self) -> bool:
        """The episode has an outcome; guidance has stopped, the physics goes on."""
        return self._episode_over

    @property
    def guidance_due(self) -> bool:
        """No guidance step is in progress: :meth:`act` may start one."""
        return self._period_left == 0

    def generalised_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q (6,), qd (6,), target_pose (3,), target_vel (3,))`` measured from the bodies."""
        return generalised_state(self._require_scene())

    def measured_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The state as the sensors read it now, the one the policy and the controller use:
        :meth:`generalised_state` plus the condition's noise, one frame per simulated instant."""
        if not self.realism.noisy:
            return self.generalised_state()
        if self._frame_time != self._substeps:
            true = (x[None] for x in self.generalised_state())
            self._frame = tuple(x[0] for x in self.realism.measure(self.realism_rng, *true))
            self._frame_time = self._substeps
        return self._frame

    def observation(self) -> np.ndarray:
        """The task's 16-D normalised observation (16,) float32 of the measured state."""
        q, qd, tp, tv = self.measured_state()
        return observe(q[None], qd[None], tp[None], tv[None])[0]

    def act(self, action) -> np.ndarray:
        """Start a 0.2 s guidance step with ``action`` (6,) (desired accelerations; finite values
        beyond the bounds are clipped). Returns the held effort u (6,) [N, N m]: the controller's
        output on the measured state, or zeros once the episode is over or the target captured.
        """
        self._require_scene()
        a = np.clip(finite_vector("action", action, 6), -P.ACTION_BOUNDS, P.ACTION_BOUNDS)
        self._require_idle()
        a = self._delay(a[None])[0]
        if self._episode_over or self.captured:
            effort = np.zeros(6)
        else:
            q, qd, _, _ = self.measured_state()
            effort = control_effort(q[None], qd[None], a[None])[0]
        self._start_step(effort, a)
        return effort.copy()

    def act_post_capture(self, base_effort) -> np.ndarray:
        """Start a 0.2 s post-capture guidance step holding the base effort ``base_effort`` (3,) =
        [F_x, F_y, tau_c] [N, N m] on the captured body (finite values beyond
        :data:`sim.params.EFFORT_LIMITS` are clipped to them; the locked joints get no torque).
        Refused (ValueError) unless the target is captured. Returns the held effort u (6,)."""
        self._require_scene()
        e = finite_vector("base effort", base_effort, 3)
        if not self.captured:
            raise ValueError("post-capture guidance needs a captured target (the pin is not made)")
        self._require_idle()
        u = np.zeros(6)
        u[:3] = np.clip(e, -P.EFFORT_LIMITS[:3], P.EFFORT_LIMITS[:3])
        self._start_step(u, np.zeros(6))
        return u.copy()

    def _require_idle(self) -> None:
        if self._period_left:
            raise ValueError(
                f"a guidance step is in progress ({self._period_left * self.config.substep:.3f} s left): "
                "advance() until guidance_due"
            )

    def _start_step(self, effort: np.ndarray, desired: np.ndarray) -> None:
        """Hold ``effort`` (6,) for one guidance step flown to the desired accelerations ``desired`` (6,)."""
        self._step_start = (desired, self.generalised_state()[1])
        self._hold(effort)
        self._period_left = self.config.substeps_per_step
        self._step_contacts_from = self._contact_count

    def hold_effort(self, effort) -> None:
        """Hold a generalised effort u = [F_x, F_y, tau_c, tau_1, tau_2, tau_3] (6,) [N, N m]
        directly, bypassing the controller, until the next act()/hold_effort() or a capture.
        Refused while a guidance step is in progress."""
        self._require_scene()
        u = finite_vector("effort", effort, 6)
        if self._period_left:
            raise ValueError("a guidance step is in progress: hold_effort() would override the guidance")
        self._hold(u)

    def _hold(self, u: np.ndarray) -> None:
        self._flush_fuel()
        self._effort = np.array(u, dtype=float)
        fx, fy, tc, t1, t2, t3 = (float(v) for v in u)
        # A joint torque acts +tau on the child and -tau on the parent.
        self._applied = (fx, fy, tc - t1, t1 - t2, t2 - t3, t3)
        self._effort_on = bool(np.any(u != 0.0))
        self._lab.hold(self._effort)

    def _flush_fuel(self) -> None:
        if self._active_substeps:
            u = self._effort
            rates = np.array([math.hypot(u[0], u[1]), abs(u[2]), float(np.abs(u[3:]).sum())])
            self._fuel += rates * (self._active_substeps * self.config.substep)
            self._active_substeps = 0

    def advance(self, duration: float):
        """Run the physics for ``duration`` [s] (0 .. max_advance), in whole sub-steps; the
        fractions left over are carried to the next call, so many small real-time slices add up
        exactly. Returns the transition ``(obs, reward, terminated, truncated, info)`` if the
        guidance step in progress completed inside this slice (the task is evaluated exactly at
        its 0.2 s boundary), else ``None``."""
        self._require_scene()
        d = finite_scalar("duration", duration)
        if not 0.0 <= d <= self.config.max_advance:
            raise ValueError(f"duration = {d} s is outside [0, {self.config.max_advance}] s")
        total = self._slice_debt + d / self.config.substep
        n = math.floor(total + 1e-9)
        self._slice_debt = max(total - n, 0.0)
        transition = None
        if self._period_left and n >= self._period_left:
            n -= self._period_left
            self._run(self._period_left)
            transition = self._finish_step()
        elif self._period_left:
            self._period_left -= n
            self._run(n)
            n = 0
        self._run(n)
        return transition

    def step(self, action):
        """One 0.2 s guidance step: ``act(action)`` then exactly one step of physics.
        Returns ``(obs (16,), reward, terminated, truncated, info)``."""
        self.act(action)
        return self._complete_step()

    def step_post_capture(self, base_effort):
        """One 0.2 s post-capture guidance step: ``act_post_capture(base_effort)`` then one step of
        physics. Returns the transition, as :meth:`step` does after the episode."""
        self.act_post_capture(base_effort)
        return self._complete_step()

    def _complete_step(self):
        self._run(self._period_left)
        return self._finish_step()

    def _finish_step(self):
        """The task's verdict on the state at a guidance-step boundary (the episode's last step
        included); after the episode, a transition with no reward whose h_cmt, post-capture
        rate and docking distance are measured from the bodies."""
        self._period_left = 0
        q, qd, tp, tv = self.generalised_state()
        at_limit = np.abs(q[3:]) >= P.JOINT_LIMIT - self.config.limit_tolerance
        outcome, reward, collision = Outcome.RUNNING, 0.0, 0
        if not self._episode_over:
            self._steps += 1
            result = evaluate(
                q[None],
                qd[None],
                tp[None],
                tv[None],
                np.array([at_limit.sum()]),
                np.array([self._midway_armed]),
                np.array([self._steps]),
                self.variant,
                self.original_momentum_bugs,
                target_scale=self._target_scale if (self._target_scale != 1.0).any() else None,
            )
            outcome, reward = Outcome(int(result.outcome[0])), float(result.reward[0])
            collision = int(result.collision[0])
            h, rate = float(result.h_cmt[0]), float(result.post_capture_rate[0])
            distance = float(result.docking_distance[0])
            if self._midway_armed and not result.midway_armed[0]:
                self._set_status(MID_WAY)
            self._midway_armed = bool(result.midway_armed[0])
            self._episode_return += reward
            self._return_terms += result.reward_terms[0]
            if outcome != Outcome.RUNNING:
                self._episode_over = True
                self._set_status(outcome.label)
                self._hold(np.zeros(6))
        else:
            momenta = body_momenta(self._scene)
            h, rate = momenta.angular["total"], momenta.angular["total"] / momenta.inertia_total
            distance = float((end_effector_point(self._scene) - docking_port_point(self._scene)).length)
        new = self._contact_count - self._step_contacts_from
        info = {
            "outcome": int(outcome),
            "collision": collision,
            "h_cmt": h,
            "post_capture_rate": rate,
            "docking_distance": distance,
            "target_spin": float(tv[2]),
            "episode_return": self._episode_return,
            "episode_length": self._steps,
            "task_reward": reward,
            "joints_at_limit": at_limit,
            "status": self.status,
            "time": self.time,
            "captured": self.captured,
            "episode_over": self._episode_over,
            "effort": self._effort.copy(),
            "desired_acceleration": self._step_start[0].copy(),
            "achieved_acceleration": (qd - self._step_start[1]) / P.CONTROL_DT,
            "contacts": list(self._contacts)[-new:] if new else [],
        }
        terminated = outcome in (Outcome.CAPTURED, Outcome.COLLIDED, Outcome.OFF_TABLE)
        truncated = outcome == Outcome.TIMEOUT
        return self.observation(), reward, terminated, truncated, info

    def _set_status(self, status: str) -> None:
        self._status = status
        self._status_times.setdefault(status, self.time)

    # ------------------------------------------------------------------ physics loop
    def _run(self, n: int) -> None:
        """``n`` physics sub-steps with the held effort and the grab; a capture flagged by the
        sensors during a sub-step is made right after it."""
        if n <= 0:
            return
        scene = self._scene
        space, dt = scene.space, self.config.substep
        base, l1, l2, l3, _ = scene.ordered()
        lab = self._lab
        for _ in range(n):
            if self._grab is not None:
                self._move_mouse(dt)
            if self._effort_on:
                fx, fy, t0, t1, t2, t3 = self._applied
                if not lab.drives_base:
                    base.force = (fx, fy)
                    base.torque = t0
                l1.torque = t1
                l2.torque = t2
                l3.torque = t3
                self._active_substeps += 1
            if lab.firing:
                lab.substep()
            space.step(dt)
            self._substeps += 1
            if self._dock_pending:
                self._attach()

    def _attach(self) -> None:
        """Pin the end-effector to the target where it is now, and lock the arm."""
        scene = self._scene
        b = scene.bodies
        momenta = body_momenta(scene)
        predicted = momenta.angular["total"] / momenta.inertia_total
        link3, target = b["link3"], b["target"]
        ee = end_effector_point(scene)
        pin = pymunk.PivotJoint(link3, target, ee)
        pin.collide_bodies = False
        weld = pymunk.GearJoint(link3, target, target.angle - link3.angle, 1.0)
        chain = [b[n] for n in CHASER_BODY_NAMES]
        locks = [pymunk.GearJoint(p, c, c.angle - p.angle, 1.0) for p, c in itertools.pairwise(chain)]
        scene.space.add(pin, weld, *locks)
        scene.space.iterations = int(self.config.capture_iterations)
        self._dock_pending = False
        self._capture = Capture(self.time, (float(ee.x), float(ee.y)), predicted, (pin, weld, *locks))
        self._hold(np.zeros(6))

    def release_capture(self) -> None:
        """Remove the capture pin and the arm locks. Capture re-arms once the end-effector has
        left the docking radius. ValueError if nothing is captured."""
        self._require_scene()
        if self._capture is None:
            raise ValueError("release_capture(): the target is not captured")
        self._scene.space.remove(*self._capture.joints)
        self._scene.space.iterations = int(self.config.iterations)
        self._capture = None
        self._capture_armed = False

    # ------------------------------------------------------------------ contacts
    def _in_docking_radius(self, arbiter, space, data) -> None:
        """Sensors touch: capture (after this sub-step) if armed and strictly within the radius."""
        if self._capture is None and self._capture_armed and not self._dock_pending:
            gap = (end_effector_point(self._scene) - docking_port_point(self._scene)).length
            self._dock_pending = gap < P.DOCKING_RADIUS

    def _left_docking_radius(self, arbiter, space, data) -> None:
        self._capture_armed = True

    def _contact_event(self, kind: str, arbiter: pymunk.Arbiter) -> None:
        a, b = arbiter.shapes
        if a.sensor or b.sensor:
            return
        points = arbiter.contact_point_set.points if kind == "begin" else ()
        self._contacts.append(
            {
                "time": (self._substeps + 1) * self.config.substep,
                "event": kind,
                "bodies": (self._scene.names.get(a.body, "?"), self._scene.names.get(b.body, "?")),
                "point": (float(points[0].point_a.x), float(points[0].point_a.y)) if points else None,
            }
        )
        self._contact_count += 1

    def _contact_begin(self, arbiter, space, data) -> None:
        self._contact_event("begin", arbiter)

    def _contact_end(self, arbiter, space, data) -> None:
        self._contact_event("end", arbiter)

    # ------------------------------------------------------------------ perturbations
    def _body(self, name: str) -> pymunk.Body:
        scene = self._require_scene()
        if name not in scene.bodies:
            raise ValueError(f"unknown body {name!r}; expected one of {BODY_NAMES}")
        return scene.bodies[name]

    def _near_body(self, body: pymunk.Body, point: np.ndarray, what: str) -> None:
        distance = min(shape.point_query(tuple(point)).distance for shape in body.shapes if not shape.sensor)
        if distance > self.config.grab_tolerance:
            raise ValueError(
                f"{what} {point.tolist()} m is {distance:.3f} m from {self._scene.names[body]!r} "
                f"(more than {self.config.grab_tolerance} m)"
            )

    def grab(self, body_name: str, world_point) -> None:
        """Grab ``body_name`` at ``world_point`` (2,) [m] (on or within grab_tolerance of it) with a
        kinematic mouse body and a pivot of finite max_force; replaces any earlier grab."""
        body = self._body(body_name)
        p = finite_vector("grab point", world_point, 2)
        self._near_body(body, p, "grab point")
        self.release_grab()
        mouse = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        mouse.position = (float(p[0]), float(p[1]))
        joint = pymunk.PivotJoint(mouse, body, (0.0, 0.0), body.world_to_local(mouse.position))
        joint.max_force = self.config.drag_max_force
        self._scene.space.add(joint)
        self._grab = Grab(body_name, mouse, joint, (float(p[0]), float(p[1])))

    def drag_to(self, world_point) -> None:
        """Move the grab point towards ``world_point`` (2,) [m] on the table, at up to drag_speed."""
        self._require_scene()
        p = finite_vector("drag point", world_point, 2)
        if self._grab is None:
            raise ValueError("drag_to(): nothing is grabbed; call grab() first")
        if not point_on_table(p[None])[0]:
            raise ValueError(f"drag point {p.tolist()} m is off the {P.TABLE_X} x {P.TABLE_Y} m table")
        self._grab.goal = (float(p[0]), float(p[1]))

    def release_grab(self) -> bool:
        """Let go of the grabbed body; returns whether anything was grabbed."""
        self._require_scene()
        if self._grab is None:
            return False
        self._scene.space.remove(self._grab.joint)
        self._grab = None
        return True

    def _move_mouse(self, dt: float) -> None:
        mouse = self._grab.mouse
        delta = pymunk.Vec2d(*self._grab.goal) - mouse.position
        reach = self.config.drag_speed * dt
        if delta.length > reach:
            delta = delta * (reach / delta.length)
        mouse.velocity = delta / dt  # the joint sees the mouse's motion, not only its position error
        mouse.position = mouse.position + delta

    def _assembly(self, name: str) -> list[str]:
        if self.captured:
            return list(BODY_NAMES)
        return list(CHASER_BODY_NAMES) if name == "chaser" else ["target"]

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Teleport a whole connected assembly rigidly: ``'chaser'`` (base and arm) or ``'target'``,
        so that its reference body (the base or the target) lands at (x, y) [m] with attitude
        ``angle`` [rad] (reached by the shortest rotation, so raw angles stay continuous).
        Velocities turn with the assembly. A captured target and the chaser move together.
        A grab on a moved body is released. Rejected (world unchanged) when a square would leave
        the table or a moved shape would overlap an unmoved one."""
        scene = self._require_scene()
        if assembly not in ASSEMBLIES:
            raise ValueError(f"unknown assembly {assembly!r}; expected one of {ASSEMBLIES}")
        x, y, angle = (finite_scalar(n, v) for n, v in (("x", x), ("y", y), ("angle", angle)))
        names = self._assembly(assembly)
        reference = scene.bodies[assembly]
        turn = float(wrap_angle(np.array(angle - reference.angle)))
        origin = reference.position
        saved = {n: (scene.bodies[n].position, scene.bodies[n].angle, scene.bodies[n].velocity) for n in names}
        for n in names:
            body = scene.bodies[n]
            body.position = pymunk.Vec2d(x, y) + (body.position - origin).rotated(turn)
            body.angle = body.angle + turn
            body.velocity = body.velocity.rotated(turn)
            scene.space.reindex_shapes_for_body(body)
        problem = self._pose_problem(scene, set(names))
        if problem:
            for n, (position, body_angle, velocity) in saved.items():
                body = scene.bodies[n]
                body.position, body.angle, body.velocity = position, body_angle, velocity
                scene.space.reindex_shapes_for_body(body)
            raise ValueError(f"set_pose({assembly!r}, {x}, {y}, {angle}) rejected: {problem}")
        if self._grab is not None and self._grab.body in names:
            self.release_grab()

    def _pose_problem(self, scene: Scene, moved: set[str]) -> str | None:
        for name in ("chaser", "target"):
            if name in moved:
                body = scene.bodies[name]
                pose = np.array([[body.position.x, body.position.y, body.angle]])
                if not square_within_table(pose)[0]:
                    return f"the {name} at ({pose[0, 0]:.3f}, {pose[0, 1]:.3f}) m would not be wholly on the table"
        return self._overlap(scene, moved)

    def _overlap(self, scene: Scene, moved: set[str]) -> str | None:
        """Describe the first overlap deeper than the collision slop between a shape of the
        ``moved`` bodies and another body's shape, or None."""
        for name in sorted(moved):
            for shape in scene.bodies[name].shapes:
                if shape.sensor:
                    continue
                for hit in scene.space.shape_query(shape):
                    other = scene.names.get(hit.shape.body)
                    if other in moved or hit.shape.sensor:
                        continue
                    depth = -min((p.distance for p in hit.contact_point_set.points), default=0.0)
                    if depth > self.config.collision_slop:
                        return f"{name} would overlap {other} by {depth * 1000:.1f} mm"
        return None

    def apply_impulse(self, body_name: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body_name`` at ``point`` (2,) [m] (default: its centre
        of mass); |impulse| is limited to max_impulse."""
        body = self._body(body_name)
        j = finite_vector("impulse", impulse, 2)
        if np.hypot(*j) > self.config.max_impulse:
            raise ValueError(f"impulse {j.tolist()} N s exceeds max_impulse = {self.config.max_impulse} N s")
        if point is None:
            p = np.array(centre_of_gravity(body))
        else:
            p = finite_vector("impulse point", point, 2)
            self._near_body(body, p, "impulse point")
        body.apply_impulse_at_world_point((float(j[0]), float(j[1])), (float(p[0]), float(p[1])))

    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin rate [rad/s] (|rate| <= max_target_spin); refused once captured."""
        rate = finite_scalar("target spin", rad_s)
        target = self._body("target")
        if abs(rate) > self.config.max_target_spin:
            raise ValueError(f"target spin {rate} rad/s exceeds max_target_spin = {self.config.max_target_spin} rad/s")
        if self.captured:
            raise ValueError("set_target_spin(): the target is captured; release_capture() first")
        target.angular_velocity = rate

    def stop_target(self) -> None:
        """Bring the free target to rest (the paper's second perturbation); refused once captured."""
        target = self._body("target")
        if self.captured:
            raise ValueError("stop_target(): the target is captured; release_capture() first")
        target.velocity = (0.0, 0.0)
        target.angular_velocity = 0.0

    # ------------------------------------------------------------------ state and telemetry
    def state(self) -> dict:
        """Plain-data snapshot: time, generalised state and every body's pose and velocity."""
        scene = self._require_scene()
        q, qd, tp, tv = self.generalised_state()
        bodies = {
            name: {
                "position": (float(b.position.x), float(b.position.y)),
                "angle": float(b.angle),
                "velocity": (float(b.velocity.x), float(b.velocity.y)),
                "angular_velocity": float(b.angular_velocity),
            }
            for name, b in scene.bodies.items()
        }
        ee, port = end_effector_point(scene), docking_port_point(scene)
        return {
            "time": self.time,
            "q": q.tolist(),
            "qd": qd.tolist(),
            "target_pose": tp.tolist(),
            "target_velocity": tv.tolist(),
            "bodies": bodies,
            "end_effector": (float(ee.x), float(ee.y)),
            "docking_port": (float(port.x), float(port.y)),
        }

    def telemetry(self) -> dict:
        """Everything the playground shows, as plain data (SI units, radians).

        Momentum, energy and the combined centre of mass are measured from the bodies
        (:func:`sim.twin.scene.body_momenta`). Keys:

        * ``state`` (see :meth:`state`);
        * ``linear_momentum`` {chaser, target, total} (2,) [kg m/s]; ``angular_momentum``
          {chaser, target, total} about the combined centre of mass [N m s]; ``inertia_total``
          [kg m^2]; ``kinetic_energy`` [J]; ``combined_com`` (2,) [m];
        * ``post_capture_rate`` {predicted (h_cmt / I_total now), at_capture, measured (the
          target's spin once captured, else None)} [rad/s];
        * ``fuel`` {force: integral of |F| dt [N s], base_torque: integral of |tau_c| dt,
          joint_torque: integral of sum |tau_i| dt [N m s]}; ``effort`` (6,);
        * ``status``, ``status_times`` {status: first time [s]}; ``episode`` {steps, return,
          return_terms {each of :data:`sim.task.REWARD_TERMS`: its sum so far}, midway_armed, over};
          ``capture`` (None or {time, pin, predicted_rate});
        * ``grab`` (None or {body, goal, point}); ``docking_distance`` [m]; ``joints_at_limit``
          (3,); ``joint_separation`` [m] (largest pivot-anchor gap); ``contacts`` (events
          {time, event begin|end, bodies, point}); ``lab`` (:meth:`lab_readout`).
        """
        scene = self._require_scene()
        self._flush_fuel()
        momenta = body_momenta(scene)
        state = self.state()
        q = np.array(state["q"])
        ee, port = np.array(state["end_effector"]), np.array(state["docking_port"])
        pivots = list(scene.arm_pivots) + ([self._capture.joints[0]] if self._capture else [])
        grab = None
        if self._grab is not None:
            g = self._grab
            grab = {"body": g.body, "goal": g.goal, "point": (float(g.mouse.position.x), float(g.mouse.position.y))}
        return {
            "state": state,
            "linear_momentum": {k: v.tolist() for k, v in momenta.linear.items()},
            "angular_momentum": momenta.angular,
            "inertia_total": momenta.inertia_total,
            "kinetic_energy": momenta.kinetic_energy,
            "combined_com": momenta.combined_com.tolist(),
            "post_capture_rate": {
                "predicted": momenta.angular["total"] / momenta.inertia_total,
                "at_capture": self._capture.predicted_rate if self._capture else None,
                "measured": state["target_velocity"][2] if self._capture else None,
            },
            "fuel": {
                "force": float(self._fuel[0]),
                "base_torque": float(self._fuel[1]),
                "joint_torque": float(self._fuel[2]),
            },
            "effort": self._effort.tolist(),
            "status": self.status,
            "status_times": dict(self._status_times),
            "episode": {
                "steps": self._steps,
                "return": self._episode_return,
                "return_terms": dict(zip(REWARD_TERMS, self._return_terms.tolist(), strict=True)),
                "midway_armed": self._midway_armed,
                "over": self._episode_over,
            },
            "capture": None
            if self._capture is None
            else {"time": self._capture.time, "pin": self._capture.pin, "predicted_rate": self._capture.predicted_rate},
            "grab": grab,
            "docking_distance": float(np.linalg.norm(ee - port)),
            "joints_at_limit": (np.abs(q[3:]) >= P.JOINT_LIMIT - self.config.limit_tolerance).tolist(),
            "joint_separation": max(pivot_separation(j) for j in pivots),
            "contacts": list(self._contacts),
            "lab": self.lab_readout(),
        }
