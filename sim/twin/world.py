"""``TwinWorld``: the pymunk physics twin of the capture table, chaser arm and target.

The same task as :class:`sim.env.CaptureEnv` (observation, reward and termination come from
:func:`sim.task.evaluate`, with N = 1), flown in a real physics engine: contacts are physical,
docking creates a rigid pin joint, the post-capture spin comes out of the physics, and the
world can be pushed around.

``TwinWorld`` composes the parts of the package: the scene (:mod:`sim.twin.scene`), its settings
(:mod:`sim.twin.config`), the capture pin and the grab joint (:mod:`sim.twin.capture`), the
perturbations (:mod:`sim.twin.perturbations`), the contact log, episode record and read views
(:mod:`sim.twin.telemetry`) and the lab physics (:mod:`sim.twin.lab.physics`); it holds the
guidance step itself (controller, held effort, fuel, the task's verdict) and the physics loop.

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
  of the port, a pin welds link 3 to the target and the arm locks (:mod:`sim.twin.capture`).
  After :meth:`TwinWorld.release_capture` capture re-arms once the end-effector has left the radius.

Evaluation conditions (:mod:`sim.realism`): sensor noise and actuation delay act in
:meth:`TwinWorld.measured_state` and :meth:`TwinWorld.act`; the lab physics (thrusters, plume,
slope, drag, joint friction, centre-of-mass offsets) is :mod:`sim.twin.lab.physics`, set up with each
scene and called before every physics sub-step while the thrusters are in use.

Units are SI and radians throughout (angles in degrees appear only in error messages).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sim import params as P
from sim.controller import TrackingController
from sim.initial_conditions import InitialConditions, sample
from sim.realism import ActionDelay, Realism, get_realism, realism_generator
from sim.task import Outcome, evaluate, observe
from sim.twin.capture import Docking
from sim.twin.config import TwinConfig
from sim.twin.lab.physics import LabPhysics, check_substep
from sim.twin.perturbations import ASSEMBLIES, Perturbations, overlap
from sim.twin.scene import (
    CHASER_BODY_NAMES,
    Scene,
    body_momenta,
    build_scene,
    docking_port_point,
    end_effector_point,
    generalised_state,
    set_force,
    set_torque,
)
from sim.twin.telemetry import MID_WAY, ContactLog, EpisodeRecord, state_view, telemetry_view
from sim.validation import finite_scalar, finite_vector

__all__ = ["ASSEMBLIES", "TwinConfig", "TwinWorld"]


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
        self._controller = TrackingController(1, self.config.tracking_gain)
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
        chaser, slop = set(CHASER_BODY_NAMES), self.config.collision_slop
        if initial_conditions is not None:
            initial_conditions.validate()
            if len(initial_conditions) != 1:
                raise ValueError(f"initial_conditions holds {len(initial_conditions)} starts, expected 1")
            scene = self._build(initial_conditions)
            problem = overlap(scene, chaser, slop)
            if problem:
                raise ValueError(f"initial conditions {initial_conditions.as_fields()} are infeasible: {problem}")
        else:
            while True:
                ic = sample(self.rng, 1, self.variant, self.reject_zone_starts, self.realism.target_spin_half_range)
                scene = self._build(ic)
                if not overlap(scene, chaser, slop):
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
        c = self.config
        self._scene = scene
        self._target_scale = self.realism.draw_target_scales(self.realism_rng, 1)
        self._lab = LabPhysics(self.realism, scene, c.substep)
        self._lab.set_mass_properties(self._target_scale[0])
        self._delay = ActionDelay(self.realism.action_delay_steps, 1)
        self._controller.reset()
        self._frame, self._frame_time = None, -1
        self._step_start = (np.zeros(6), np.zeros(6))
        self._substeps = 0
        self._effort = np.zeros(6)
        self._applied = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._effort_on = False
        self._active_substeps = 0
        self._fuel = np.zeros(3)
        self._period_left = 0
        self._record = EpisodeRecord()
        self._slice_debt = 0.0
        self._contacts = ContactLog(scene, int(c.contact_event_limit), lambda: (self._substeps + 1) * c.substep)
        self._step_contacts_from = 0
        self._docking = Docking(scene, c)
        self._perturbations = Perturbations(scene, c, self._docking)

    @property
    def tracking_gain(self) -> float:
        """The controller's tracking feedback k flown now (:class:`sim.controller.TrackingController`; 0: the original)."""
        return self._controller.gain

    def set_tracking_gain(self, gain) -> None:
        """Fly the controller with tracking feedback ``gain`` (k in [0, 1], validated before anything
        changes; ValueError naming ``tracking_gain``) from the next guidance step, its integral
        starting at zero; ``config.tracking_gain`` follows."""
        controller = TrackingController(1, gain)
        self.config = dataclasses.replace(self.config, tracking_gain=controller.gain)
        self._controller = controller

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

    def jets(self) -> dict:
        """What a drawing of the thrusters needs, cheaper than :meth:`lab_readout` (drawn every frame):
        ``thrusters_open`` (8,) tuple of bool, ``plume_efficiency`` and ``plume_half_angle`` [rad]."""
        self._require_scene()
        return {
            "thrusters_open": tuple(self._lab.thrusters_open().tolist()),
            "plume_efficiency": self.realism.plume_efficiency,
            "plume_half_angle": self.realism.plume_half_angle,
        }

    def _require_scene(self) -> Scene:
        if self._scene is None:
            raise ValueError("the twin has no world yet: call reset() first")
        return self._scene

    # ------------------------------------------------------------------ read views
    @property
    def scene(self) -> Scene:
        """The pymunk scene of the episode (bodies, joints, space); ValueError before reset()."""
        return self._require_scene()

    @property
    def lab(self) -> LabPhysics:
        """The lab physics flying the present condition; ValueError before reset()."""
        self._require_scene()
        return self._lab

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._substeps * self.config.substep

    @property
    def captured(self) -> bool:
        """The target is rigidly pinned to the end-effector."""
        return self._docking.capture is not None

    @property
    def status(self) -> str:
        """approaching, mid_way, captured, collided, off_table or timeout. The task's verdict comes
        at the end of each guidance step; a pin that forms inside a step reads captured at once."""
        if self._docking.capture is not None and not self._record.over:
            return Outcome.CAPTURED.label
        return self._record.status

    @property
    def episode_over(self) -> bool:
        """The episode has an outcome; guidance has stopped, the physics goes on."""
        return self._record.over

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

    def state(self) -> dict:
        """Plain-data snapshot: time, generalised state and every body's pose and velocity."""
        return state_view(self._require_scene(), self.time, self.generalised_state())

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
        return telemetry_view(
            scene,
            self.state(),
            capture=self._docking.capture,
            grab=self._perturbations.grabbed,
            record=self._record,
            status=self.status,
            fuel=self._fuel,
            effort=self._effort,
            contacts=self._contacts,
            lab=self.lab_readout(),
            limit_tolerance=self.config.limit_tolerance,
        )

    # ------------------------------------------------------------------ guidance steps
    def act(self, action) -> np.ndarray:
        """Start a 0.2 s guidance step with ``action`` (6,) (desired accelerations; finite values
        beyond the bounds are clipped). Returns the held effort u (6,) [N, N m]: the controller's
        output on the measured state, or zeros once the episode is over or the target captured.
        """
        self._require_scene()
        a = np.clip(finite_vector("action", action, 6), -P.ACTION_BOUNDS, P.ACTION_BOUNDS)
        self._require_idle()
        a = self._delay(a[None])[0]
        if self._record.over or self.captured:
            effort = np.zeros(6)
        else:
            q, qd, _, _ = self.measured_state()
            effort = self._controller(q[None], qd[None], a[None])[0]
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
        self._step_contacts_from = self._contacts.count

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
        record = self._record
        outcome, reward, collision = Outcome.RUNNING, 0.0, 0
        if not record.over:
            record.steps += 1
            result = evaluate(
                q[None],
                qd[None],
                tp[None],
                tv[None],
                np.array([at_limit.sum()]),
                np.array([record.midway_armed]),
                np.array([record.steps]),
                self.variant,
                self.original_momentum_bugs,
                target_scale=self._target_scale if (self._target_scale != 1.0).any() else None,
            )
            outcome, reward = Outcome(int(result.outcome[0])), float(result.reward[0])
            collision = int(result.collision[0])
            h, rate = float(result.h_cmt[0]), float(result.post_capture_rate[0])
            distance = float(result.docking_distance[0])
            if record.midway_armed and not result.midway_armed[0]:
                record.set_status(MID_WAY, self.time)
            record.midway_armed = bool(result.midway_armed[0])
            record.episode_return += reward
            record.return_terms += result.reward_terms[0]
            if outcome != Outcome.RUNNING:
                record.over = True
                record.set_status(outcome.label, self.time)
                self._hold(np.zeros(6))
        else:
            momenta = body_momenta(self._scene)
            h, rate = momenta.angular["total"], momenta.angular["total"] / momenta.inertia_total
            distance = float((end_effector_point(self._scene) - docking_port_point(self._scene)).length)
        info = {
            "outcome": int(outcome),
            "collision": collision,
            "h_cmt": h,
            "post_capture_rate": rate,
            "docking_distance": distance,
            "target_spin": float(tv[2]),
            "episode_return": record.episode_return,
            "episode_length": record.steps,
            "task_reward": reward,
            "joints_at_limit": at_limit,
            "status": self.status,
            "time": self.time,
            "captured": self.captured,
            "episode_over": record.over,
            "effort": self._effort.copy(),
            "desired_acceleration": self._step_start[0].copy(),
            "achieved_acceleration": (qd - self._step_start[1]) / P.CONTROL_DT,
            "contacts": self._contacts.since(self._step_contacts_from),
        }
        terminated = outcome in (Outcome.CAPTURED, Outcome.COLLIDED, Outcome.OFF_TABLE)
        truncated = outcome == Outcome.TIMEOUT
        return self.observation(), reward, terminated, truncated, info

    # ------------------------------------------------------------------ physics loop
    def _run(self, n: int) -> None:
        """``n`` physics sub-steps with the held effort and the grab; a capture flagged by the
        sensors during a sub-step is made right after it."""
        if n <= 0:
            return
        scene, docking, perturbations = self._scene, self._docking, self._perturbations
        space, dt = scene.space, self.config.substep
        base, l1, l2, l3, _ = scene.ordered()
        lab = self._lab
        for _ in range(n):
            if perturbations.grabbed is not None:
                perturbations.move_grab(dt)
            if self._effort_on:
                fx, fy, t0, t1, t2, t3 = self._applied
                if not lab.drives_base:
                    set_force(base, (fx, fy))
                    set_torque(base, t0)
                set_torque(l1, t1)
                set_torque(l2, t2)
                set_torque(l3, t3)
                self._active_substeps += 1
            if lab.firing:
                lab.substep()
            space.step(dt)
            self._substeps += 1
            if docking.pending:
                docking.attach(self.time)
                self._hold(np.zeros(6))

    def release_capture(self) -> None:
        """Remove the capture pin and the arm locks. Capture re-arms once the end-effector has
        left the docking radius. ValueError if nothing is captured."""
        self._require_scene()
        self._docking.release()

    # ------------------------------------------------------------------ perturbations (sim.twin.perturbations)
    def _perturb(self) -> Perturbations:
        self._require_scene()
        return self._perturbations

    def grab(self, body_name: str, world_point) -> None:
        """Grab ``body_name`` at ``world_point`` (2,) [m]; see :meth:`Perturbations.grab`."""
        self._perturb().grab(body_name, world_point)

    def drag_to(self, world_point) -> None:
        """Move the grab point towards ``world_point`` (2,) [m]; see :meth:`Perturbations.drag_to`."""
        self._perturb().drag_to(world_point)

    def release_grab(self) -> bool:
        """Let go of the grabbed body; returns whether anything was grabbed."""
        return self._perturb().release_grab()

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Teleport the ``'chaser'`` or ``'target'`` assembly rigidly to (x, y) [m], ``angle`` [rad];
        see :meth:`Perturbations.set_pose` (rejected, world unchanged, on an overlap or off the table)."""
        self._perturb().set_pose(assembly, x, y, angle)

    def apply_impulse(self, body_name: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body_name`` at ``point`` (2,) [m] (default: its centre
        of mass); |impulse| is limited to max_impulse."""
        self._perturb().apply_impulse(body_name, impulse, point)

    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin rate [rad/s] (|rate| <= max_target_spin); refused once captured."""
        self._perturb().set_target_spin(rad_s)

    def stop_target(self) -> None:
        """Bring the free target to rest (the paper's second perturbation); refused once captured."""
        self._perturb().stop_target()
