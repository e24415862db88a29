"""Mass and Coriolis matrices, controller and integration against the original code's values
(the regression values of docs/model.md)."""

import numpy as np
import pytest

from sim import controller, dynamics, kinematics, momentum
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions

RNG = np.random.default_rng(7)


def random_state(n=50):
    q = np.concatenate(
        [RNG.uniform(0.5, 3, (n, 2)), RNG.uniform(-np.pi, np.pi, (n, 1)), RNG.uniform(-1.5, 1.5, (n, 3))], 1
    )
    qd = RNG.normal(scale=0.2, size=(n, 6))
    return q, qd


def nominal_ic(spin_deg=5.0):
    return InitialConditions.from_fields(
        x_c=P.TABLE_X / 3,
        y_c=1.2,
        q_c=0,
        q1=0,
        q2=0,
        q3=0,
        x_t=2 * P.TABLE_X / 3,
        y_t=1.2,
        q_t=0,
        qd_t=spin_deg * P.DEG,
    )


CALIBRATION_ACTION = np.array([[0.01, -0.015, 0.03, -0.07, 0.01, 0.1]])


def test_mass_matrix_reference_at_zero():
    ref = np.array(
        [
            [12.002, 0, -0.502308, -0.310784, -0.107073, -0.006893],
            [0, 12.002, 0.053797, 0, 0, 0],
            [-0.502308, 0.053797, 0.557995, 0.230563, 0.090213, 0.006401],
            [-0.310784, 0, 0.230563, 0.155313, 0.064287, 0.004732],
            [-0.107073, 0, 0.090213, 0.064287, 0.031683, 0.002633],
            [-0.006893, 0, 0.006401, 0.004732, 0.002633, 0.000534],
        ]
    )
    np.testing.assert_allclose(dynamics.mass_matrix(np.zeros((1, 6)))[0], ref, atol=1e-6)


def test_mass_matrix_is_spd_and_equals_jacobian_sum():
    q, _ = random_state()
    m = dynamics.mass_matrix(q)
    np.testing.assert_allclose(m, m.transpose(0, 2, 1), atol=1e-14)
    assert (np.linalg.eigvalsh(m) > 0).all()
    jv, jw = kinematics.link_jacobians(q)
    built = np.einsum("k,nkia,nkib->nab", P.BODY_MASSES, jv, jv) + np.einsum("k,ka,kb->ab", P.BODY_INERTIAS, jw, jw)
    np.testing.assert_allclose(m, built, atol=1e-13)


def test_mass_times_matches_matrix_product():
    q, qd = random_state()
    np.testing.assert_allclose(
        dynamics.mass_times(q, qd), np.einsum("nij,nj->ni", dynamics.mass_matrix(q), qd), atol=1e-14
    )


def test_coriolis_reference_point():
    q = np.array([[1, 1, 0.3, 0.4, -0.5, 0.6]])
    qd = np.array([[0.05, -0.02, 0.1, 0.2, -0.3, 0.4]])
    ref = [1.26542e-2, -1.67796e-2, -4.21617e-3, -1.14514e-3, -1.43130e-3, 3.0973e-5]
    np.testing.assert_allclose(dynamics.coriolis_times(q, qd, qd)[0], ref, rtol=1e-4)


def test_coriolis_equals_lagrangian_by_finite_differences():
    """C qd = dM/dt qd - 1/2 d(qd^T M qd)/dq, with derivatives of M by central differences."""
    q, qd = random_state(10)
    h = 1e-6
    dm_dt = np.zeros((len(q), 6, 6))
    grad = np.zeros((len(q), 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        dm_i = (dynamics.mass_matrix(q + e) - dynamics.mass_matrix(q - e)) / (2 * h)
        dm_dt += dm_i * qd[:, i, None, None]
        grad[:, i] = 0.5 * np.einsum("na,nab,nb->n", qd, dm_i, qd)
    lagrangian = np.einsum("nab,nb->na", dm_dt, qd) - grad
    np.testing.assert_allclose(dynamics.coriolis_times(q, qd, qd), lagrangian, atol=1e-8)


def test_mdot_minus_2c_is_skew_and_c_is_christoffel():
    q, qd = random_state(10)
    h = 1e-6
    m_dot = (dynamics.mass_matrix(q + h * qd) - dynamics.mass_matrix(q - h * qd)) / (2 * h)
    c = dynamics.coriolis_matrix(q, qd)
    n_mat = m_dot - 2 * c
    np.testing.assert_allclose(n_mat, -n_mat.transpose(0, 2, 1), atol=1e-8)
    # Christoffel form element by element: C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i
    dm = np.stack(
        [
            (dynamics.mass_matrix(q + h * np.eye(6)[i]) - dynamics.mass_matrix(q - h * np.eye(6)[i])) / (2 * h)
            for i in range(6)
        ],
        axis=1,
    )  # (N, i, k, j)
    christoffel = 0.5 * (
        np.einsum("nikj,ni->nkj", dm, qd) + np.einsum("njki,ni->nkj", dm, qd) - np.einsum("nkij,ni->nkj", dm, qd)
    )
    np.testing.assert_allclose(c, christoffel, atol=1e-8)


def test_nominal_kinematics_reference():
    q = nominal_ic().q
    pts = kinematics.arm_points(q)
    np.testing.assert_allclose(pts["end_effector"][0], [1.234678, 2.138380], atol=1e-6)
    np.testing.assert_allclose(pts["elbow"][0], [1.234678, 1.746630], atol=1e-6)
    ic = nominal_ic()
    np.testing.assert_allclose(kinematics.docking_port(ic.target_pose)[0], [2.407633, 1.428800], atol=1e-6)
    vel = np.array([[0, 0, ic.target_spin[0]]])
    np.testing.assert_allclose(
        kinematics.docking_port_velocity(ic.target_pose, vel)[0], [-0.019967, 0.006484], atol=1e-6
    )


def test_point_velocity_matches_position_derivative():
    q, qd = random_state(5)
    h = 1e-6
    lever = kinematics.POINT_LEVERS["end_effector"]
    fd = (kinematics.point_position(q + h * qd, lever) - kinematics.point_position(q - h * qd, lever)) / (2 * h)
    np.testing.assert_allclose(kinematics.point_velocity(q, qd, lever), fd, atol=1e-8)


def test_controller_first_step_effort_reference():
    ic = nominal_ic()
    u = controller.feedforward_effort(ic.q, ic.qd, CALIBRATION_ACTION)
    np.testing.assert_allclose(u[0], [0.124946, -0.178416, -0.003687, -0.005947, -0.002284, -0.000128], atol=1e-6)


def test_controller_velocity_gate_and_clipping():
    q = np.zeros((1, 6))
    qd = np.array([[0.11, -0.11, 0.0, 0.6, 0.0, 0.0]])
    action = np.array([[0.02, 0.02, 0.0, 0.1, -0.1, 0.0]])
    gated = controller.gate_action(qd, action)
    np.testing.assert_array_equal(gated, [[0.0, 0.02, 0.0, 0.0, -0.1, 0.0]])  # only speed-ups past the limit are cut
    np.testing.assert_array_equal(action, [[0.02, 0.02, 0.0, 0.1, -0.1, 0.0]])  # the caller's copy is untouched
    action = np.array([[0, 0, 0.05, 0.1, 0.1, 0.1]])
    assert controller.feedforward_effort(q, np.zeros((1, 6)), action)[0, 5] > 5 * P.EFFORT_LIMITS[5]
    assert controller.control_effort(q, np.zeros((1, 6)), action)[0, 5] == pytest.approx(P.EFFORT_LIMITS[5])


@pytest.mark.parametrize(
    "steps,pose,arm,vel,arm_rates",
    [
        (
            1,
            [1.166867, 1.1997, 0.0006],
            [-0.0014, 0.0002, 0.001998],
            [0.002, -0.003, 0.006],
            [-0.013997, 0.001999, 0.019968],
        ),
        (
            10,
            [1.186671, 1.170007, 0.059931],
            [-0.139591, 0.019781, 0.196456],
            [0.020008, -0.029989, 0.059873],
            [-0.139296, 0.019668, 0.193568],
        ),
    ],
)
def test_calibration_action_trajectory_reference(steps, pose, arm, vel, arm_rates):
    env = CaptureEnv(1)
    env.reset(initial_conditions=nominal_ic())
    for _ in range(steps):
        env.step(CALIBRATION_ACTION)
    np.testing.assert_allclose(env.q[0], pose + arm, atol=1.5e-6)
    np.testing.assert_allclose(env.qd[0], vel + arm_rates, atol=1.5e-6)


def _free_flight(q, qd, u, substeps, seconds=20.0):
    return dynamics.integrate(q.copy(), qd.copy(), u, seconds, int(seconds / 0.2) * substeps)


def test_energy_and_momentum_conserved_without_control_fourth_order():
    q = np.array([[1.5, 1.2, 0.3, 0.2, -0.3, 0.4]])
    qd = np.array([[0.01, -0.02, 0.05, 0.1, -0.1, 0.15]])
    target_pose, target_vel = np.array([[2.3, 1.2, 0.0]]), np.zeros((1, 3))
    e0 = momentum.kinetic_energy(q, qd, target_vel)
    l0 = momentum.linear_momentum(q, qd, target_vel)["total"]
    h_ref = momentum.h_cmt(q, qd, target_pose, target_vel)
    errors = []
    for substeps in (1, 2):
        q1, qd1 = _free_flight(q, qd, np.zeros((1, 6)), substeps)
        assert np.abs(q1[:, 3:]).max() < P.JOINT_LIMIT  # limits out of reach
        errors.append(abs(momentum.kinetic_energy(q1, qd1, target_vel) - e0)[0] / e0[0])
        np.testing.assert_allclose(momentum.linear_momentum(q1, qd1, target_vel)["total"], l0, atol=1e-12)
        # angular momentum about a fixed point is conserved; the combined COM moves uniformly, so compare there
        np.testing.assert_allclose(
            momentum.h_cmt(q1, qd1, target_pose, target_vel) - _com_drift_term(q, qd, q1, target_pose), h_ref, atol=5e-9
        )
    assert errors[0] < 1e-6
    assert errors[1] < errors[0] / 10  # RK4: halving the step shrinks the error by ~2^4


def _com_drift_term(q0, qd0, q1, target_pose):
    """h about the moving combined COM differs from h about a fixed point by (c1 - c0) x L, with L total momentum."""
    c0 = momentum.combined_centre_of_mass(q0, target_pose)
    c1 = momentum.combined_centre_of_mass(q1, target_pose)
    lin = momentum.linear_momentum(q0, qd0, np.zeros((1, 3)))["total"]
    return -momentum.cross2(c1 - c0, lin)


def test_joint_torques_conserve_total_momentum():
    q = np.array([[1.5, 1.2, 0.3, 0.2, -0.3, 0.4]])
    qd = np.zeros((1, 6))
    target_pose, target_vel = np.array([[2.3, 1.2, 0.0]]), np.zeros((1, 3))
    u = np.array([[0, 0, 0, 2e-4, -1e-4, 1e-5]])  # internal joint torques only
    q1, qd1 = _free_flight(q, qd, u, 2, seconds=4.0)
    assert np.abs(q1[:, 3:]).max() < P.JOINT_LIMIT
    assert np.abs(qd1[:, 3:]).max() > 0.01  # the arm really moved
    np.testing.assert_allclose(momentum.linear_momentum(q1, qd1, target_vel)["total"], 0, atol=1e-9)
    np.testing.assert_allclose(momentum.h_cmt(q1, qd1, target_pose, target_vel), 0, atol=1e-9)


def test_joint_clamp_is_not_momentum_conserving():
    q = np.array([[1.5, 1.2, 0.0, 1.7, 0.0, -1.6]])
    qd = np.array([[0.0, 0.0, 0.0, 0.3, 0.0, -0.2]])
    clamped = dynamics.clamp_joints(q, qd)
    np.testing.assert_array_equal(clamped, [[True, False, True]])
    np.testing.assert_array_equal(q[0, 3:], [P.JOINT_LIMIT, 0.0, -P.JOINT_LIMIT])
    np.testing.assert_array_equal(qd[0, 3:], [0.0, 0.0, 0.0])
