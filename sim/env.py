"""``CaptureEnv``: the batched analytic training environment of the capture task.

N independent episodes are stepped together in numpy, with no per-environment Python loop.

Spaces (per environment)
------------------------
* Action: 6 desired accelerations ``[x'', y'', q_c'', q1'', q2'', q3'']`` within
  ``+/-ACTION_BOUNDS`` (m/s^2, rad/s^2); inertial for the base, relative for the joints.
  Finite actions beyond the bounds are clipped to them (as the original actor did); NaN or
  infinite actions and wrong shapes raise ``ValueError``.
* Observation: 16 normalised floats, :data:`sim.params.OBSERVATION_NAMES`.

Dynamics per 0.2 s step: controller effort held over the step (zero-order hold), RK4
with ``substeps`` sub-steps, then the original's joint clamp, then the target's constant
spin. Reward: paper Eq. 5 in the chosen :class:`~sim.params.TaskVariant`.

Termination (``terminated``): captured, collided, off_table; truncation: timeout at 300
steps. ``info`` holds, per environment: ``outcome`` (:class:`~sim.task.Outcome` codes,
0 while running), ``collision``, ``h_cmt`` [N m s] and ``post_capture_rate`` [rad/s] at the
post-step state (at capture: the combined body's spin), ``docking_distance`` [m],
``target_spin`` [rad/s], ``episode_return`` and ``episode_length`` (for finished envs),
``task_reward`` (the unshaped reward), ``strengths`` (the episode's randomisation factors,
(N, 9) in :data:`sim.randomisation.FACTORS` order, zeros without randomisation), ``effort`` (the
controller's effort u held over the step, (N, 6) [N, N m]) and, with ``auto_reset``,
``final_observation``.

With the thrusters, their plumes or the centre-of-mass offsets randomised, a step is flown as two
0.1 s modulation periods, each with its own effort and plume push (:mod:`sim.thrust_effects`), and
the target moves as a free body about its centre of mass; ``substeps`` must then be even.

With ``target_stop_share`` a drawn share of the episodes has its target stopped and turned once before a
step, the paper's second perturbation experiment as a training perturbation (:mod:`sim.target_stops`).
"""

from __future__ import annotations

import numpy as np

from sim import params as P
from sim.controller import TrackingController
from sim.dynamics import clamp_joints, integrate
from sim.initial_conditions import InitialConditions, check_slow_spins, sample
from sim.randomisation import (
    FACTORS,
    LAB_NOISE_STD,
    NO_RANDOMISATION,
    Randomisation,
    VariableDelay,
    advance_offset_target,
    advance_target,
    drag_rates,
    external_force,
    impulse_bits,
    plume_efficiencies,
    randomisation_generator,
    slope_accelerations,
)
from sim.realism import LAB_DELAY, LAB_TARGET_MASS, ActionDelay, Realism, get_realism, realism_generator
from sim.target_stops import TargetStops
from sim.task import Outcome, evaluate, observe
from sim.thrust_effects import base_effort, plume_force

PERIODS_PER_STEP = round(P.CONTROL_DT / P.THRUSTER_MODULATION_PERIOD)
"""Modulation periods per guidance step."""


def _check_periods(randomisation: Randomisation, substeps: int) -> None:
    """ValueError unless each modulation period gets whole RK4 sub-steps (when the step is flown in periods)."""
    if randomisation.in_periods and substeps % PERIODS_PER_STEP:
        raise ValueError(
            f"substeps must be a multiple of {PERIODS_PER_STEP} (the modulation periods of a step) with the "
            f"thrusters, plume or centre-of-mass offsets randomised, got {substeps!r}"
        )


class CaptureEnv:
    """Batched capture environment over ``num_envs`` episodes.

    Parameters
    ----------
    num_envs: N.
    variant: task variant name or :class:`~sim.params.TaskVariant` (default ``"code"``).
    seed: seed of the reset draws (``None``: fresh entropy).
    auto_reset: reset finished environments inside :meth:`step` (vectorised use).
    substeps: RK4 sub-steps per 0.2 s step (2 reproduces the reference to every digit).
    original_momentum_bugs: compute h_cmt with the original's three bugs (comparison only).
    reject_zone_starts: redraw starts already inside the mid-way disc.
    collision_penalty: training-only shaping [reward] subtracted on collision; the
        returned ``reward`` includes it, ``info['task_reward']`` and episode returns do not.
    realism: an evaluation condition of :mod:`sim.realism` (name or instance; default
        ``"ideal"``, the model as trained): sensor noise on what the policy and the
        controller measure, actuation delay, target mass/inertia errors, target-spin range.
        Its random draws use their own generator (seeded from ``seed``), so the starts of a
        seed are the same under every condition. A condition with lab physics that only the
        pymunk twin has (thrusters, plume, slope, drag, friction, centre-of-mass offsets) is
        refused with a ValueError naming them.
    randomisation: training-time strength ranges of the lab's imperfections
        (:class:`sim.randomisation.Randomisation`; default none): each env draws its own
        strengths at every reset, from their own generator (seeded from ``seed``). It may not
        randomise what ``realism`` fixes.
    despin_penalty: training-only shaping [reward s/rad]: at capture, ``despin_penalty`` x
        |post-capture rate| (at most ``despin_penalty_cap`` [reward]) is subtracted from the
        returned ``reward``; like ``collision_penalty`` it leaves ``info['task_reward']`` and
        episode returns unshaped.
    tracking_gain: the controller's tracking feedback (:class:`sim.controller.TrackingController`),
        in [0, 1]; 0 (default) is the original feed-forward controller.
    slow_spin_share, slow_spin_half_range: training curriculum of the reset draws: with probability
        ``slow_spin_share`` a start's target spin is drawn from +/- ``slow_spin_half_range`` [rad/s]
        instead of the condition's range (:func:`sim.initial_conditions.sample`; 0 = off).
    target_stop_share: training perturbation: with this probability an episode's target is stopped
        and turned once, at a step drawn within :data:`sim.target_stops.STOP_WINDOW`, the paper's
        second perturbation experiment drawn per episode (:class:`sim.target_stops.TargetStops`; 0 = off).
    """

    def __init__(
        self,
        num_envs: int = 1,
        *,
        variant: str | P.TaskVariant = P.DEFAULT_VARIANT,
        seed: int | None = None,
        auto_reset: bool = False,
        substeps: int = 2,
        original_momentum_bugs: bool = False,
        reject_zone_starts: bool = True,
        collision_penalty: float = 0.0,
        realism: str | Realism = "ideal",
        randomisation: Randomisation = NO_RANDOMISATION,
        despin_penalty: float = 0.0,
        despin_penalty_cap: float = float("inf"),
        tracking_gain: float = 0.0,
        slow_spin_share: float = 0.0,
        slow_spin_half_range: float = 0.0,
        target_stop_share: float = 0.0,
    ):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if not np.isfinite(collision_penalty):
            raise ValueError(f"collision_penalty must be finite, got {collision_penalty!r}")
        if not (np.isfinite(despin_penalty) and despin_penalty >= 0):
            raise ValueError(f"despin_penalty must be finite and >= 0, got {despin_penalty!r}")
        if not (despin_penalty_cap >= 0):
            raise ValueError(f"despin_penalty_cap must be >= 0, got {despin_penalty_cap!r}")
        if not isinstance(randomisation, Randomisation):
            raise ValueError(f"randomisation must be a sim.randomisation.Randomisation, got {randomisation!r}")
        self.num_envs = int(num_envs)
        self.variant = P.get_variant(variant)
        self.auto_reset = auto_reset
        self.substeps = int(substeps)
        self.original_momentum_bugs = original_momentum_bugs
        self.reject_zone_starts = reject_zone_starts
        self.collision_penalty = float(collision_penalty)
        self.realism = get_realism(realism)
        if self.realism.twin_physics:
            raise ValueError(
                f"realism {self.realism.name!r} has lab physics the analytic model does not have "
                f"({', '.join(self.realism.twin_physics)}); fly it in the pymunk twin (sim.twin.TwinWorld)"
            )
        check_slow_spins(slow_spin_share, slow_spin_half_range, self.realism.target_spin_half_range)
        self.slow_spins = (float(slow_spin_share), float(slow_spin_half_range))
        randomisation.check_compatible(self.realism)
        _check_periods(randomisation, self.substeps)
        self.randomisation = randomisation
        self.despin_penalty = float(despin_penalty)
        self.despin_penalty_cap = float(despin_penalty_cap)
        self.rng = np.random.default_rng(seed)
        self.realism_rng = realism_generator(seed)
        self.randomisation_rng = randomisation_generator(seed)
        n = self.num_envs
        self.stops = TargetStops(n, target_stop_share, seed)
        """The episodes' drawn target stops (none with ``target_stop_share`` 0)."""
        self.controller = TrackingController(n, tracking_gain)
        """The controller, with its per-env tracking state."""
        self.q = np.zeros((n, 6))
        self.qd = np.zeros((n, 6))
        self.target_pose = np.zeros((n, 3))
        self.target_vel = np.zeros((n, 3))
        self.steps = np.zeros(n, dtype=np.int64)
        self.midway_armed = np.ones(n, dtype=bool)
        self.episode_return = np.zeros(n)
        self.needs_reset = np.ones(n, dtype=bool)
        self.target_scale = np.ones((n, 2))
        """Per-episode factors on the target's mass and inertia (N, 2), from the realism condition."""
        self.strengths = np.zeros((n, len(FACTORS)))
        """Per-episode randomisation factors (N, 9) in :data:`sim.randomisation.FACTORS` order."""
        self.com_offsets = np.zeros((n, 2, 2))
        """Per-episode centre-of-mass offsets (N, 2, 2) [m]: the chaser's, the target's, in their body frames."""
        self.slope_direction = np.zeros(n)
        """Per-episode direction of the randomised table slope (N,) [rad]."""
        if randomisation.action_delay > 0:
            self.delay = VariableDelay(randomisation.max_delay_steps, n)
        else:
            self.delay = ActionDelay(self.realism.action_delay_steps, n)
        """Actions waiting out the actuation delay."""
        self.measured = (self.q, self.qd, self.target_pose, self.target_vel)
        """The state as measured at the last observation: q, qd (N, 6), target pose and velocity (N, 3)."""

    # ----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, initial_conditions: InitialConditions | None = None) -> np.ndarray:
        """Start new episodes in every environment; returns observations (N, 16).

        ``initial_conditions`` with N starts (or 1, broadcast) are validated and used as
        given; otherwise starts are drawn. ``seed`` reseeds the draw.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.realism_rng = realism_generator(seed)
            self.randomisation_rng = randomisation_generator(seed)
            self.stops.reseed(seed)
        if initial_conditions is not None:
            initial_conditions.validate()
            if len(initial_conditions) not in (1, self.num_envs):
                raise ValueError(
                    f"initial_conditions holds {len(initial_conditions)} starts, expected 1 or {self.num_envs}"
                )
        self._reset_where(np.ones(self.num_envs, dtype=bool), initial_conditions)
        self._measure()
        return self.observation()

    def _reset_where(self, mask: np.ndarray, ic: InitialConditions | None = None) -> None:
        k = int(mask.sum())
        if k == 0:
            return
        if ic is None:
            ic = sample(
                self.rng,
                k,
                self.variant,
                self.reject_zone_starts,
                self.realism.target_spin_half_range,
                *self.slow_spins,
            )
        idx = np.arange(k) if len(ic) == k else np.zeros(k, dtype=int)
        self.q[mask] = ic.q[idx]
        self.qd[mask] = ic.qd[idx]
        self.target_pose[mask] = ic.target_pose[idx]
        self.target_vel[mask] = 0.0
        self.target_vel[mask, 2] = ic.target_spin[idx]
        self.steps[mask] = 0
        self.midway_armed[mask] = True
        self.episode_return[mask] = 0.0
        self.needs_reset[mask] = False
        self.target_scale[mask] = self.realism.draw_target_scales(self.realism_rng, k)
        self.controller.reset(mask)
        self.stops.draw(mask)
        r = self.randomisation
        if not r.active:
            self.delay.clear(mask)
            return
        f, self.slope_direction[mask] = r.draw(self.randomisation_rng, k)
        self.strengths[mask] = f
        if r.com_offset > 0:
            self.com_offsets[mask] = r.draw_offsets(self.randomisation_rng, f)
        if r.target_mass > 0:
            spread = f[:, 2:3] * LAB_TARGET_MASS["target_mass_spread"]
            self.target_scale[mask] = 1.0 + spread * self.randomisation_rng.uniform(-1.0, 1.0, size=(k, 2))
        if r.action_delay > 0:
            self.delay.set(mask, np.rint(f[:, 1] * LAB_DELAY["action_delay_steps"]).astype(np.int64))
        else:
            self.delay.clear(mask)

    def _measure(self) -> None:
        """Take the measurement that the next observation and control step use."""
        self.measured = self.realism.measure(self.realism_rng, self.q, self.qd, self.target_pose, self.target_vel)
        if self.randomisation.sensor_noise > 0:
            f = self.strengths[:, 0:1]
            self.measured = tuple(
                x + self.randomisation_rng.normal(size=x.shape) * std * f
                for x, std in zip(self.measured, LAB_NOISE_STD, strict=True)
            )

    def observation(self) -> np.ndarray:
        """Normalised observations (N, 16) float32 of the state as last measured."""
        return observe(*self.measured)

    def check_action(self, actions) -> np.ndarray:
        """Validate and clip a batch of actions; returns a float64 (N, 6) copy."""
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, 6):
            raise ValueError(f"actions must have shape ({self.num_envs}, 6), got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"action[{bad[0]}, {bad[1]}] = {a[tuple(bad)]} is not finite")
        return np.clip(a, -P.ACTION_BOUNDS, P.ACTION_BOUNDS)

    def _fly(self, u: np.ndarray) -> None:
        """Hold the effort u (N, 6) over the step: the chaser integrated, the target moved."""
        force = external_force(self.strengths, self.slope_direction) if self.randomisation.forces else None
        self.q, self.qd = integrate(self.q, self.qd, u, P.CONTROL_DT, self.substeps, force)
        if self.randomisation.table_slope > 0 or self.randomisation.bearing_drag > 0:
            g = slope_accelerations(self.strengths, self.slope_direction)
            advance_target(self.target_pose, self.target_vel, g, drag_rates(self.strengths), P.CONTROL_DT)
        else:
            self.target_pose += self.target_vel * P.CONTROL_DT

    def _fly_periods(self, u: np.ndarray) -> None:
        """The step as modulation periods: each one's base effort (thrusters, the chaser's offset) at
        its start held over it, and the target a free body under the plume, slope and drag."""
        force = external_force(self.strengths, self.slope_direction) if self.randomisation.forces else None
        g = slope_accelerations(self.strengths, self.slope_direction)
        k = drag_rates(self.strengths)
        bits, efficiency = impulse_bits(self.strengths), plume_efficiencies(self.strengths)
        mass = P.TARGET_MASS * self.target_scale[:, 0:1]
        inertia = P.TARGET_INERTIA * self.target_scale[:, 1]
        period = P.CONTROL_DT / PERIODS_PER_STEP
        for _ in range(PERIODS_PER_STEP):
            effort, thrust = base_effort(self.q, u, bits, self.com_offsets[:, 0])
            push = plume_force(self.q, self.target_pose, thrust, efficiency, self.com_offsets[:, 1])
            self.q, self.qd = integrate(self.q, self.qd, effort, period, self.substeps // PERIODS_PER_STEP, force)
            advance_offset_target(
                self.target_pose,
                self.target_vel,
                g + push[:, :2] / mass,
                k,
                period,
                push[:, 2] / inertia,
                self.com_offsets[:, 1],
            )

    def step(self, actions):
        """Advance every environment by one 0.2 s guidance step.

        Returns ``(obs (N,16), reward (N,), terminated (N,), truncated (N,), info)``.
        Without ``auto_reset``, stepping a finished environment raises ``ValueError``.
        """
        a = self.check_action(actions)
        if self.needs_reset.any():
            if not self.auto_reset:
                raise ValueError(f"environments {np.flatnonzero(self.needs_reset)[:8].tolist()} need reset() first")
            self._reset_where(self.needs_reset)
            self._measure()
        if self.stops.active:  # acted on from the next measurement, as in the experiment
            self.stops.apply(self.steps, self.midway_armed, self.target_pose, self.target_vel)
        q_measured, qd_measured = self.measured[:2]
        u = self.controller(q_measured, qd_measured, self.delay(a))
        if self.randomisation.in_periods:
            self._fly_periods(u)
        else:
            self._fly(u)
        clamped = clamp_joints(self.q, self.qd)
        self.steps += 1

        result = evaluate(
            self.q,
            self.qd,
            self.target_pose,
            self.target_vel,
            clamped.sum(axis=1),
            self.midway_armed,
            self.steps,
            self.variant,
            self.original_momentum_bugs,
            target_scale=self.target_scale,
        )
        self.midway_armed = result.midway_armed
        self.episode_return += result.reward
        terminated = np.isin(result.outcome, (Outcome.CAPTURED, Outcome.COLLIDED, Outcome.OFF_TABLE))
        truncated = result.outcome == Outcome.TIMEOUT
        done = terminated | truncated
        reward = result.reward - np.where(result.outcome == Outcome.COLLIDED, self.collision_penalty, 0.0)
        if self.despin_penalty > 0:
            despin = np.minimum(self.despin_penalty * np.abs(result.post_capture_rate), self.despin_penalty_cap)
            reward = reward - np.where(result.outcome == Outcome.CAPTURED, despin, 0.0)
        info = {
            "outcome": result.outcome.astype(np.int8),
            "collision": result.collision.astype(np.int8),
            "h_cmt": result.h_cmt,
            "post_capture_rate": result.post_capture_rate,
            "docking_distance": result.docking_distance,
            "target_spin": self.target_vel[:, 2].copy(),
            "episode_return": self.episode_return.copy(),
            "episode_length": self.steps.copy(),
            "task_reward": result.reward,
            "strengths": self.strengths.copy(),
            "joints_clamped": clamped,
            "effort": u,
        }
        self.needs_reset |= done
        self._measure()
        obs = self.observation()
        if self.auto_reset and done.any():
            info["final_observation"] = obs.copy()
            self._reset_where(done)
            self._measure()
            obs = self.observation()
        return obs, reward, terminated, truncated, info
