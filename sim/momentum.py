"""Linear and angular momentum of the chaser-target system (paper Eq. 6, computed correctly).

Bodies: the chaser base and links 1..3 (from the generalised state) and the target.
Planar cross product ``r x v = r_x v_y - r_y v_x``. All arrays are batched over N.

``h_cmt`` is the total angular momentum about the combined centre of mass; if the two
spacecraft were joined rigidly now, the combined body would spin at ``h_cmt / I_total``
(:func:`post_capture_rate`).

``original_bugs=True`` reproduces the three bugs of the original code's momentum function
(link 1's inertia used for links 2 and 3; link 1's mass used for the linear momentum of
links 2 and 3; link 3's Jacobian built with phi instead of pi/2), for comparison only.
"""

from __future__ import annotations

import numpy as np

from sim import params as P
from sim.dynamics import mass_matrix
from sim.kinematics import BODY_LEVERS, SEGMENT_RATE_MATRIX, body_positions, body_rates, body_velocities, unit_perp

SYSTEM_MASSES = np.concatenate([P.BODY_MASSES, [P.TARGET_MASS]])
"""Masses of base, links 1..3 and target [kg], shape (5,)."""
SYSTEM_INERTIAS = np.concatenate([P.BODY_INERTIAS, [P.TARGET_INERTIA]])
"""Inertias of base, links 1..3 and target about their centres of mass [kg m^2], shape (5,)."""


def cross2(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Planar cross product of (..., 2) arrays, shape (...)."""
    return r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]


def centre_of_mass(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Centre of mass of K bodies: masses m (K,) or (..., K) [kg], positions p (..., K, 2) [m] -> (..., 2)."""
    m = np.asarray(m)
    return np.einsum("...k,...ki->...i", m, p) / m.sum(-1)[..., None]


def body_angular_momenta(m, inertia, p, v, w, about: np.ndarray) -> np.ndarray:
    """Each rigid body's angular momentum ``I w + m (p - about) x v`` [N m s], shape (..., K).

    m, inertia (K,) or (..., K); p, v (..., K, 2); w (..., K); about (..., 2).
    """
    return inertia * w + m * cross2(p - about[..., None, :], v)


def inertia_about(m, inertia, p, about: np.ndarray) -> np.ndarray:
    """Moment of inertia of K rigidly joined bodies about the point ``about`` [kg m^2], (...)."""
    return (inertia + m * ((p - about[..., None, :]) ** 2).sum(-1)).sum(-1)


def _buggy_link3_velocity(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Link 3 COM velocity as the original computed it (phi in place of pi/2 in the link angles)."""
    offsets = np.array([P.SHOULDER_ANGLE] * 4)
    beta = q @ SEGMENT_RATE_MATRIX.T + offsets
    rates = qd @ SEGMENT_RATE_MATRIX.T
    return qd[:, :2] + np.einsum("p,npi->ni", BODY_LEVERS[3], unit_perp(beta) * rates[..., None])


def true_masses(n: int, target_scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Masses (n, 5) [kg] and inertias (n, 5) [kg m^2] of base, links 1..3 and target;
    ``target_scale`` (n, 2) multiplies the target's mass and inertia (see :mod:`sim.realism`)."""
    m = np.broadcast_to(SYSTEM_MASSES, (n, 5))
    inertia = np.broadcast_to(SYSTEM_INERTIAS, (n, 5))
    if target_scale is None:
        return m, inertia
    m, inertia = m.copy(), inertia.copy()
    m[:, 4] *= target_scale[:, 0]
    inertia[:, 4] *= target_scale[:, 1]
    return m, inertia


def system_bodies(q, qd, target_pose, target_vel, original_bugs: bool = False, target_scale=None):
    """Stack the five bodies (base, links 1..3, target).

    Returns ``(m, I, p, v, w)``: momentum masses (N, 5) [kg], inertias (N, 5) [kg m^2],
    positions (N, 5, 2) [m], velocities (N, 5, 2) [m/s] and rates (N, 5) [rad/s].
    With ``original_bugs`` the masses/inertias/velocities carry the original's errors;
    ``target_scale`` (N, 2) scales the target's mass and inertia.
    """
    n = q.shape[0]
    p = np.concatenate([body_positions(q), target_pose[:, None, :2]], axis=1)
    v = np.concatenate([body_velocities(q, qd), target_vel[:, None, :2]], axis=1)
    w = np.concatenate([body_rates(qd), target_vel[:, 2:3]], axis=1)
    m, inertia = true_masses(n, target_scale)
    if original_bugs:
        m = m.copy()
        inertia = inertia.copy()
        m[:, 2:4] = P.LINK_MASS[0]
        inertia[:, 2:4] = P.LINK_INERTIA[0]
        v[:, 3] = _buggy_link3_velocity(q, qd)
    return m, inertia, p, v, w


def combined_centre_of_mass(q: np.ndarray, target_pose: np.ndarray) -> np.ndarray:
    """Centre of mass of chaser + arm + target [m], shape (N, 2)."""
    p = np.concatenate([body_positions(q), target_pose[:, None, :2]], axis=1)
    return centre_of_mass(SYSTEM_MASSES, p)


def linear_momentum(q, qd, target_vel) -> dict[str, np.ndarray]:
    """Linear momentum [kg m/s] of the chaser (base + arm), the target and the total, each (N, 2)."""
    chaser = np.einsum("k,nki->ni", P.BODY_MASSES, body_velocities(q, qd))
    target = P.TARGET_MASS * target_vel[:, :2]
    return {"chaser": chaser, "target": target, "total": chaser + target}


def angular_momentum(
    q, qd, target_pose, target_vel, original_bugs: bool = False, target_scale=None
) -> dict[str, np.ndarray]:
    """Angular momentum about the combined centre of mass [N m s], each (N,).

    Keys: ``chaser`` (base + arm), ``target``, ``total`` (= h_cmt), and ``inertia_total``
    [kg m^2], the combined body's moment of inertia about that point with the joints locked.
    The centre of mass and I_total always use the true masses (with ``target_scale`` (N, 2)
    applied to the target's mass and inertia).
    """
    m, inertia, p, v, w = system_bodies(q, qd, target_pose, target_vel, original_bugs, target_scale)
    m_true, inertia_true = true_masses(q.shape[0], target_scale)
    p_cmt = centre_of_mass(m_true, p)
    per_body = body_angular_momenta(m, inertia, p, v, w, p_cmt)
    inertia_total = inertia_about(m_true, inertia_true, p, p_cmt)
    chaser = per_body[:, :4].sum(-1)
    target = per_body[:, 4]
    return {"chaser": chaser, "target": target, "total": chaser + target, "inertia_total": inertia_total}


def h_cmt(q, qd, target_pose, target_vel, original_bugs: bool = False) -> np.ndarray:
    """Combined angular momentum about the combined centre of mass [N m s], (N,)."""
    return angular_momentum(q, qd, target_pose, target_vel, original_bugs)["total"]


def post_capture_rate(q, qd, target_pose, target_vel, original_bugs: bool = False) -> np.ndarray:
    """Spin of the combined rigid body if captured now: h_cmt / I_total [rad/s], (N,)."""
    h = angular_momentum(q, qd, target_pose, target_vel, original_bugs)
    return h["total"] / h["inertia_total"]


def kinetic_energy(q, qd, target_vel) -> np.ndarray:
    """Total kinetic energy of chaser and target [J], (N,). Uses 1/2 qd^T M qd for the chaser."""
    chaser = 0.5 * np.einsum("ni,nij,nj->n", qd, mass_matrix(q), qd)
    target = 0.5 * (P.TARGET_MASS * (target_vel[:, :2] ** 2).sum(-1) + P.TARGET_INERTIA * target_vel[:, 2] ** 2)
    return chaser + target
