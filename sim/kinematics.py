"""Batched planar kinematics of the chaser base and its 3-link arm, and of the target.

Generalised coordinates (the integrator's order), per environment:
``q = [x_c, y_c, q_c, q1, q2, q3]`` (m, m, rad, rad, rad, rad) with rates ``qd``.
Joint angles are relative to the previous body; with ``q1 = q2 = q3 = 0`` the arm points
along the chaser body +y axis. All functions take arrays of shape ``(N, 6)`` and return
arrays with a leading ``N`` axis; positions are in the inertial (table) frame.

Every chaser point is ``r_c + sum_p lever[p] * u(beta_p)`` with the four "segment angles"
``beta = (phi + q_c, alpha1, alpha2, alpha3)`` (shoulder direction and the absolute link
angles), and ``beta = D q + BETA_OFFSET``. That one table gives positions, velocities and
Jacobians of every body and point.
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P

SEGMENT_RATE_MATRIX = np.array(
    [
        [0, 0, 1, 0, 0, 0],
        [0, 0, 1, 1, 0, 0],
        [0, 0, 1, 1, 1, 0],
        [0, 0, 1, 1, 1, 1],
    ],
    dtype=float,
)
"""D, shape (4, 6): d(beta)/dq. Its rows are also the angular-rate Jacobians of the
base and links 1..3, since their absolute angles are (q_c, alpha1, alpha2, alpha3)."""
BETA_OFFSET = np.array([P.SHOULDER_ANGLE, math.pi / 2, math.pi / 2, math.pi / 2])

_L1, _L2, _L3 = P.LINK_LENGTH
_A1, _A2, _A3 = P.LINK_A
_B0 = P.SHOULDER_DISTANCE
BODY_LEVERS = np.array(
    [
        [0.0, 0.0, 0.0, 0.0],  # base centre of mass
        [_B0, _A1, 0.0, 0.0],  # link 1 centre of mass
        [_B0, _L1, _A2, 0.0],  # link 2 centre of mass
        [_B0, _L1, _L2, _A3],  # link 3 centre of mass
    ]
)
"""Lever table of the four chaser bodies' centres of mass [m], shape (4 bodies, 4 segments)."""
POINT_LEVERS = {
    "shoulder": np.array([_B0, 0.0, 0.0, 0.0]),
    "elbow": np.array([_B0, _L1, 0.0, 0.0]),
    "wrist": np.array([_B0, _L1, _L2, 0.0]),
    "end_effector": np.array([_B0, _L1, _L2, _L3]),
}
"""Lever rows of the arm's named points [m]."""


def segment_angles(q: np.ndarray) -> np.ndarray:
    """beta = (phi + q_c, alpha1, alpha2, alpha3) [rad], shape (N, 4), from q (N, 6)."""
    return q @ SEGMENT_RATE_MATRIX.T + BETA_OFFSET


def unit(angle: np.ndarray) -> np.ndarray:
    """(cos a, sin a), shape angle.shape + (2,)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def unit_perp(angle: np.ndarray) -> np.ndarray:
    """(-sin a, cos a), shape angle.shape + (2,)."""
    return np.stack([-np.sin(angle), np.cos(angle)], axis=-1)


def rotate(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(angle) v for body-frame vectors: angle (N,), v (2,) or (N, 2) -> (N, 2)."""
    c, s = np.cos(angle), np.sin(angle)
    v = np.broadcast_to(v, np.shape(angle) + (2,))
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def point_position(q: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """Inertial position of a chaser point with lever row(s) ``lever`` (4,) or (K, 4).

    Returns (N, 2) for one lever row, (N, K, 2) for K rows [m].
    """
    offset = np.matmul(lever, unit(segment_angles(q)))  # (N, 2) or (N, K, 2)
    if lever.ndim == 1:
        return q[:, :2] + offset
    return q[:, None, :2] + offset


def point_velocity(q: np.ndarray, qd: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """Inertial velocity of chaser point(s) with lever row(s) ``lever`` [m/s]; shapes as
    :func:`point_position`."""
    beta = segment_angles(q)
    beta_rate = qd @ SEGMENT_RATE_MATRIX.T  # (N, 4)
    offset = np.matmul(lever, unit_perp(beta) * beta_rate[..., None])
    if lever.ndim == 1:
        return qd[:, :2] + offset
    return qd[:, None, :2] + offset


def body_positions(q: np.ndarray) -> np.ndarray:
    """Centres of mass of base, link 1, link 2, link 3 [m], shape (N, 4, 2)."""
    return point_position(q, BODY_LEVERS)


def body_velocities(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Centre-of-mass velocities of base and links 1..3 [m/s], shape (N, 4, 2)."""
    return point_velocity(q, qd, BODY_LEVERS)


def body_angles(q: np.ndarray) -> np.ndarray:
    """Absolute angles of base and links 1..3 (q_c, alpha1, alpha2, alpha3) [rad], (N, 4)."""
    return q @ SEGMENT_RATE_MATRIX.T + np.array([0.0, math.pi / 2, math.pi / 2, math.pi / 2])


def body_rates(qd: np.ndarray) -> np.ndarray:
    """Angular rates of base and links 1..3 [rad/s], shape (N, 4)."""
    return qd @ SEGMENT_RATE_MATRIX.T


def link_jacobians(q: np.ndarray, levers: np.ndarray = BODY_LEVERS) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of the bodies' centres of mass.

    Returns ``(Jv, Jw)`` with ``Jv`` of shape (N, K, 2, 6) mapping qd to each centre of
    mass velocity [m/s], and ``Jw`` of shape (K, 6) mapping qd to each body's angular rate
    (constant; for the four chaser bodies it is :data:`SEGMENT_RATE_MATRIX`).
    """
    up = unit_perp(segment_angles(q))  # (N, 4, 2)
    jv = np.einsum("kp,npi,pj->nkij", levers, up, SEGMENT_RATE_MATRIX)
    jv[:, :, 0, 0] += 1.0
    jv[:, :, 1, 1] += 1.0
    return jv, SEGMENT_RATE_MATRIX[: len(levers)].copy()


def arm_points(q: np.ndarray) -> dict[str, np.ndarray]:
    """Named arm points (shoulder, elbow, wrist, end_effector) [m], each (N, 2)."""
    pts = point_position(q, np.stack(list(POINT_LEVERS.values())))
    return {name: pts[:, i] for i, name in enumerate(POINT_LEVERS)}


def end_effector(q: np.ndarray) -> np.ndarray:
    """End-effector position [m], shape (N, 2)."""
    return point_position(q, POINT_LEVERS["end_effector"])


def end_effector_velocity(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """End-effector velocity [m/s], shape (N, 2)."""
    return point_velocity(q, qd, POINT_LEVERS["end_effector"])


def end_effector_angle(q: np.ndarray) -> np.ndarray:
    """Absolute end-effector pointing angle alpha3 = q_c + q1 + q2 + q3 + pi/2 [rad], (N,)."""
    return q[:, 2] + q[:, 3] + q[:, 4] + q[:, 5] + math.pi / 2


def docking_port(target_pose: np.ndarray) -> np.ndarray:
    """Docking port (cone apex) position [m], (N, 2), from target pose (N, 3) = (x, y, q_t)."""
    return target_pose[:, :2] + rotate(target_pose[:, 2], P.DOCKING_PORT)


def docking_port_velocity(target_pose: np.ndarray, target_vel: np.ndarray) -> np.ndarray:
    """Docking port velocity [m/s], (N, 2), from target pose and velocity (N, 3)."""
    r = rotate(target_pose[:, 2], P.DOCKING_PORT)
    return target_vel[:, :2] + target_vel[:, 2:3] * np.stack([-r[:, 1], r[:, 0]], axis=-1)
