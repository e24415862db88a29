"""The pymunk twin (sim.twin): agreement with the analytic model, conservation laws, capture,
perturbations, bad input and determinism. Real pymunk throughout; short horizons except the
required 60 s comparisons."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from support.guidance import FREE_FLIGHT_START, PDGuidance, approach_start, internal_torque_drift

from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.kinematics import end_effector
from sim.momentum import post_capture_rate
from sim.task import Outcome
from sim.twin import TwinConfig, TwinWorld


def trajectory_snapshot(world: TwinWorld) -> np.ndarray:
    """Every body's pose and velocity as one array (for exact comparisons)."""
    rows = []
    for body in world.state()["bodies"].values():
        rows.append([*body["position"], body["angle"], *body["velocity"], body["angular_velocity"]])
    return np.array(rows)


def momentum(world: TwinWorld) -> tuple[np.ndarray, float]:
    tel = world.telemetry()
    return np.array(tel["linear_momentum"]["total"]), tel["angular_momentum"]["total"]


# ---------------------------------------------------------------------------------------
def test_reset_draws_the_same_start_as_capture_env_and_builds_a_closed_chain():
    for seed in (0, 1, 2):
        twin_obs = TwinWorld().reset(seed=seed)
        env_obs = CaptureEnv(1).reset(seed=seed)[0]
        np.testing.assert_array_equal(twin_obs, env_obs)
    world = TwinWorld(seed=5)
    world.reset()
    tel = world.telemetry()
    assert tel["joint_separation"] < 1e-12
    assert tel["status"] == "approaching" and tel["capture"] is None
    assert world.scene.space.iterations == 30 and world.scene.space.collision_slop == 0.001
    assert {b.mass for b in world.scene.bodies.values()} == {P.CHASER_MASS, *P.LINK_MASS, P.TARGET_MASS}


def test_twin_and_analytic_model_fly_the_same_60s_closed_loop():
    """Same start, same seeded PD guidance on each simulator's own observation, 300 steps.
    Tolerance (1 ms sub-steps): end-effector 5 mm, base 1 mm, every angle 0.1 deg."""
    rng = np.random.default_rng(7)
    goal_offset = rng.uniform(-1, 1, 6) * np.array([0.05, 0.05, 0.15, 0.3, 0.3, 0.3])
    guidance = PDGuidance.hold(FREE_FLIGHT_START.q[0] + goal_offset)
    twin, env = TwinWorld(), CaptureEnv(1)
    twin_obs, env_obs = twin.reset(FREE_FLIGHT_START), env.reset(initial_conditions=FREE_FLIGHT_START)[0]
    ee_err = base_err = angle_err = joint_max = 0.0
    for _ in range(P.MAX_EPISODE_STEPS):
        twin_obs, _, _, twin_trunc, twin_info = twin.step(guidance(twin_obs))
        env_obs, _, _, env_trunc, _ = env.step(guidance(env_obs)[None])
        env_obs = env_obs[0]
        q = twin.generalised_state()[0]
        ee_err = max(ee_err, float(np.linalg.norm(end_effector(q[None]) - end_effector(env.q))))
        base_err = max(base_err, float(np.linalg.norm(q[:2] - env.q[0, :2])))
        angle_err = max(angle_err, float(np.abs(q[2:] - env.q[0, 2:]).max()))
        joint_max = max(joint_max, float(np.abs(q[3:]).max()), float(np.abs(env.q[0, 3:]).max()))
    assert twin_trunc and env_trunc[0] and twin_info["status"] == "timeout"
    assert joint_max < math.radians(80), "the comparison must stay clear of the joint limits"
    assert ee_err < 5e-3 and base_err < 1e-3 and angle_err < math.radians(0.1), (ee_err, base_err, angle_err)


def test_internal_torques_conserve_momentum_over_60s():
    """Joint motors only (no base force or torque), 60 s: P and L about the combined COM are
    conserved to 1e-4 relative, and the joints stay together."""
    drift = internal_torque_drift(TwinWorld())
    assert drift["time"] == pytest.approx(60.0)
    assert drift["linear"] < 1e-4 and drift["angular"] < 1e-4, drift
    assert drift["separation"] < 1e-3


def test_capture_conserves_momentum_and_spins_at_the_predicted_rate():
    """A coasting chaser docks with a spinning target: the pin is made at the end-effector,
    momentum is the same across the capture sub-step, and the combined body then spins at
    h_cmt / I_total of the pre-capture state (sim.momentum) within 1 %."""
    world = TwinWorld()
    world.reset(approach_start(math.radians(4), 0.06, speed=0.03))
    dt = world.config.substep
    before = None
    while not world.captured:
        assert world.time < 5.0, "no capture"
        q, qd, tp, tv = world.generalised_state()
        predicted = float(post_capture_rate(q[None], qd[None], tp[None], tv[None])[0])
        before = momentum(world)
        world.advance(dt)
    after = momentum(world)
    tel = world.telemetry()
    assert tel["capture"]["time"] == pytest.approx(world.time)
    assert tel["docking_distance"] < P.DOCKING_RADIUS
    np.testing.assert_allclose(after[0], before[0], rtol=1e-9, atol=1e-12)
    assert abs(after[1] - before[1]) < 1e-4 * abs(before[1])
    world.advance(3.0)  # the capture shock rings down through the locked chain within ~2 s
    tel = world.telemetry()
    rates = [b["angular_velocity"] for b in tel["state"]["bodies"].values()]
    assert max(rates) - min(rates) < 1e-3 * abs(predicted), "the captured assembly must turn as one body"
    assert tel["post_capture_rate"]["measured"] == pytest.approx(predicted, rel=1e-2)
    assert tel["post_capture_rate"]["at_capture"] == pytest.approx(predicted, rel=1e-3)
    # the shock's resolution through the locked chain costs a few 1e-6 N m s, once
    assert abs(momentum(world)[1] - before[1]) < 3e-4 * abs(before[1])
    assert tel["joint_separation"] < 1e-3


def test_guided_episode_captures_reports_once_then_keeps_spinning():
    world = TwinWorld()
    obs = world.reset(approach_start(math.radians(1), 0.2))
    guidance = PDGuidance.dock()
    for _ in range(150):
        obs, reward, terminated, truncated, info = world.step(guidance(obs))
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == Outcome.CAPTURED and info["status"] == "captured"
    assert reward > P.CAPTURE_REWARD - 50 and world.captured
    times = world.telemetry()["status_times"]
    assert times["approaching"] == 0.0 <= times["mid_way"] <= times["captured"] == info["time"]
    angle = world.state()["bodies"]["target"]["angle"]
    obs, reward, terminated, truncated, info = world.step(guidance(obs))
    assert (reward, terminated, truncated, info["outcome"]) == (0.0, False, False, Outcome.RUNNING)
    assert info["episode_over"] and not np.any(info["effort"])
    assert world.state()["bodies"]["target"]["angle"] != angle


def test_a_pin_formed_inside_a_guidance_step_reads_captured_at_once():
    world = TwinWorld()
    obs = world.reset(approach_start(math.radians(1), 0.2))
    guidance = PDGuidance.dock()
    while not world.captured:
        assert world.time < 30.0, "the docking guidance captures"
        if world.guidance_due:
            world.act(guidance(obs))
        transition = world.advance(world.config.substep)
        if transition is not None:
            obs = transition[0]
            assert world.status != "captured" or world.captured
    assert not world.guidance_due, "this start's pin forms between two guidance steps"
    assert world.status == world.telemetry()["status"] == "captured"
    assert not world.episode_over
    *_, info = world.advance(world.config.substep * 200)  # the step's end: the task's verdict
    assert info["outcome"] == Outcome.CAPTURED and world.status == info["status"] == "captured"


def test_live_slices_reproduce_step_exactly():
    """act() + many advance() slices of 1/30 s give the same physics and transition as step()."""
    a, b = TwinWorld(), TwinWorld()
    obs_a, obs_b = a.reset(seed=11), b.reset(seed=11)
    guidance = PDGuidance.hold(a.generalised_state()[0])
    for _ in range(3):
        ta = a.step(guidance(obs_a))
        assert b.guidance_due
        b.act(guidance(obs_b))
        results = [b.advance(1 / 30) for _ in range(6)]
        assert results[:5] == [None] * 5 and results[5] is not None
        tb = results[5]
        np.testing.assert_array_equal(ta[0], tb[0])
        assert ta[1] == tb[1]
        obs_a, obs_b = ta[0], tb[0]
    np.testing.assert_array_equal(trajectory_snapshot(a), trajectory_snapshot(b))


def test_joint_limits_are_physical_and_counted():
    start = InitialConditions.from_fields(
        x_c=1.17, y_c=1.2, q_c=0.0, q1=math.radians(88), q2=0.0, q3=0.0, x_t=2.33, y_t=1.2, q_t=0.0, qd_t=0.0
    )
    world = TwinWorld()
    world.reset(start)
    _p0, _l0 = momentum(world)
    rewards = []
    for _ in range(15):
        _, reward, *_, info = world.step([0, 0, 0, 0.1, 0, 0])
        rewards.append(reward)
    q = world.generalised_state()[0]
    assert q[3] == pytest.approx(P.JOINT_LIMIT, abs=1e-3)
    assert info["joints_at_limit"].tolist() == [True, False, False]
    assert rewards[-1] <= -P.ARM_LIMIT_PENALTY
    # the limit is a constraint between the bodies, so momentum changes only by the controller's effort
    world.hold_effort(np.zeros(6))
    p1, l1 = momentum(world)
    world.hold_effort([0, 0, 0, 0.02, 0, 0])
    world.advance(1.0)
    p2, l2 = momentum(world)
    assert np.linalg.norm(p2 - p1) < 1e-12 and abs(l2 - l1) < 1e-6


def test_drag_and_teleport_never_tear_the_arm_apart():
    world = TwinWorld()
    world.reset(FREE_FLIGHT_START)
    ee = world.state()["end_effector"]
    world.grab("link3", ee)
    world.drag_to((ee[0] + 0.25, ee[1] - 0.15))
    separation = 0.0
    for _ in range(150):
        world.advance(0.01)
        separation = max(separation, world.telemetry()["joint_separation"])
    assert np.linalg.norm(np.subtract(world.state()["end_effector"], (ee[0] + 0.25, ee[1] - 0.15))) < 0.05
    # the harshest pull: link 1 yanked sideways swings the light wrist into its limits
    elbow = world.state()["bodies"]["link1"]["position"]
    world.grab("link1", elbow)
    world.drag_to((elbow[0] - 0.5, elbow[1] - 0.5))
    for _ in range(250):
        world.advance(0.01)
        separation = max(separation, world.telemetry()["joint_separation"])
    assert world.release_grab() and not world.release_grab()
    world.advance(0.5)
    assert separation < 1e-3

    before = world.telemetry()
    omega = {n: b["angular_velocity"] for n, b in before["state"]["bodies"].items()}
    world.set_pose("chaser", 1.0, 1.0, before["state"]["q"][2] + 0.5)
    after = world.telemetry()
    assert after["joint_separation"] == pytest.approx(before["joint_separation"], abs=1e-12)
    np.testing.assert_allclose(after["state"]["q"][3:], before["state"]["q"][3:], atol=1e-12)
    np.testing.assert_allclose(after["state"]["qd"][2:], before["state"]["qd"][2:], atol=1e-12)
    assert after["kinetic_energy"] == pytest.approx(before["kinetic_energy"], rel=1e-12)
    assert {n: b["angular_velocity"] for n, b in after["state"]["bodies"].items()} == omega
    assert after["state"]["target_pose"] == before["state"]["target_pose"]


def test_captured_target_moves_with_the_chaser_and_release_lets_go():
    world = TwinWorld()
    world.reset(approach_start(math.radians(2), 0.06, speed=0.03))
    while not world.captured:
        world.advance(0.01)
    world.advance(0.2)
    before = world.telemetry()
    offset = np.subtract(before["state"]["target_pose"][:2], before["state"]["q"][:2])
    world.set_pose("chaser", 1.3, 1.0, before["state"]["q"][2])
    after = world.telemetry()
    moved_offset = np.subtract(after["state"]["target_pose"][:2], after["state"]["q"][:2])
    np.testing.assert_allclose(moved_offset, offset, atol=1e-12)
    assert after["joint_separation"] == pytest.approx(before["joint_separation"], abs=1e-12)
    world.advance(0.5)
    assert world.telemetry()["joint_separation"] < 1e-3
    with pytest.raises(ValueError, match="captured"):
        world.stop_target()
    world.release_capture()
    assert not world.captured
    world.advance(0.2)
    assert not world.captured, "capture re-arms only after the end-effector leaves the docking radius"
    with pytest.raises(ValueError, match="not captured"):
        world.release_capture()


def test_bad_input_is_rejected_and_leaves_the_world_unchanged():
    world = TwinWorld()
    with pytest.raises(ValueError, match="reset"):
        world.step(np.zeros(6))
    world.reset(FREE_FLIGHT_START)
    world.advance(0.3)
    snapshot, telemetry = trajectory_snapshot(world), world.telemetry()
    target = world.state()["target_pose"]
    bad_calls = [
        (lambda: world.set_pose("chaser", 0.05, 1.2, 0.0), "table"),
        (lambda: world.set_pose("chaser", float("nan"), 1.2, 0.0), "not finite"),
        (lambda: world.set_pose("target", 1.2, 1.2, 0.0), "overlap"),
        (lambda: world.set_pose("chaser", target[0] - 0.25, target[1], 0.0), "overlap"),
        (lambda: world.set_pose("arm", 1.0, 1.0, 0.0), "assembly"),
        (lambda: world.grab("link4", (1.0, 1.0)), "unknown body"),
        (lambda: world.grab("target", (0.3, 0.3)), "from 'target'"),
        (lambda: world.drag_to((1.0, 1.0)), "nothing is grabbed"),
        (lambda: world.apply_impulse("target", (float("inf"), 0.0)), "not finite"),
        (lambda: world.apply_impulse("target", (5.0, 0.0)), "max_impulse"),
        (lambda: world.apply_impulse("chaser", (0.1, 0.0), (3.0, 0.2)), "from 'chaser'"),
        (lambda: world.set_target_spin(float("nan")), "not finite"),
        (lambda: world.set_target_spin(10.0), "max_target_spin"),
        (lambda: world.step([0, 0, float("nan"), 0, 0, 0]), "not finite"),
        (lambda: world.step(np.zeros(5)), "shape"),
        (lambda: world.hold_effort([0, 0, 0, 0, 0, float("nan")]), "not finite"),
        (lambda: world.advance(-0.1), "outside"),
        (lambda: world.advance(float("nan")), "not finite"),
        (lambda: world.release_capture(), "not captured"),
    ]
    for call, message in bad_calls:
        with pytest.raises(ValueError, match=message):
            call()
        np.testing.assert_array_equal(trajectory_snapshot(world), snapshot)
    world.grab("chaser", world.state()["bodies"]["chaser"]["position"])
    with pytest.raises(ValueError, match="off the"):
        world.drag_to((4.0, 1.0))
    world.release_grab()
    np.testing.assert_array_equal(trajectory_snapshot(world), snapshot)
    assert world.time == telemetry["state"]["time"]
    beyond = InitialConditions.from_fields(
        x_c=1.17, y_c=1.2, q_c=0, q1=2.0, q2=0, q3=0, x_t=2.33, y_t=1.2, q_t=0, qd_t=0
    )
    with pytest.raises(ValueError, match="q1"):
        world.reset(beyond)
    np.testing.assert_array_equal(trajectory_snapshot(world), snapshot)
    with pytest.raises(ValueError, match="substep"):
        TwinConfig(substep=0.003)


def test_contacts_are_physical_events_and_collision_ends_the_episode():
    world = TwinWorld()
    start = InitialConditions.from_fields(
        x_c=1.75, y_c=1.2, q_c=0, q1=math.radians(60), q2=math.radians(60), q3=0, x_t=2.3, y_t=1.2, q_t=0, qd_t=0
    )
    world.reset(start)
    world.apply_impulse("chaser", (0.6, 0.0))
    for _ in range(40):
        _, _, terminated, _, info = world.step(np.zeros(6))
        if terminated:
            break
    assert terminated and info["outcome"] == Outcome.COLLIDED
    events = world.telemetry()["contacts"]
    first = next(e for e in events if e["event"] == "begin" and "target" in e["bodies"])
    assert set(first["bodies"]) == {"chaser", "target"} and 0 < first["time"] <= world.time
    assert first["point"] is not None
    # the bodies push each other apart instead of passing through
    world.advance(2.0)
    q, _, target_pose, target_vel = world.generalised_state()
    assert target_pose[0] - q[0] >= P.PLATFORM_SIDE - 2e-3 and target_vel[0] > 0


def test_same_inputs_give_bit_identical_trajectories():
    def run() -> np.ndarray:
        world = TwinWorld(seed=3)
        obs = world.reset()
        guidance = PDGuidance.hold(world.generalised_state()[0] + 0.05)
        frames = []
        for k in range(20):
            obs, *_ = world.step(guidance(obs))
            if k == 5:
                world.apply_impulse("target", (0.01, 0.02), world.state()["docking_port"])
                world.set_target_spin(0.05)
            if k == 8:
                world.grab("link2", world.state()["bodies"]["link2"]["position"])
                world.drag_to((1.0, 1.0))
            if k == 12:
                world.release_grab()
            frames.append(trajectory_snapshot(world))
        return np.array(frames)

    np.testing.assert_array_equal(run(), run())


def test_impulses_spin_and_stop_change_the_bodies_as_physics_says():
    world = TwinWorld()
    world.reset(FREE_FLIGHT_START)
    p0, l0 = momentum(world)
    com = np.array(world.telemetry()["combined_com"])
    port = np.array(world.state()["docking_port"])
    impulse = np.array([0.02, -0.01])
    world.apply_impulse("target", impulse, port)
    p1, l1 = momentum(world)
    np.testing.assert_allclose(p1 - p0, impulse, atol=1e-12)
    r = port - com
    assert l1 - l0 == pytest.approx(r[0] * impulse[1] - r[1] * impulse[0], abs=1e-12)
    world.set_target_spin(0.2)
    assert world.state()["target_velocity"][2] == 0.2
    assert world.observation()[12] == pytest.approx(0.2 / P.OBSERVATION_HALF_RANGE[12], rel=1e-6)
    world.stop_target()
    assert world.state()["target_velocity"] == [0.0, 0.0, 0.0]


def test_fuel_counts_the_controller_effort_until_capture():
    world = TwinWorld()
    obs = world.reset(approach_start(math.radians(1), 0.2))
    guidance = PDGuidance.dock()
    history = []
    while not world.episode_over:
        obs, *_ = world.step(guidance(obs))
        history.append(world.telemetry()["fuel"])
    fuel = world.telemetry()["fuel"]
    assert fuel["force"] > 0 and fuel["base_torque"] > 0 and fuel["joint_torque"] > 0
    assert fuel["force"] <= math.hypot(*P.EFFORT_LIMITS[:2]) * world.time
    assert all(a["force"] <= b["force"] for a, b in itertools.pairwise(history))
    world.step(np.full(6, 0.01))
    assert world.telemetry()["fuel"] == fuel, "no effort once the episode is over"


# The last guided state before the shipped policy docked from Table 4 IC 1 (recorded once, 2026-12-13):
# a pose whose locked chain slowly gained energy and blew up ~20 s after capture at 30 solver iterations.
RINGING_CAPTURE_START = InitialConditions(
    q=[
        1.8973436279519484,
        2.1047151143889486,
        -2.5455691589379543,
        0.46709114321779577,
        -0.22000048791073668,
        -0.9689140715753978,
    ],
    qd=[
        -0.01350867331938517,
        0.00731962105936447,
        -0.00406028718549358,
        0.0213231006883841,
        -0.04437777734852988,
        0.04127439220034527,
    ],
    target_pose=[2.3, 1.2, 5.93411945679033],
    target_spin=0.08726646259971647,
)


def test_captured_pair_stays_rigid_and_keeps_its_energy_for_30s():
    world = TwinWorld()
    world.reset(initial_conditions=RINGING_CAPTURE_START)
    while not world.captured:
        assert world.time < 1.0, "no capture"
        world.step(np.zeros(6))
    world.advance(1.0)
    energy = world.telemetry()["kinetic_energy"]
    for _ in range(3):
        world.advance(10.0)
    tel = world.telemetry()
    assert tel["kinetic_energy"] == pytest.approx(energy, rel=1e-3)
    assert tel["post_capture_rate"]["measured"] == pytest.approx(tel["post_capture_rate"]["at_capture"], rel=1e-2)
    assert tel["joint_separation"] < 1e-3
