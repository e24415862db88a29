"""Evaluation conditions of ``sim.realism`` change what they claim, and nothing else."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.evaluation.evaluate import evaluate
from sim import params as P
from sim.env import CaptureEnv
from sim.momentum import SYSTEM_INERTIAS
from sim.realism import REALISM, Realism, get_realism
from sim.task import observe


def _actions(rng: np.random.Generator, steps: int, n: int) -> np.ndarray:
    return rng.uniform(-1, 1, size=(steps, n, 6)) * P.ACTION_BOUNDS


def test_sensor_noise_has_the_stated_statistics_and_reaches_the_observation():
    condition = REALISM["sensor_noise"]
    env = CaptureEnv(4000, seed=3, realism=condition)
    env.reset()
    q_m, qd_m, pose_m, vel_m = env.measured
    stds = condition.state_noise_std()
    for measured, true, std in zip(
        (q_m, qd_m, pose_m, vel_m), (env.q, env.qd, env.target_pose, env.target_vel), stds, strict=True
    ):
        err = measured - true
        for k in range(len(std)):
            if std[k] == 0:
                assert np.array_equal(err[:, k], np.zeros(len(err)))
            else:
                assert abs(err[:, k].std() / std[k] - 1) < 0.05, (k, err[:, k].std(), std[k])
                assert abs(err[:, k].mean()) < 4 * std[k] / math.sqrt(len(err))
    assert stds[0][0] == pytest.approx(0.005) and stds[0][3] == pytest.approx(math.radians(0.2))
    assert not np.allclose(env.observation(), observe(env.q, env.qd, env.target_pose, env.target_vel))
    # a fresh draw at every step
    env.step(np.zeros((4000, 6)))
    assert not np.allclose(env.measured[0] - env.q, q_m - env.q)


def test_the_starts_of_a_seed_are_the_same_under_every_condition():
    ideal = CaptureEnv(64, seed=11)
    ideal.reset()
    for name in ("sensor_noise", "delay", "target_mass"):
        env = CaptureEnv(64, seed=11, realism=name)
        env.reset()
        np.testing.assert_array_equal(env.q, ideal.q)
        np.testing.assert_array_equal(env.target_vel, ideal.target_vel)


def test_ideal_is_the_training_model_unchanged():
    rng = np.random.default_rng(0)
    a = CaptureEnv(32, seed=5, auto_reset=True)
    b = CaptureEnv(32, seed=5, auto_reset=True, realism="ideal")
    a.reset(), b.reset()
    for act in _actions(rng, 40, 32):
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)


def test_the_delay_applies_each_action_one_guidance_step_later():
    rng = np.random.default_rng(1)
    steps = _actions(rng, 30, 8)
    delayed = CaptureEnv(8, seed=2, realism="delay")
    ideal = CaptureEnv(8, seed=2)
    delayed.reset(), ideal.reset()
    shifted = np.concatenate([np.zeros((1, 8, 6)), steps[:-1]])
    for k in range(len(steps)):
        delayed.step(steps[k])
        ideal.step(shifted[k])
        np.testing.assert_array_equal(delayed.q, ideal.q)
        np.testing.assert_array_equal(delayed.qd, ideal.qd)
        if delayed.needs_reset.any():
            break
    assert k > 5


def test_target_mass_and_inertia_are_scaled_per_episode_and_reach_the_momentum():
    env = CaptureEnv(2000, seed=4, realism="target_mass")
    env.reset()
    scale = env.target_scale
    assert scale.min() >= 0.8 and scale.max() <= 1.2 and scale.std(axis=0).min() > 0.1
    assert abs(np.corrcoef(scale[:, 0], scale[:, 1])[0, 1]) < 0.1
    # with the chaser at rest and the target only spinning, h_cmt is the target's spin momentum
    env.qd[:] = 0.0
    _, _, _, _, info = env.step(np.zeros((2000, 6)))
    spin = env.target_vel[:, 2]
    np.testing.assert_allclose(info["h_cmt"], scale[:, 1] * SYSTEM_INERTIAS[4] * spin, rtol=1e-9, atol=1e-12)
    ideal = CaptureEnv(2000, seed=4)
    ideal.reset()
    ideal.qd[:] = 0.0
    _, _, _, _, info_ideal = ideal.step(np.zeros((2000, 6)))
    np.testing.assert_allclose(info_ideal["h_cmt"], SYSTEM_INERTIAS[4] * spin, rtol=1e-9, atol=1e-12)
    # a reset episode draws new factors
    before = env.target_scale[:10].copy()
    env.reset()
    assert not np.array_equal(before, env.target_scale[:10])


def test_wide_spin_draws_beyond_the_training_range():
    env = CaptureEnv(4000, seed=6, realism="wide_spin")
    env.reset()
    spin = np.abs(env.target_vel[:, 2])
    assert spin.max() <= math.radians(15.0) + 1e-12
    assert (spin > P.RESET_HALF_RANGE["qd_t"]).mean() > 0.25


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"position_noise": -0.001}, "position_noise"),
        ({"joint_noise": float("nan")}, "joint_noise"),
        ({"action_delay_steps": 1.5}, "action_delay_steps"),
        ({"action_delay_steps": 99}, "action_delay_steps"),
        ({"target_mass_spread": 1.0}, "target_mass_spread"),
        ({"target_spin_half_range": 10.0}, "target_spin_half_range"),
        ({"velocity_noise": "5"}, "velocity_noise"),
    ],
)
def test_a_bad_realism_value_is_a_clear_error(changes, field):
    with pytest.raises(ValueError, match=field):
        Realism("custom", "a bad one", **changes)


def test_unknown_conditions_and_lab_physics_in_the_analytic_model_are_refused_by_name():
    with pytest.raises(ValueError, match="'bogus'.*sensor_noise"):
        get_realism("bogus")
    with pytest.raises(ValueError, match="'bogus'"):
        CaptureEnv(2, realism="bogus")
    with pytest.raises(ValueError, match="'plume'.*plume_efficiency.*pymunk"):
        evaluate("zero", 2, 0, "analytic", realism="plume")
    with pytest.raises(ValueError, match="'spot-lab'.*table_slope.*TwinWorld"):
        CaptureEnv(2, realism="spot-lab")


def test_evaluate_reports_the_condition_and_its_spin_bins():
    summary = evaluate("zero", 16, 0, "analytic", realism="wide_spin")
    assert summary["realism"] == "wide_spin"
    bins = summary["capture_rate_by_spin_bin"]
    assert bins[0]["spin_deg_s"][0] == pytest.approx(-15.0) and bins[-1]["spin_deg_s"][1] == pytest.approx(15.0)
