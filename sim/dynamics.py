"""Batched equations of motion of the free-floating chaser with its 3-link arm.

``M(q) qdd + C(q, qd) qd = u`` with ``u = [F_x, F_y, tau_c, tau_1, tau_2, tau_3]`` (N, N m):
inertial forces on the base centre of mass, the external base torque and the joint motor
torques. No gravity, friction or orbital terms (air-bearing table). The target is a
separate free body that the chaser never touches before capture.

M is ``sum_k m_k Jv_k^T Jv_k + I_k Jw_k^T Jw_k``; with the lever-table kinematics it
reduces to closed forms in the segment angles. C is the Christoffel-symbol form
``C = sum_k m_k Jv_k^T dJv_k/dt`` (for M = sum m J^T J this equals the Christoffel matrix
element by element, so ``dM/dt - 2C`` is skew-symmetric). The controller multiplies C by a
velocity other than qd, so the factorisation matters.

Shapes: q, qd, u are (N, 6); M and C are (N, 6, 6).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim import params as P
from sim.kinematics import BODY_LEVERS, SEGMENT_RATE_MATRIX, segment_angles

_D_ANG = SEGMENT_RATE_MATRIX[:, 2:]  # (4 segments, 4 angular coordinates)
_LEVER_MASS = BODY_LEVERS.T @ P.BODY_MASSES  # w_p = sum_k m_k l_kp, (4,)
_LEVER_GRAM = np.einsum("k,kp,kq->pq", P.BODY_MASSES, BODY_LEVERS, BODY_LEVERS)  # W_pq, (4, 4)
_ROTATIONAL_BLOCK = np.einsum("k,kp,kq->pq", P.BODY_INERTIAS, _D_ANG, _D_ANG)  # (4, 4)


def _segment_trig(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the segment angles beta, each (N, 4)."""
    beta = segment_angles(q)
    return np.cos(beta), np.sin(beta)


def _mass_blocks(c: np.ndarray, s: np.ndarray):
    """Blocks of M = [[m_tot I2, B], [B^T, A]]: the rows of B (b_x, b_y, each (N, 4)) and A (N, 4, 4)."""
    b_x = (-s * _LEVER_MASS) @ _D_ANG
    b_y = (c * _LEVER_MASS) @ _D_ANG
    cos_diff = c[:, :, None] * c[:, None, :] + s[:, :, None] * s[:, None, :]
    a = _D_ANG.T @ (_LEVER_GRAM * cos_diff) @ _D_ANG + _ROTATIONAL_BLOCK
    return b_x, b_y, a


def mass_matrix(q: np.ndarray) -> np.ndarray:
    """Generalised mass matrix M(q) [kg, kg m, kg m^2], shape (N, 6, 6)."""
    b_x, b_y, a = _mass_blocks(*_segment_trig(q))
    m = np.zeros((q.shape[0], 6, 6))
    m[:, 0, 0] = m[:, 1, 1] = P.CHASER_ARM_MASS
    m[:, 0, 2:] = m[:, 2:, 0] = b_x
    m[:, 1, 2:] = m[:, 2:, 1] = b_y
    m[:, 2:, 2:] = a
    return m


def mass_times(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M(q) @ v without forming M, shape (N, 6)."""
    b_x, b_y, a = _mass_blocks(*_segment_trig(q))
    out = np.empty_like(v, dtype=float)
    out[:, 0] = P.CHASER_ARM_MASS * v[:, 0] + (b_x * v[:, 2:]).sum(-1)
    out[:, 1] = P.CHASER_ARM_MASS * v[:, 1] + (b_y * v[:, 2:]).sum(-1)
    out[:, 2:] = b_x * v[:, 0:1] + b_y * v[:, 1:2] + (a @ v[:, 2:, None])[..., 0]
    return out


def _coriolis_times(c, s, qd, w):
    prod = (qd @ SEGMENT_RATE_MATRIX.T) * (w @ SEGMENT_RATE_MATRIX.T)  # beta_dot * gamma, (N, 4)
    out = np.empty_like(w, dtype=float)
    out[:, 0] = -(_LEVER_MASS * c * prod).sum(-1)
    out[:, 1] = -(_LEVER_MASS * s * prod).sum(-1)
    # sum_q W_pq sin(beta_q - beta_p) prod_q, expanded in products of cos and sin
    lever_sin = c * ((s * prod) @ _LEVER_GRAM) - s * ((c * prod) @ _LEVER_GRAM)
    out[:, 2:] = -lever_sin @ _D_ANG
    return out


def coriolis_times(q: np.ndarray, qd: np.ndarray, w: np.ndarray) -> np.ndarray:
    """C(q, qd) @ w for the Christoffel-form C, without forming C [N, N m], shape (N, 6).

    With w = qd this is the Coriolis/centrifugal vector of the Lagrangian.
    """
    return _coriolis_times(*_segment_trig(q), qd, w)


def coriolis_matrix(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The Christoffel-form Coriolis matrix C(q, qd), shape (N, 6, 6) (for tests and analysis)."""
    n = q.shape[0]
    cols = [coriolis_times(q, qd, np.broadcast_to(np.eye(6)[j], (n, 6))) for j in range(6)]
    return np.stack(cols, axis=-1)


def accelerations(q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
    """qdd = M(q)^-1 (u - C(q, qd) qd), shape (N, 6).

    Solved by the Schur complement of the translational block (M_xy = m_tot I), which
    leaves one 4x4 solve per environment.
    """
    c, s = _segment_trig(q)
    r = u - _coriolis_times(c, s, qd, qd)
    b_x, b_y, a = _mass_blocks(c, s)
    m = P.CHASER_ARM_MASS
    schur = a - (b_x[:, :, None] * b_x[:, None, :] + b_y[:, :, None] * b_y[:, None, :]) / m
    rhs = r[:, 2:] - (b_x * r[:, 0:1] + b_y * r[:, 1:2]) / m
    qdd = np.empty_like(r)
    qdd[:, 2:] = np.linalg.solve(schur, rhs[..., None])[..., 0]
    qdd[:, 0] = (r[:, 0] - (b_x * qdd[:, 2:]).sum(-1)) / m
    qdd[:, 1] = (r[:, 1] - (b_y * qdd[:, 2:]).sum(-1)) / m
    return qdd


GeneralisedForce = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(q, qd) (N, 6) -> an external generalised force (N, 6) [N, N m] added to u at every RK4 stage."""


def rk4_step(
    q: np.ndarray, qd: np.ndarray, u: np.ndarray, dt: float, force: GeneralisedForce | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of length ``dt`` [s] with u held constant (zero-order hold), plus the
    state-dependent ``force`` (friction, slope, drag: :mod:`sim.randomisation`) if given."""
    if force is not None:
        return _rk4(q, qd, dt, lambda q_, qd_: accelerations(q_, qd_, u + force(q_, qd_)))
    k1v = accelerations(q, qd, u)
    k1x = qd
    k2x = qd + 0.5 * dt * k1v
    k2v = accelerations(q + 0.5 * dt * k1x, k2x, u)
    k3x = qd + 0.5 * dt * k2v
    k3v = accelerations(q + 0.5 * dt * k2x, k3x, u)
    k4x = qd + dt * k3v
    k4v = accelerations(q + dt * k3x, k4x, u)
    q_new = q + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
    qd_new = qd + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q_new, qd_new


def _rk4(q, qd, dt, acc):
    k1v = acc(q, qd)
    k1x = qd
    k2x = qd + 0.5 * dt * k1v
    k2v = acc(q + 0.5 * dt * k1x, k2x)
    k3x = qd + 0.5 * dt * k2v
    k3v = acc(q + 0.5 * dt * k2x, k3x)
    k4x = qd + dt * k3v
    k4v = acc(q + dt * k3x, k4x)
    return q + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x), qd + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)


def integrate(
    q: np.ndarray,
    qd: np.ndarray,
    u: np.ndarray,
    duration: float,
    substeps: int,
    force: GeneralisedForce | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate over ``duration`` [s] in ``substeps`` RK4 steps, u held; ``force`` as in :func:`rk4_step`
    (without it, the free dynamics)."""
    h = duration / substeps
    for _ in range(substeps):
        q, qd = rk4_step(q, qd, u, h, force)
    return q, qd


def clamp_joints(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The original's joint-limit handling, in place: a joint with |q_i| > pi/2 is set to
    +/-pi/2 and its rate to zero. Returns the (N, 3) boolean mask of clamped joints.

    This is *not* momentum-conserving: the joint's rate is simply discarded, with no
    exchange with the base, so linear and angular momentum change whenever it fires.
    It is kept for fidelity with the system the authors trained.
    """
    joints = q[:, 3:6]
    clamped = np.abs(joints) > P.JOINT_LIMIT
    if clamped.any():
        np.clip(joints, -P.JOINT_LIMIT, P.JOINT_LIMIT, out=joints)
        qd[:, 3:6][clamped] = 0.0
    return clamped
