"""The feed-forward controller that turns the policy's desired accelerations into effort.

Exactly as the original code flew it (``docs/model.md``, "The feed-forward controller"; the
paper's Eq. 8 describes it loosely):

1. velocity gate: a component whose |velocity| exceeds its limit has its acceleration
   command zeroed when the command would speed it up further (same sign);
2. ``u = M(q) a + C(q, qd) (qd + a dt)`` with M and C at the current measured state
   (the integral term of the original has all gains zero and is omitted);
3. per-axis clipping to :data:`sim.params.EFFORT_LIMITS`.

Shapes: q, qd, action, returned effort are (N, 6); units as in :mod:`sim.dynamics`.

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
