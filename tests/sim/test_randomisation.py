"""Training-time randomisation in CaptureEnv (sim.randomisation): off is the unrandomised model
bit for bit; on, each env draws its own strengths per episode and they act as the lab's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import params as P
from sim.env import CaptureEnv
from sim.randomisation import FACTORS, LAB_NOISE_STD, NO_RANDOMISATION, Randomisation, VariableDelay
from sim.realism import LAB_TARGET_MASS, REALISM


def _rollout(env: CaptureEnv, steps: int = 60, seed: int = 3):
    rng = np.random.default_rng(seed)
    obs = [env.reset()]
    rewards, states = [], []
    for _ in range(steps):
        a = rng.uniform(-1, 1, size=(env.num_envs, 6)) * P.ACTION_BOUNDS
        o, r, _, _, _ = env.step(a)
        obs.append(o)
        rewards.append(r)
        states.append(np.concatenate([env.q, env.qd, env.target_pose, env.target_vel, env.target_scale], axis=1))
    return np.array(obs), np.array(rewards), np.array(states)


@pytest.mark.parametrize("realism", ["ideal", "sensor_noise", "delay", "target_mass"])
def test_randomisation_off_is_bit_identical(realism):
    base = CaptureEnv(16, seed=5, auto_reset=True, realism=realism)
    off = CaptureEnv(
        16,
        seed=5,
        auto_reset=True,
        realism=realism,
        randomisation=Randomisation(),
        despin_penalty=0.0,
        slow_spin_share=0.0,
        slow_spin_half_range=math.radians(3.0),
    )
    for a, b in zip(_rollout(base), _rollout(off), strict=True):
        assert np.array_equal(a, b)


def test_each_env_draws_its_own_strengths_per_episode():
    r = Randomisation(sensor_noise=2.0, action_delay=2.0, target_mass=2.0)
    env = CaptureEnv(400, seed=1, randomisation=r)
    env.reset()
    assert env.strengths.shape == (400, len(FACTORS)) and (env.strengths[:, 3:] == 0).all()
    f = env.strengths[:, :3]
    assert (f >= 0).all() and (f <= 2).all()
    assert abs(f.mean() - 1.0) < 0.1 and len(np.unique(f[:, 0])) == 400
    assert set(np.unique(env.delay.steps)) == {0, 1, 2}
    assert np.array_equal(env.delay.steps, np.rint(f[:, 1]).astype(int))
    spread = np.abs(env.target_scale - 1.0)
    assert (spread <= f[:, 2:3] * LAB_TARGET_MASS["target_mass_spread"] + 1e-12).all()
    first = f.copy()
    env.reset()
    assert not np.array_equal(first, env.strengths[:, :3])


def test_noise_strength_scales_the_lab_noise_per_env():
    env = CaptureEnv(2000, seed=2, randomisation=Randomisation(sensor_noise=2.0))
    env.reset()
    err = env.measured[0] - env.q  # (N, 6)
    f = env.strengths[:, 0]
    ratio = err / LAB_NOISE_STD[0]
    # noise / (f x lab std) is standard normal in every coordinate
    z = ratio / f[:, None]
    assert np.allclose(z.std(axis=0), 1.0, atol=0.06)
    assert np.allclose(z.mean(axis=0), 0.0, atol=0.06)


def test_variable_delay_applies_each_envs_own_delay():
    d = VariableDelay(2, 3)
    d.set(slice(None), np.array([0, 1, 2]))
    a1, a2, a3 = (np.full((3, 6), k, dtype=float) for k in (1, 2, 3))
    assert np.array_equal(d(a1)[:, 0], [1, 0, 0])
    assert np.array_equal(d(a2)[:, 0], [2, 1, 0])
    assert np.array_equal(d(a3)[:, 0], [3, 2, 1])


def test_despin_penalty_is_subtracted_at_capture_only_and_capped():
    from policies.registry import load_policy
    from sim.initial_conditions import InitialConditions

    policy = load_policy("d4pg")
    ic = InitialConditions.table4("ic2")
    for cap in (P.MIDWAY_REWARD, 1e-3):
        shaped = CaptureEnv(1, seed=0, despin_penalty=5.0 / P.DEG, despin_penalty_cap=cap)
        plain = CaptureEnv(1, seed=0)
        obs = shaped.reset(initial_conditions=ic)
        plain.reset(initial_conditions=ic)
        for _ in range(P.MAX_EPISODE_STEPS):
            a = policy(obs)
            obs, r, term, trunc, info = shaped.step(a)
            _, r0, _, _, info0 = plain.step(a)
            assert np.array_equal(info["task_reward"], info0["task_reward"])
            if term[0] or trunc[0]:
                break
            assert r[0] == r0[0]
        assert info["outcome"][0] == 1
        expected = min(5.0 / P.DEG * abs(info["post_capture_rate"][0]), cap)
        assert r0[0] - r[0] == pytest.approx(expected, rel=1e-12)
        assert info["episode_return"][0] == info0["episode_return"][0]


def test_bad_randomisation_values_are_refused():
    for bad in (-0.1, math.nan, math.inf, 6.0, True, "2"):
        with pytest.raises(ValueError, match="randomisation sensor_noise"):
            Randomisation(sensor_noise=bad)
    with pytest.raises(ValueError, match="fixes sensor_noise"):
        CaptureEnv(1, realism="sensor_noise", randomisation=Randomisation(sensor_noise=1.0))
    with pytest.raises(ValueError, match="despin_penalty"):
        CaptureEnv(1, despin_penalty=-1.0)
    for share, half in ((1.5, 0.01), (-0.1, 0.01), (math.nan, 0.01), (0.3, -0.01), (0.3, 1.0)):
        with pytest.raises(ValueError, match="slow_spin"):
            CaptureEnv(1, slow_spin_share=share, slow_spin_half_range=half)
    assert Randomisation() == NO_RANDOMISATION and not NO_RANDOMISATION.active
    assert REALISM["target_mass"].target_mass_spread == LAB_TARGET_MASS["target_mass_spread"]


def test_a_share_of_slow_spins_is_drawn_from_the_slow_range():
    half = math.radians(2.0)
    env = CaptureEnv(2000, seed=1, slow_spin_share=0.5, slow_spin_half_range=half)
    env.reset()
    spin = np.abs(env.target_vel[:, 2])
    wide = P.RESET_HALF_RANGE["qd_t"]
    expected = 0.5 + 0.5 * half / wide  # the slow half, and the uniform draw's own share below 2 deg/s
    assert abs((spin <= half).mean() - expected) < 0.04
    assert spin.max() > 0.9 * wide and spin.max() <= wide
    every = CaptureEnv(500, seed=1, slow_spin_share=1.0, slow_spin_half_range=half)
    every.reset()
    assert np.abs(every.target_vel[:, 2]).max() <= half
