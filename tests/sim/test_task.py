"""Reward, termination, resets and input validation of the analytic CaptureEnv."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim
from sim import kinematics, momentum
from sim import params as P
from sim.env import CaptureEnv
from sim.gym_env import CaptureVectorEnv
from sim.initial_conditions import FIELDS, InitialConditions
from sim.task import Collision, Outcome, evaluate

CODE = P.get_variant("code")
PAPER = P.get_variant("paper")


def evaluate_one(q, target_pose, spin, *, qd=None, clamped=0, armed=True, steps=1, variant=CODE, bugs=False):
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.zeros_like(q) if qd is None else np.atleast_2d(np.asarray(qd, dtype=float))
    return evaluate(
        q,
        qd,
        np.atleast_2d(target_pose),
        np.array([[0.0, 0.0, spin]]),
        np.array([clamped]),
        np.array([armed]),
        np.array([steps]),
        P.get_variant(variant),
        bugs,
    )


def docked_pose(q_t=math.pi / 2):
    """The worked docking example of docs/model.md: the end-effector on the port, pointing into the cone."""
    target = np.array([P.TABLE_X * 2 / 3, 1.2, q_t])
    q = np.array([0.0, 0.0, q_t - math.pi, 0.0, 0.0, 0.0])  # q_c + sum(q) - q_t = pi: ideal orientation
    q[:2] = kinematics.docking_port(target[None])[0] - (kinematics.end_effector(q[None])[0] - q[:2])
    return q, target


def test_worked_docking_example_code_variant():
    q, target = docked_pose()
    np.testing.assert_allclose(q[:2], [1.166, 1.342], atol=2e-3)  # the worked example's chaser position
    r = evaluate_one(q, target, 5 * P.DEG)
    assert r.outcome[0] == Outcome.CAPTURED
    np.testing.assert_allclose(r.capture_terms[0], [0, 1.05, 2.18, 0.49], atol=0.01)
    assert r.reward[0] == pytest.approx(121.28, abs=0.01)
    assert not r.midway_armed[0]


def test_paper_variant_angle_term_and_rate_weight():
    q, target = docked_pose()
    r = evaluate_one(q, target, 5 * P.DEG, variant="paper")
    # literally, the paper's formula penalises the ideal orientation with the full 50
    assert r.capture_terms[0, 0] == pytest.approx(50.0)
    assert r.capture_terms[0, 2] == pytest.approx(2 * 2.18, abs=0.02)


def test_docking_angle_term_grows_with_misalignment():
    q, target = docked_pose()
    values = []
    for offset in (math.pi / 4, math.pi / 2, math.pi):
        bent = q.copy()
        bent[2] += offset  # rotate the whole chaser: same port distance is not needed for the term itself
        values.append(evaluate_one(bent, target, 0.0).capture_terms[0, 0])
    np.testing.assert_allclose(values, [19.13, 35.36, 50.0], atol=0.01)


def test_midway_paid_once():
    q, target = docked_pose()
    q = q.copy()
    # move 7 cm straight back along the approach axis: inside the mid-way disc, outside docking
    axis = kinematics.unit(np.array([kinematics.end_effector_angle(q[None])[0]]))[0]
    q[:2] -= 0.07 * axis
    first = evaluate_one(q, target, 0.0)
    assert first.outcome[0] == Outcome.RUNNING
    assert first.reward[0] == pytest.approx(P.MIDWAY_REWARD)
    second = evaluate_one(q, target, 0.0, armed=bool(first.midway_armed[0]))
    assert second.reward[0] == 0.0


def far_state():
    return np.array([1.1667, 1.2, 0.0, 0.0, 0.0, 0.0]), np.array([2.3333, 1.2, 0.0])


def test_arm_limit_penalty_per_joint_and_any():
    q, target = far_state()
    assert evaluate_one(q, target, 0.0, clamped=2).reward[0] == -10.0
    assert evaluate_one(q, target, 0.0, clamped=2, variant="paper").reward[0] == -5.0


def test_off_table_penalty_code_and_paper():
    q, target = far_state()
    q[0] = 0.1  # centre on the table, square hanging over the edge
    code = evaluate_one(q, target, 0.0)
    assert (code.outcome[0], code.reward[0]) == (Outcome.OFF_TABLE, -100.0)
    assert evaluate_one(q, target, 0.0, variant="paper").outcome[0] == Outcome.RUNNING
    q[0] = -0.01
    assert evaluate_one(q, target, 0.0, variant="paper").outcome[0] == Outcome.OFF_TABLE
    spun, _ = far_state()
    spun[2] = 6 * math.pi + 0.1
    assert evaluate_one(spun, target, 0.0).outcome[0] == Outcome.OFF_TABLE


def test_timeout():
    q, target = far_state()
    assert evaluate_one(q, target, 0.0, steps=P.MAX_EPISODE_STEPS - 1).outcome[0] == Outcome.RUNNING
    assert evaluate_one(q, target, 0.0, steps=P.MAX_EPISODE_STEPS).outcome[0] == Outcome.TIMEOUT


def _place_point(q, lever, world_point):
    q = q.copy()
    q[:2] += world_point - kinematics.point_position(q[None], lever)[0]
    return q


@pytest.mark.parametrize("kind", list(Collision)[1:])
def test_each_collision_kind_ends_with_zero_reward(kind):
    target = np.array([2.3, 0.7, 0.0])  # low on the table, so a chaser reaching down from above stays on it
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    ee_lever, elbow_lever = kinematics.POINT_LEVERS["end_effector"], kinematics.POINT_LEVERS["elbow"]
    if kind == Collision.END_EFFECTOR_IN_TARGET:
        q[2] = -math.pi / 2  # arm points along +x
        q = _place_point(q, ee_lever, target[:2] + [-0.1, 0.0])
    elif kind == Collision.END_EFFECTOR_IN_CONE_WALL:
        q[2] = math.pi  # arm points down (-y) onto the target's +y face
        q = _place_point(q, ee_lever, target[:2] + [0.13, 0.17])  # between the face and cone wall 1
    elif kind == Collision.CHASER_HITS_TARGET:
        q[:2] = target[:2] + [-0.29, 0.0]
    else:
        q[2] = -math.pi / 2
        q[4] = math.pi / 2  # forearm folded up, so only the elbow enters the target
        q = _place_point(q, elbow_lever, target[:2] + [-0.12, -0.05])
    r = evaluate_one(q, target, 0.0, armed=False)  # (the cone-wall case also lies in the mid-way disc)
    assert r.outcome[0] == Outcome.COLLIDED
    assert r.collision[0] == kind
    assert r.reward[0] == 0.0


def test_momentum_bug_switch_reproduces_original_and_agrees_at_rest():
    q = np.array([[1.2, 1.2, 0.4, 0.3, -0.5, 0.7]])
    target_pose = np.array([[2.3, 1.2, 0.2]])
    spin = np.array([[0.0, 0.0, 0.1]])
    rest = np.zeros((1, 6))
    assert momentum.h_cmt(q, rest, target_pose, spin, True) == pytest.approx(momentum.h_cmt(q, rest, target_pose, spin))
    qd = np.array([[0.03, -0.02, 0.1, 0.3, -0.2, 0.4]])
    correct = momentum.h_cmt(q, qd, target_pose, spin)
    buggy = momentum.h_cmt(q, qd, target_pose, spin, True)
    assert 1e-4 < abs(buggy - correct)[0] < 0.2
    # the correct one is the sum over bodies of I w + m (p - p_cmt) x v, recomputed here from the Jacobians
    jv, jw = kinematics.link_jacobians(q)
    v = np.einsum("nkij,nj->nki", jv, qd)[0]
    p = kinematics.body_positions(q)[0]
    m = np.append(P.BODY_MASSES, P.TARGET_MASS)
    pos = np.vstack([p, target_pose[0, :2]])
    c = (m[:, None] * pos).sum(0) / m.sum()
    h = sum(P.BODY_INERTIAS[k] * (jw[k] @ qd[0]) + P.BODY_MASSES[k] * momentum.cross2(p[k] - c, v[k]) for k in range(4))
    h += P.TARGET_INERTIA * 0.1
    assert correct[0] == pytest.approx(h, rel=1e-12)


def test_same_seed_same_episodes_and_resets_inside_table3():
    def run(seed):
        env = CaptureEnv(64, seed=seed, auto_reset=True)
        obs = [env.reset()]
        rng = np.random.default_rng(0)
        for _ in range(40):
            obs.append(env.step(rng.uniform(-1, 1, (64, 6)) * P.ACTION_BOUNDS)[0])
        return np.stack(obs)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))
    env = CaptureEnv(4096, seed=1)
    env.reset()
    v = CODE
    assert np.all(np.abs(env.q[:, 0] - v.nominal_x_c) <= 0.05) and np.all(np.abs(env.q[:, 1] - 1.2) <= 0.05)
    assert np.all(np.abs(env.q[:, 2]) <= math.pi) and np.all(np.abs(env.q[:, 3:]) <= math.pi / 2)
    assert np.all(np.abs(env.target_pose[:, 0] - v.nominal_x_t) <= 0.05)
    assert np.all(np.abs(env.target_vel[:, 2]) <= 10 * P.DEG)
    assert np.abs(env.target_vel[:, 2]).max() > 9.5 * P.DEG
    assert np.all(env.qd == 0)


def test_episode_bookkeeping_and_auto_reset():
    env = CaptureEnv(32, seed=0, auto_reset=True)
    env.reset()
    total = np.zeros(32)
    done_seen = False
    for _ in range(P.MAX_EPISODE_STEPS):
        _obs, _reward, term, trunc, info = env.step(np.tile(P.ACTION_BOUNDS, (32, 1)))
        total += info["task_reward"]
        done = term | trunc
        if done.any():
            np.testing.assert_allclose(info["episode_return"][done], total[done])
            assert (info["outcome"][done] != Outcome.RUNNING).all()
            assert (env.steps[done] == 0).all()
            total[done] = 0
            done_seen = True
    assert done_seen


def test_step_without_reset_and_bad_inputs_raise():
    env = CaptureEnv(2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 6\)"):
        env.step(np.zeros((3, 6)))
    bad = np.zeros((2, 6))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"action\[1, 4\] = nan"):
        env.step(bad)
    bad[1, 4] = np.inf
    with pytest.raises(ValueError, match="not finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="unknown task variant 'papr'"):
        CaptureEnv(1, variant="papr")
    fields = dict(P.TABLE4_INITIAL_CONDITIONS["ic1"])
    with pytest.raises(ValueError, match=r"q2 = 95.00 deg"):
        env.reset(initial_conditions=InitialConditions.from_fields(**dict(fields, q2=95 * P.DEG)))
    with pytest.raises(ValueError, match="off the"):
        env.reset(initial_conditions=InitialConditions.from_fields(**dict(fields, x_c=0.05)))
    with pytest.raises(ValueError, match="not finite"):
        env.reset(initial_conditions=InitialConditions.from_fields(**dict(fields, q_t=np.nan)))
    with pytest.raises(ValueError, match="unknown initial-condition field"):
        InitialConditions.from_fields(**dict(fields, z_c=1.0))
    # the state is untouched by the rejected calls
    before = env.q.copy()
    with pytest.raises(ValueError):
        env.step(bad)
    np.testing.assert_array_equal(env.q, before)


def test_out_of_bound_actions_are_clipped_not_rejected():
    a, b = CaptureEnv(1, seed=5), CaptureEnv(1, seed=5)
    a.reset(), b.reset()
    a.step(np.array([[1.0, -1.0, 1.0, 1.0, -1.0, 1.0]]))
    b.step(np.array([[1.0, -1.0, 1.0, 1.0, -1.0, 1.0]]) * P.ACTION_BOUNDS)
    np.testing.assert_array_equal(a.q, b.q)


def test_table4_initial_conditions():
    for name in ("ic1", "ic2", "ic3"):
        ic = InitialConditions.table4(name)
        ic.validate()
        assert set(ic.as_fields()) == set(FIELDS)
    np.testing.assert_allclose(InitialConditions.table4("ic3").q[0, 3:5], [math.pi / 2, math.pi / 2])
    with pytest.raises(ValueError, match="ic4"):
        InitialConditions.table4("ic4")


def test_gymnasium_single_and_vector():
    env = gym.make(sim.ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1, options={"table4": "ic2"})
    assert obs.shape == (16,) and obs.dtype == np.float32
    obs, reward, _, _, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and info["outcome"] == Outcome.RUNNING
    vec = gym.make_vec(sim.ENV_ID, num_envs=16, vectorization_mode="vector_entry_point")
    assert isinstance(vec, CaptureVectorEnv)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (16, 16)
    obs, reward, _term, _trunc, info = vec.step(vec.action_space.sample())
    assert reward.shape == (16,) and obs.shape == (16, 16)


def test_observation_layout_and_normalisation():
    env = CaptureEnv(1)
    obs = env.reset(initial_conditions=InitialConditions.table4("ic2"))[0]
    ic = P.TABLE4_INITIAL_CONDITIONS["ic2"]
    assert obs[P.OBSERVATION_NAMES.index("x_c")] == pytest.approx((1.2 - 1.75) / 1.75)
    assert obs[P.OBSERVATION_NAMES.index("q1")] == pytest.approx(ic["q1"] / (math.pi / 2))
    assert obs[P.OBSERVATION_NAMES.index("qd_t")] == pytest.approx(ic["qd_t"] / (15 * P.DEG))
    assert obs[P.OBSERVATION_NAMES.index("q_t-q_c")] == pytest.approx(
        ((ic["q_t"] - ic["q_c"]) % (2 * math.pi) - math.pi) / math.pi
    )


def test_cone_bearing_measures_from_the_cone_axis_seen_from_the_port():
    from sim.geometry import cone_bearing

    port = P.DOCKING_PORT
    body = np.array([port + [0.0, 1.0], port + [1.0, 0.0], port + [-1.0, 0.0], port + [0.0, -1.0]])
    expected = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi])
    for angle in (0.0, 0.7, -2.5):
        pose = np.array([1.2, 0.8, angle])
        points = pose[:2] + kinematics.rotate(np.full(4, angle), body)
        got = cone_bearing(points, np.broadcast_to(pose, (4, 3)))
        assert np.allclose(np.cos(got - expected), 1.0) and np.all((got >= -math.pi) & (got < math.pi))
