"""The analytic model's randomised lab physics (sim.randomisation: joint friction, table slope,
bearing drag) against their pymunk-twin counterparts on scripted trajectories, each at the lab's
strength (``fixed`` factor 1), with the tolerance stated in each test; off is bit-identical."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.trajectories import IC, scripted_action

from sim import params as P
from sim.env import CaptureEnv
from sim.randomisation import FACTORS, MAX_FRICTION_FACTOR, Randomisation
from sim.realism import LAB_BEARING_DRAG, LAB_SLOPE
from sim.twin import TwinWorld

PUSH = np.array([0.02, -0.01])
"""Initial base velocity of the coasting runs [m/s]."""


def analytic(randomisation: Randomisation, steps: int, coast: bool = False) -> np.ndarray:
    """States (steps, 18): q, qd, target pose, target velocity after each step."""
    env = CaptureEnv(1, seed=0, randomisation=randomisation)
    env.reset(initial_conditions=IC)
    if coast:
        env.qd[0, :2] += PUSH
    out = []
    for k in range(steps):
        env.step((np.zeros(6) if coast else scripted_action(k))[None])
        out.append(np.concatenate([env.q[0], env.qd[0], env.target_pose[0], env.target_vel[0]]))
    return np.array(out)


def twin(realism: str, steps: int, coast: bool = False) -> np.ndarray:
    world = TwinWorld(realism=realism, seed=0)
    world.reset(initial_conditions=IC)
    if coast:
        world.apply_impulse("chaser", P.CHASER_MASS * PUSH)
    out = []
    for k in range(steps):
        world.step(np.zeros(6) if coast else scripted_action(k))
        out.append(np.concatenate(world.generalised_state()))
    return np.array(out)


def test_physics_off_is_bit_identical():
    rng = np.random.default_rng(0)
    base = CaptureEnv(8, seed=2, auto_reset=True)
    off = CaptureEnv(8, seed=2, auto_reset=True, randomisation=Randomisation(sensor_noise=0.0, fixed=True))
    base.reset(), off.reset()
    for _ in range(60):
        a = rng.uniform(-1, 1, (8, 6)) * P.ACTION_BOUNDS
        assert np.array_equal(base.step(a)[0], off.step(a)[0])
    assert np.array_equal(base.target_pose, off.target_pose) and np.array_equal(base.qd, off.qd)


def test_physics_draws_per_env_and_refuses_bad_values():
    env = CaptureEnv(300, seed=1, randomisation=Randomisation(joint_friction=2, table_slope=2, bearing_drag=2))
    env.reset()
    f = env.strengths[:, [FACTORS.index(n) for n in ("joint_friction", "table_slope", "bearing_drag")]]
    assert (f > 0).all() and (f < 2).all() and len(np.unique(env.slope_direction)) == 300
    assert np.abs(env.slope_direction).max() <= math.pi
    fixed = CaptureEnv(3, seed=1, randomisation=Randomisation(table_slope=1, fixed=True))
    fixed.reset()
    assert (fixed.slope_direction == LAB_SLOPE["table_slope_direction"]).all()
    with pytest.raises(ValueError, match="joint_friction"):
        Randomisation(joint_friction=MAX_FRICTION_FACTOR + 0.1)
    with pytest.raises(ValueError, match="fixed"):
        Randomisation(fixed=1)


@pytest.mark.slow
def test_joint_friction_slows_the_joints_as_in_the_twin():
    """Over 10 s of scripted commands, friction's deficit in each joint rate (friction minus
    frictionless) matches the twin's to 35 % RMS of the twin's deficit (the analytic Coulomb term
    is smoothed over 0.03 rad/s, the twin's motor sticks exactly; measured 20-26 %)."""
    analytic_deficit = (analytic(Randomisation(joint_friction=1, fixed=True), 50) - analytic(Randomisation(), 50))[
        :, 9:12
    ]
    twin_deficit = (twin("joint_friction", 50) - twin("ideal", 50))[:, 9:12]
    twin_rms = np.sqrt((twin_deficit**2).mean(0))
    assert (twin_rms > 0.03).all()  # friction matters: at least 0.03 rad/s on every joint
    assert (np.sqrt(((analytic_deficit - twin_deficit) ** 2).mean(0)) < 0.35 * twin_rms).all()


@pytest.mark.slow
def test_the_slope_accelerates_chaser_and_target_along_it_as_in_the_twin():
    """Coasting 20 s under zero commands: both bodies move g t^2 / 2 down the slope, the analytic
    model exactly and the twin within 1e-4 of it relatively (its first-order sub-steps)."""
    a = LAB_SLOPE["table_slope"]
    d = LAB_SLOPE["table_slope_direction"]
    expected = 0.5 * a * (100 * P.CONTROL_DT) ** 2 * np.array([math.cos(d), math.sin(d)])
    shift = analytic(Randomisation(table_slope=1, fixed=True), 100) - analytic(Randomisation(), 100)
    twin_shift = twin("slope", 100) - twin("ideal", 100)
    for s in (shift[-1, 0:2], shift[-1, 12:14]):
        assert s == pytest.approx(expected, rel=1e-9)
    for s in (twin_shift[-1, 0:2], twin_shift[-1, 12:14]):
        assert s == pytest.approx(expected, rel=1e-4)


@pytest.mark.slow
def test_bearing_drag_decays_the_velocities_as_in_the_twin():
    """Coasting 20 s from a base push: the drag's share of the base velocity and of the target's
    spin is exp(-k t) in the analytic model to 1e-6 and in the twin within 1e-4."""
    decay = math.exp(-LAB_BEARING_DRAG["bearing_drag_rate"] * 100 * P.CONTROL_DT)
    idx = [6, 7, 17]  # base velocity x, y; target spin (the rest start at zero)
    drag = analytic(Randomisation(bearing_drag=1, fixed=True), 100, True)[-1, idx]
    ratio = drag / analytic(Randomisation(), 100, True)[-1, idx]
    twin_ratio = twin("bearing_drag", 100, True)[-1, idx] / twin("ideal", 100, True)[-1, idx]
    for r, tol in ((ratio, 1e-6), (twin_ratio, 1e-4)):
        assert r == pytest.approx(decay, abs=tol)
