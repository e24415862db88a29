"""The feed-forward controller that turns the policy's desired accelerations into effort.

Exactly as the original code flew it (``docs/model.md``, "The feed-forward controller"; the
paper's Eq. 8 describes it loosely):

1. velocity gate: a component whose |velocity| exceeds its limit has its acceleration
   command zeroed when the command would speed it up further (same sign);
2. ``u = M(q) a + C(q, qd) (qd + a dt)`` with M and C at the current measured state
   (the integral term of the original has all gains zero and is omitted);
3. per-axis clipping to :data:`sim.params.EFFORT_LIMITS`.

Shapes: q, qd, action, returned effort are (N, 6); units as in :mod:`sim.dynamics`.

Optional tracking feedback (:class:`TrackingController`, off by default): an integral of the
acceleration-tracking error, the lab controller's answer to what the feed-forward model leaves
out (joint friction, slope, drag, thrust errors; ``docs/realism.md``, "The controller's tracking
feedback"). With its gain at 0 it is :func:`control_effort` itself, bit for bit.

Fuel (:func:`thruster_impulse`) is what the base's thrusters spend: the impulse of the base
force plus the base torque over the thrusters' lever arm, integral of (|F| + |tau_c| / r) dt
[N s], r = :data:`sim.params.THRUSTER_LEVER_ARM`; the joint motors are electric.
"""

from __future__ import annotations

import numpy as np

from sim import params as P
from sim.dynamics import coriolis_times, mass_times


def gate_action(qd: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The velocity-limit gate; returns a new array (the caller's action is not modified)."""
    over = (np.abs(qd) > P.VELOCITY_LIMITS) & (np.sign(action) == np.sign(qd))
    return np.where(over, 0.0, action)


def feedforward_effort(q: np.ndarray, qd: np.ndarray, action: np.ndarray, dt: float = P.CONTROL_DT) -> np.ndarray:
    """Unclipped effort u = M a + C (qd + a dt) for an already-gated action (N, 6)."""
    return mass_times(q, action) + coriolis_times(q, qd, qd + action * dt)


def control_effort(q: np.ndarray, qd: np.ndarray, action: np.ndarray, dt: float = P.CONTROL_DT) -> np.ndarray:
    """The full controller: gate, feed-forward, per-axis saturation. Returns u (N, 6)."""
    u = feedforward_effort(q, qd, gate_action(qd, action), dt)
    return np.clip(u, -P.EFFORT_LIMITS, P.EFFORT_LIMITS)


def thruster_impulse(force_impulse, base_torque_impulse):
    """Fuel [N s] from the integrals of |F| dt [N s] and |tau_c| dt [N m s] (arrays or floats)."""
    return np.asarray(force_impulse) + np.asarray(base_torque_impulse) / P.THRUSTER_LEVER_ARM


def base_impulses(u: np.ndarray, dt: float = P.CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """The integrals of |F| dt [N s] and |tau_c| dt [N m s] of efforts u (N, 6) held for ``dt`` [s], each (N,)."""
    return np.hypot(u[:, 0], u[:, 1]) * dt, np.abs(u[:, 2]) * dt


MAX_TRACKING_GAIN = 1.0
"""Largest accepted tracking gain [-] (1: the whole last step's error is corrected at once)."""


def check_tracking_gain(gain) -> float:
    """The tracking gain as a float; ValueError naming it unless it is a finite number in [0, 1]."""
    if isinstance(gain, bool) or not isinstance(gain, int | float | np.integer | np.floating):
        raise ValueError(f"tracking_gain must be a number in [0, {MAX_TRACKING_GAIN:g}], got {gain!r}")
    if not (np.isfinite(gain) and 0.0 <= gain <= MAX_TRACKING_GAIN):
        raise ValueError(f"tracking_gain must be in [0, {MAX_TRACKING_GAIN:g}], got {gain!r}")
    return float(gain)


TRACKED_AXES = np.array([False, False, False, True, True, True])
"""The axes the tracking feedback integrates: the arm's three joints (see :class:`TrackingController`)."""


class TrackingController:
    """The feed-forward controller of N environments with an integral of the acceleration error.

    At guidance step k, with the measured rates qd_k, the acceleration achieved over the last
    step, (qd_k - qd_{k-1}) / dt, is compared with the gated action a_{k-1} it was to achieve, and
    the shortfall s_k = a_{k-1} - achieved is low-passed, s_f <- s_f + beta (s_k - s_f) with
    beta = :data:`sim.params.TRACKING_SMOOTHING`, and, mapped to generalised force by M(q), integrated
    into a correction ``tau (N, 6) [N, N m] <- clip(tau + gain M(q_k) s_f, +/-EFFORT_LIMITS)``; the
    controller flies ``clip(M a_k + C (qd + a_k dt) + tau)``. An unmodelled generalised force
    (joint friction, a slope, drag) is thus learnt and cancelled: for a constant one, the error e
    and the average obey s_f' = (1 - beta) s_f + beta e, e' = e - gain s_f', whose roots have modulus
    sqrt(1 - beta) when complex (0.84 per step at gain 0.5, overshooting by about a quarter before
    it settles); without the low-pass (beta = 1) the error would shrink by 1 - gain per step, but
    the encoders' noise, differenced, would reach the correction unaveraged (docs/realism.md). It
    is integrated in force rather than acceleration because friction
    acts at one joint while its acceleration spreads over the whole chain (through M^-1). Axes
    whose effort was saturated over the last step are not integrated (anti-windup), nor is the
    first step of an episode (no previous rate); a joint measured within
    :data:`sim.params.TRACKING_LIMIT_MARGIN` of its +/-90 deg limit has its correction dropped,
    since there the shortfall is the limit's doing (the analytic model's clamp zeroes the rate) and
    integrating it would push the joint into the limit and hold it there. ``gain`` = 0 is
    :func:`control_effort` bit for bit.

    Only the arm's joints are integrated (:data:`TRACKED_AXES`), and only from the joints' own
    shortfall (the base's is zeroed before M(q) maps it): the base's measured rates carry the motion
    capture's noise, 5 mm/s per step, i.e. 0.025 m/s^2 in an acceleration differenced over 0.2 s,
    more than the base's whole 0.02 m/s^2 action bound. Integrating the base cost captures under
    ``spot-lab``, and so did letting its shortfall into the joints' torques through the arm's
    coupling to the base in M(q): one sample of that noise gave joint 1 a third of its 0.02 N m
    limit (docs/realism.md). The joints' encoders give 0.0175 rad/s^2 against 0.1.

    ``reset(mask)`` forgets the state of the environments in ``mask`` (a new episode).
    """

    def __init__(self, n: int, gain: float = 0.0, dt: float = P.CONTROL_DT):
        self.gain = check_tracking_gain(gain)
        self.dt = float(dt)
        self.correction = np.zeros((n, 6))
        """The integrated generalised force tau (N, 6) [N, N m]."""
        self._qd = np.zeros((n, 6))
        self._target = np.zeros((n, 6))
        self._free = np.zeros((n, 6), dtype=bool)
        """Per axis: the last step had a previous rate and an unsaturated effort."""
        self.shortfall = np.zeros((n, 6))
        """The low-passed acceleration shortfall s_f (N, 6) [m/s^2, rad/s^2] (zero on the base)."""

    def reset(self, mask=slice(None)) -> None:
        self.correction[mask] = 0.0
        self.shortfall[mask] = 0.0
        self._free[mask] = False

    def __call__(self, q: np.ndarray, qd: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Effort u (N, 6) for the measured q, qd (N, 6) and the (already delayed) action (N, 6)."""
        if self.gain == 0.0:
            return control_effort(q, qd, action, self.dt)
        shortfall = np.where(TRACKED_AXES, self._target - (qd - self._qd) / self.dt, 0.0)  # the joints' alone
        free = self._free & TRACKED_AXES
        self.shortfall = np.where(
            free, self.shortfall + P.TRACKING_SMOOTHING * (shortfall - self.shortfall), self.shortfall
        )
        self.correction += np.where(free, self.gain * mass_times(q, self.shortfall), 0.0)
        np.clip(self.correction, -P.EFFORT_LIMITS, P.EFFORT_LIMITS, out=self.correction)
        self.correction[:, 3:][np.abs(q[:, 3:]) >= P.JOINT_LIMIT - P.TRACKING_LIMIT_MARGIN] = 0.0
        target = gate_action(qd, action)
        u = feedforward_effort(q, qd, target, self.dt) + self.correction
        self._free = np.abs(u) < P.EFFORT_LIMITS
        self._qd = np.array(qd, dtype=float)
        self._target = target
        return np.clip(u, -P.EFFORT_LIMITS, P.EFFORT_LIMITS)
