"""What the thrusters do over one modulation period in the analytic model, batched over N envs.

:class:`sim.env.CaptureEnv` flies a guidance step as :data:`sim.params.THRUSTER_MODULATION_PERIOD`
long periods when the thrusters, their plumes or the platforms' centre-of-mass offsets are
randomised (:mod:`sim.randomisation`). At the start of each period, at the state then:

* **the base's effort**: the controller's base force (world frame) and torque, turned into the
  body frame and, for envs with a minimum impulse bit, allocated to the eight thrusters and
  quantised (:mod:`sim.thruster_allocation`); the achieved wrench replaces the asked one;
* **the chaser's centre-of-mass offset** o_c (body frame): the thrusters are laid out about the
  geometric centre, so their torque about the true centre of mass is off by -o_c x F (with the
  thrusters only: the ideal base force acts through the centre of mass, as in the twin). The
  offset's other effects on the chaser (the arm hangs from the geometric centre, the mass matrix
  changes) are left out: the base's state stays its centre of mass';
* **the plume's push on the target**: each jet's thrust (the quantised on-times' average, or the
  continuous least-fuel duties without a bit) times its push per unit thrust at the present
  geometry (:func:`sim.jets.plume_wrenches`), times the env's efficiency; a force on the target's
  centre of mass and a torque about it, world frame.

Shapes: q (N, 6), u (N, 6) [N, N m], target_pose (N, 3); offsets (N, 2) [m] in the body frames.
"""

from __future__ import annotations

import numpy as np

from sim import params as P
from sim.jets import LAYOUT, jet_rays, plume_wrenches
from sim.kinematics import rotate
from sim.thruster_allocation import least_fuel_duties, quantised_on_times, thruster_wrench

_RAYS = jet_rays(-LAYOUT.directions, P.PLUME_HALF_ANGLE)  # (K, R, 2) base frame


def base_effort(
    q: np.ndarray, u: np.ndarray, impulse_bit: np.ndarray, chaser_offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The effort (N, 6) flown over the period and the jets' mean thrust (N, K) [N].

    Envs with ``impulse_bit`` (N,) [N s] > 0 fly the allocated, quantised thrusters, their torque
    about the centre of mass at ``chaser_offset`` (N, 2) [m] (body frame); the others keep the
    controller's base force and torque (their jets: the continuous least-fuel duties)."""
    angle = q[:, 2]
    body = np.concatenate([rotate(-angle, u[:, :2]), u[:, 2:3]], axis=1)
    thrust = least_fuel_duties(body) * P.THRUSTER_FORCE
    out = u.copy()
    fired = np.flatnonzero(impulse_bit > 0)
    if len(fired):
        on = quantised_on_times(body[fired], impulse_bit[fired])
        achieved = thruster_wrench(on, chaser_offset[fired])  # torque about the true centre of mass
        out[fired, :2] = rotate(angle[fired], achieved[:, :2])
        out[fired, 2] = achieved[:, 2]
        thrust[fired] = on * (P.THRUSTER_FORCE / P.THRUSTER_MODULATION_PERIOD)
    return out, thrust


def plume_force(
    q: np.ndarray, target_pose: np.ndarray, thrust: np.ndarray, efficiency: np.ndarray, target_offset: np.ndarray
) -> np.ndarray:
    """The plume's force (x, y) on the target's centre of mass and torque about it (N, 3) [N, N m],
    world frame, from the jets' thrust (N, K) [N] and each env's efficiency (N,) [-]; zero where it
    is 0. ``target_offset`` (N, 2) [m]: the target's centre of mass in its body frame."""
    out = np.zeros((len(q), 3))
    envs = np.flatnonzero((efficiency > 0) & thrust.any(axis=1))
    if not len(envs):
        return out
    base, target = q[envs], target_pose[envs]
    turn = base[:, 2] - target[:, 2]  # base frame -> target frame
    c, s = np.cos(turn), np.sin(turn)
    to_target = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], axis=1)  # (M, 2, 2)
    origin = rotate(-target[:, 2], base[:, :2] - target[:, :2])  # the base's centre, target frame
    nozzles = origin[:, None, :] + np.einsum("mij,kj->mki", to_target, LAYOUT.positions)
    rays = np.einsum("mij,krj->mkri", to_target, _RAYS)
    per_thrust = plume_wrenches(nozzles, rays, target_offset[envs], P.PLUME_HALF_ANGLE)  # (M, K, 3)
    push = efficiency[envs, None] * np.einsum("mk,mkc->mc", thrust[envs], per_thrust)
    out[envs, :2] = rotate(target[:, 2], push[:, :2])
    out[envs, 2] = push[:, 2]
    return out
