"""The controller's tracking feedback (sim.controller.TrackingController): off is the original
controller bit for bit in both simulators, on it flies in both, bad gains are refused, and under
the lab's joint friction it brings a scripted trajectory closer to the frictionless one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.trajectories import IC, scripted_action

from sim import params as P
from sim.controller import TrackingController, control_effort
from sim.dynamics import mass_times
from sim.env import CaptureEnv
from sim.twin import TwinConfig, TwinWorld


def twin_states(gain: float, realism: str = "ideal", steps: int = 50) -> np.ndarray:
    world = TwinWorld(config=TwinConfig(tracking_gain=gain), realism=realism, seed=0)
    world.reset(initial_conditions=IC)
    out = []
    for k in range(steps):
        world.step(scripted_action(k))
        q, qd, _, _ = world.generalised_state()
        out.append(np.concatenate([q, qd]))
    return np.array(out)


def analytic_states(env: CaptureEnv, steps: int = 50) -> np.ndarray:
    env.reset(initial_conditions=IC)
    out = []
    for k in range(steps):
        env.step(scripted_action(k)[None])
        out.append(np.concatenate([env.q[0], env.qd[0]]))
    return np.array(out)


def test_gain_zero_is_the_original_controller():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (64, 6))
    qd = rng.uniform(-0.2, 0.2, (64, 6))
    a = rng.uniform(-1, 1, (64, 6)) * P.ACTION_BOUNDS
    c = TrackingController(64, 0.0)
    for _ in range(3):
        assert np.array_equal(c(q, qd, a), control_effort(q, qd, a))


def test_off_is_bit_identical_in_the_analytic_model():
    for realism in ("ideal", "sensor_noise"):
        base = CaptureEnv(8, seed=4, auto_reset=True, realism=realism)
        off = CaptureEnv(8, seed=4, auto_reset=True, realism=realism, tracking_gain=0.0)
        rng = np.random.default_rng(1)
        base.reset(), off.reset()
        for _ in range(80):
            a = rng.uniform(-1, 1, (8, 6)) * P.ACTION_BOUNDS
            o1, r1, *_ = base.step(a)
            o2, r2, *_ = off.step(a)
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(base.q, off.q) and np.array_equal(base.qd, off.qd)


@pytest.mark.slow
def test_off_is_bit_identical_in_the_twin():
    default = TwinWorld(seed=0)
    default.reset(initial_conditions=IC)
    ref = []
    for k in range(20):
        default.step(scripted_action(k))
        ref.append(np.concatenate(default.generalised_state()[:2]))
    assert np.array_equal(np.array(ref), twin_states(0.0, steps=20)[:, :12])


def tracking_error(states: np.ndarray) -> np.ndarray:
    """RMS over steps 5.. of achieved minus commanded acceleration, per action bound (6,)."""
    qd = np.vstack([IC.qd[0], states[:, 6:]])
    achieved = np.diff(qd, axis=0) / P.CONTROL_DT
    commanded = np.array([scripted_action(k) for k in range(len(states))])
    return np.sqrt(((achieved - commanded)[5:] ** 2).mean(0)) / P.ACTION_BOUNDS


def test_on_flies_in_both_simulators_and_tracks_no_worse_in_the_ideal_model():
    """With nothing unmodelled the feedback corrects only the feed-forward's own zero-order-hold
    error, and its low-pass lags that error: in the analytic model the acceleration tracking error
    grows on no axis by more than 2 % of its bound (measured: 1.7 % on the base's rotation, whose
    error the joints pass on, 0.9 % on joint 1; joints 2 and 3 track better) (link 3's stays near one
    bound: its 0.2 mN m motor saturates, and saturated axes are not integrated)."""
    off = analytic_states(CaptureEnv(1, seed=0))
    on = analytic_states(CaptureEnv(1, seed=0, tracking_gain=0.5))
    assert not np.array_equal(off, on)
    assert (tracking_error(on) <= tracking_error(off) + 2e-2).all()  # to 2 % of a bound
    twin_on = twin_states(0.5, steps=10)
    twin_off = twin_states(0.0, steps=10)
    assert np.isfinite(twin_on).all() and not np.array_equal(twin_on, twin_off)


@pytest.mark.slow
def test_under_joint_friction_the_feedback_reduces_the_tracking_error_in_the_twin():
    """The error is the distance to the frictionless twin flying the same commands: the RMS rate
    error over 10 s, per velocity limit, falls on every axis except link 3 (whose 0.2 mN m motor
    saturates against the friction passed on from joints 1 and 2) and at least halves on the base
    and joint 1."""
    ideal = twin_states(0.0)
    rms = {
        g: np.sqrt(((twin_states(g, "joint_friction") - ideal)[:, 6:] ** 2).mean(0)) / P.VELOCITY_LIMITS
        for g in (0.0, 0.5)
    }
    assert (rms[0.5][:5] <= rms[0.0][:5] * 1.0 + 1e-6).all()
    assert (rms[0.5][:4] < 0.5 * rms[0.0][:4]).all()


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, math.inf, True, "0.5", None])
def test_bad_gains_are_refused_in_both_simulators(bad):
    with pytest.raises(ValueError, match="tracking_gain"):
        CaptureEnv(1, tracking_gain=bad)
    with pytest.raises(ValueError, match="tracking_gain"):
        TwinWorld(config=TwinConfig(tracking_gain=bad))


def test_the_correction_is_dropped_near_a_joint_limit():
    """A joint held on its limit (the analytic clamp zeroes its rate) would otherwise integrate the
    limit's stop as a shortfall and push into the limit harder at every step."""
    c = TrackingController(2, 1.0)
    q = np.zeros((2, 6))
    q[1, 4] = P.JOINT_LIMIT  # env 1: joint 2 on its limit
    qd = np.zeros((2, 6))
    a = np.tile(0.5 * P.ACTION_BOUNDS, (2, 1))
    c(q, qd, a)
    c(q, qd, a)  # nothing moved: a full shortfall on every axis
    assert (np.abs(c.correction[0, 3:5]) > 0).all()  # (joint 3's tiny motor saturates: not integrated)
    assert c.correction[1, 4] == 0.0 and abs(c.correction[1, 3]) > 0
    q[1, 4] = P.JOINT_LIMIT - P.TRACKING_LIMIT_MARGIN - 1e-3
    c(q, qd, a)
    assert c.correction[1, 4] != 0.0


def test_only_the_joints_are_integrated():
    """The base's rates carry the motion capture's noise (0.025 m/s^2 differenced over a step, more
    than its 0.02 m/s^2 bound): its correction stays zero."""
    c = TrackingController(1, 1.0)
    q, qd = np.zeros((1, 6)), np.zeros((1, 6))
    a = 0.5 * P.ACTION_BOUNDS[None]
    c(q, qd, a)
    c(q, qd, a)
    assert (c.correction[0, :3] == 0).all() and (c.correction[0, 3:5] != 0).all()


def test_the_bases_measurement_noise_does_not_reach_the_joints_correction():
    """The joints achieve exactly what was asked while the base's measured rates jump (the motion
    capture's noise): no joint correction. Mapped through M(q) whole, the base's shortfall would leak
    into the joints' torques by the arm's coupling to the base (docs/realism.md)."""
    c = TrackingController(1, 1.0)
    q = np.array([[0.0, 0.0, 0.3, 0.4, -0.5, 0.6]])
    a = 0.5 * P.ACTION_BOUNDS[None]
    qd = np.zeros((1, 6))
    c(q, qd, a)
    target = c._target.copy()
    qd = qd + target * P.CONTROL_DT  # every axis achieved its target ...
    qd[0, :3] += np.array([0.005, -0.005, 0.0087])  # ... and the base's rates carry one sample of noise
    c(q, qd, a)
    assert np.abs(c.correction).max() < 1e-12, c.correction


def test_the_encoders_noise_reaches_the_correction_averaged():
    """The shortfall is low-passed before it is integrated (s_f <- s_f + beta (s - s_f),
    beta = TRACKING_SMOOTHING): for white noise of sigma on the joints' measured rates, an arm at rest
    and no action, s = -(n_k - n_{k-1}) / dt, whose average has the variance 2 beta^2 / (2 - beta)
    sigma^2 / dt^2 (the sum of the squares of the filter's response to a difference). Each step's
    change of a joint's correction, gain (M s_f)_i, then has the spread
    gain sigma beta sqrt(2 / (2 - beta)) / dt sqrt(sum_j M_ij^2) over the joints j: 0.23 of the
    unaveraged one (beta = 1) at beta = 0.3."""
    n, steps, gain, sigma = 4000, 40, 0.5, 0.0025
    rng = np.random.default_rng(0)
    controller = TrackingController(n, gain)
    q = np.zeros((n, 6))
    before = None
    for _ in range(steps):
        qd = np.zeros((n, 6))
        qd[:, 3:] = rng.normal(0.0, sigma, (n, 3))
        controller(q, qd, np.zeros((n, 6)))
        change, before = (None if before is None else controller.correction - before), controller.correction.copy()
    mass = mass_times(np.zeros((6, 6)), np.eye(6))  # row j: M(0) e_j, i.e. column j of the symmetric M
    beta = P.TRACKING_SMOOTHING
    predicted = gain * sigma * beta * math.sqrt(2 / (2 - beta)) / P.CONTROL_DT * np.sqrt((mass[3:, 3:] ** 2).sum(0))
    measured = np.sqrt((change[:, 3:] ** 2).mean(0))
    np.testing.assert_allclose(measured, predicted, rtol=0.08)
    assert (measured < 0.3 * predicted / (beta / math.sqrt(2 - beta))).all()  # against beta = 1
