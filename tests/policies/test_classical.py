"""The classical capture-then-detumble guidance (policies.classical) and the twin's post-capture
guidance phase: real pymunk and the real analytic model throughout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.classical import WINDOWS, ClassicalGuidance, arm_ik
from policies.evaluation.evaluate import evaluate
from policies.registry import available_policies, load_policy
from sim import params as P
from sim.controller import base_impulses, thruster_impulse
from sim.env import CaptureEnv
from sim.geometry import wrap_angle
from sim.initial_conditions import InitialConditions
from sim.kinematics import end_effector, end_effector_angle
from sim.momentum import SYSTEM_MASSES
from sim.task import Outcome, observe, state_from_observation
from sim.twin import TwinWorld

STEPS_TO_REST = round(P.DETUMBLE_DURATION / P.CONTROL_DT)


def combined_body(world: TwinWorld) -> tuple[float, float]:
    """Centre-of-mass speed [m/s] and spin h / I [rad/s] measured from the twin's bodies."""
    tel = world.telemetry()
    speed = float(np.hypot(*tel["linear_momentum"]["total"]) / SYSTEM_MASSES.sum())
    return speed, tel["angular_momentum"]["total"] / tel["inertia_total"]


@pytest.mark.parametrize("ic", sorted(P.TABLE4_INITIAL_CONDITIONS))
def test_captures_table4_start_in_the_twin_and_brings_the_combined_body_to_rest(ic):
    guidance, world = ClassicalGuidance(), TwinWorld()
    obs = world.reset(InitialConditions.table4(ic))
    for _ in range(P.MAX_EPISODE_STEPS):
        action = guidance(obs[None])[0]
        assert np.all(np.abs(action) <= P.ACTION_BOUNDS) and np.isfinite(action).all()
        obs, _, terminated, truncated, info = world.step(action)
        if terminated or truncated:
            break
    assert info["outcome"] == Outcome.CAPTURED and world.captured, info["status"]
    spin_at_capture = combined_body(world)[1]
    assert abs(spin_at_capture) > P.REST_ANGULAR_RATE  # there is something to detumble

    for _ in range(STEPS_TO_REST):
        effort = guidance.post_capture(obs[None])[0]
        assert np.all(np.abs(effort) <= P.EFFORT_LIMITS[:3]), effort
        held = world.act_post_capture(effort)
        np.testing.assert_array_equal(held, np.concatenate([effort, np.zeros(3)]))
        world.advance(P.CONTROL_DT)
        obs = world.observation()
        speed, spin = combined_body(world)
        if abs(spin) < P.REST_ANGULAR_RATE and speed < P.REST_LINEAR_SPEED:
            break
    assert abs(spin) < P.REST_ANGULAR_RATE and speed < P.REST_LINEAR_SPEED, (ic, world.time, speed, math.degrees(spin))
    assert world.captured and world.telemetry()["joint_separation"] < 1e-3

    # at rest for good: two more seconds coasting, no effort
    for _ in range(10):
        world.step_post_capture(np.zeros(3))
    speed, spin = combined_body(world)
    assert abs(spin) < P.REST_ANGULAR_RATE and speed < P.REST_LINEAR_SPEED


def test_post_capture_guidance_is_refused_before_capture_clipped_to_the_limits_and_checked():
    world = TwinWorld()
    world.reset(InitialConditions.table4("ic1"))
    with pytest.raises(ValueError, match="captured"):
        world.act_post_capture([0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="captured"):
        world.step_post_capture([0.1, 0.0, 0.0])
    guidance = ClassicalGuidance()
    obs = world.observation()
    while not world.captured:
        obs = world.step(guidance(obs[None])[0])[0]
    # the learned policy's path is unchanged: guidance through act() stops at capture
    assert np.array_equal(world.act(P.ACTION_BOUNDS), np.zeros(6))
    world.advance(P.CONTROL_DT)
    for bad in ([np.nan, 0, 0], [0, 0], "push"):
        with pytest.raises(ValueError, match="base effort"):
            world.act_post_capture(bad)
    held = world.act_post_capture([5.0, -5.0, 1.0])
    np.testing.assert_array_equal(held, [*P.EFFORT_LIMITS[:3] * [1, -1, 1], 0, 0, 0])
    with pytest.raises(ValueError, match="in progress"):
        world.act_post_capture([0.0, 0.0, 0.0])


def test_actions_stay_within_the_bounds_and_finite_over_whole_episodes_and_random_observations():
    guidance = ClassicalGuidance()
    env = CaptureEnv(32, seed=3, auto_reset=True)
    obs = env.reset()
    for _ in range(P.MAX_EPISODE_STEPS):
        actions = guidance(obs)
        assert actions.shape == (32, 6) and np.isfinite(actions).all()
        assert np.all(np.abs(actions) <= P.ACTION_BOUNDS)
        obs = env.step(actions)[0]
    rng = np.random.default_rng(0)
    wild = rng.uniform(-3.0, 3.0, (2000, 16))
    actions, effort = guidance(wild), guidance.post_capture(wild)
    assert np.isfinite(actions).all() and np.all(np.abs(actions) <= P.ACTION_BOUNDS)
    assert np.isfinite(effort).all() and np.all(np.abs(effort) <= P.EFFORT_LIMITS[:3])


def test_bad_observations_are_refused_with_the_bad_value_named():
    guidance = ClassicalGuidance()
    obs = CaptureEnv(3, seed=0).reset().astype(float)
    obs[1, 12] = np.nan
    for call in (guidance, guidance.post_capture):
        with pytest.raises(ValueError, match=r"observation\[1, 12\] \(qd_t\) = nan is not finite"):
            call(obs)
        with pytest.raises(ValueError, match="shape"):
            call(np.zeros(16))
    obs[1, 12] = np.inf
    with pytest.raises(ValueError, match="inf"):
        guidance(obs)


def test_arm_inverse_kinematics_round_trips_and_the_capture_windows_exist():
    rng = np.random.default_rng(1)
    q = np.zeros((200, 6))
    q[:, :2] = rng.uniform(0.5, 2.0, (200, 2))
    q[:, 2] = rng.uniform(-math.pi, math.pi, 200)
    q[:, 3:6] = rng.uniform(-1.4, 1.4, (200, 3))
    q[:, 4] = np.where(np.abs(q[:, 4]) < 0.2, 0.2, q[:, 4])  # bent enough to be reachable exactly
    joints, reach = arm_ik(q[:, :2], q[:, 2], end_effector(q), end_effector_angle(q), np.sign(q[:, 4]))
    assert reach.all()
    np.testing.assert_allclose(joints, q[:, 3:6], atol=1e-9)
    for lo, hi in WINDOWS.values():
        assert hi - lo > math.radians(20.0)


def test_classical_is_registered_and_evaluates_in_both_simulators():
    assert "classical" in available_policies()
    assert load_policy("classical").post_capture is not None
    assert load_policy("zero").post_capture is None
    analytic = evaluate("classical", 8, 0, "analytic")
    assert analytic["episodes"] == 8 and "capture_rate" in analytic and "post_capture_rate_deg_s" in analytic
    assert analytic["approach_fuel_n_s"]["all"]["mean"] > 0 and "detumble" not in analytic
    twin = evaluate("classical", 1, 4, "pymunk")
    assert twin["outcomes"]["captured"] == 1 and twin["detumble"]["rest_rate"] == 1.0
    assert 0 < twin["detumble"]["time_to_rest_s"]["median"] <= P.DETUMBLE_DURATION
    assert evaluate("zero", 1, 4, "pymunk")["approach_fuel_n_s"]["all"]["mean"] == 0.0


def test_the_state_comes_back_from_the_observation_and_fuel_is_the_thruster_impulse():
    env = CaptureEnv(50, seed=2)
    obs = env.reset()
    env.qd[:] = np.random.default_rng(3).uniform(-0.05, 0.05, (50, 6))
    q, qd, target_pose, target_vel = state_from_observation(observe(env.q, env.qd, env.target_pose, env.target_vel))
    np.testing.assert_allclose(q[:, [0, 1, 3, 4, 5]], env.q[:, [0, 1, 3, 4, 5]], atol=1e-6)
    np.testing.assert_allclose(wrap_angle(q[:, 2] - env.q[:, 2]), 0.0, atol=1e-6)
    np.testing.assert_allclose(wrap_angle(target_pose[:, 2] - env.target_pose[:, 2]), 0.0, atol=1e-6)
    np.testing.assert_allclose(qd, env.qd, atol=1e-6)
    np.testing.assert_allclose(target_vel[:, 2], env.target_vel[:, 2], atol=1e-7)
    assert obs.shape == (50, 16)

    u = np.array([[0.3, 0.4, 0.015, 0.01, 0.0, 0.0]])
    assert thruster_impulse(*base_impulses(u)) == pytest.approx(0.5 * 0.2 + 0.015 * 0.2 / P.THRUSTER_LEVER_ARM)
    world = TwinWorld()
    world.reset(InitialConditions.table4("ic1"))
    world.hold_effort(u[0])
    world.advance(1.0)
    fuel = world.telemetry()["fuel"]
    assert thruster_impulse(fuel["force"], fuel["base_torque"]) == pytest.approx(5 * 0.2 * (0.5 + 0.1), rel=1e-6)
