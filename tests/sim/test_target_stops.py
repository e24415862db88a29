"""The stopped-target training perturbation of CaptureEnv (sim.target_stops): off is the model
without it bit for bit; on, a drawn share of episodes has its target stopped and turned once, the
way the paper's second perturbation experiment does it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.d4pg.presets import PRESETS, Preset
from policies.evaluation.experiments import AnalyticEpisode
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.target_stops import STOP_WINDOW, TargetStops


def _rollout(env: CaptureEnv, steps: int = 80, seed: int = 3):
    rng = np.random.default_rng(seed)
    obs = [env.reset()]
    states = []
    for _ in range(steps):
        o, r, _, _, _ = env.step(rng.uniform(-1, 1, size=(env.num_envs, 6)) * P.ACTION_BOUNDS)
        obs.append(o)
        states.append(np.concatenate([env.q, env.qd, env.target_pose, env.target_vel, r[:, None]], axis=1))
    return np.array(obs), np.array(states)


def test_off_is_bit_identical():
    base = CaptureEnv(16, seed=5, auto_reset=True)
    off = CaptureEnv(16, seed=5, auto_reset=True, target_stop_share=0.0)
    for a, b in zip(_rollout(base), _rollout(off), strict=True):
        assert np.array_equal(a, b)
    assert (off.stops.at_step == -1).all()


def test_a_share_of_episodes_draws_one_stop_in_the_window_and_the_starts_stay():
    env = CaptureEnv(4000, seed=2, target_stop_share=0.3)
    plain = CaptureEnv(4000, seed=2)
    assert np.array_equal(env.reset(), plain.reset())  # the stops' own generator: same starts
    drawn = env.stops.at_step >= 0
    assert abs(drawn.mean() - 0.3) < 0.03
    first, last = (round(t / P.CONTROL_DT) for t in STOP_WINDOW)
    steps = env.stops.at_step[drawn]
    assert steps.min() == first and steps.max() == last
    assert first * P.CONTROL_DT <= P.PERTURBATION_TIME <= last * P.CONTROL_DT
    turns = env.stops.turn[drawn]
    assert (
        np.abs(turns).max() <= P.TARGET_TURN
        and turns.max() > 0.9 * P.TARGET_TURN
        and turns.min() < -0.9 * P.TARGET_TURN
    )
    before = env.stops.at_step.copy()
    env.reset()
    assert not np.array_equal(before, env.stops.at_step)  # a new draw per episode


def test_a_drawn_stop_is_the_experiments_stop_and_turn():
    """From Table 4 IC 2 with the same actions, the drawn stop at 8 s turning +60 deg gives the same
    trajectory, bit for bit, as the experiment's own stop-and-turn applied at 8 s."""
    ic = InitialConditions.table4("ic2")
    drawn = CaptureEnv(1, seed=0, target_stop_share=1.0)
    drawn.reset(initial_conditions=ic)
    stop_step = round(P.PERTURBATION_TIME / P.CONTROL_DT)
    drawn.stops.at_step[:] = stop_step
    drawn.stops.turn[:] = P.TARGET_TURN
    experiment = AnalyticEpisode(seed=0)
    experiment.reset(ic)
    rng = np.random.default_rng(4)
    spin_before = drawn.target_vel[0, 2]
    assert spin_before != 0.0
    for step in range(60):
        a = rng.uniform(-0.2, 0.2, size=6) * P.ACTION_BOUNDS  # a slow drift: the chaser stays outside the mid-way disc
        if step == stop_step:
            attitude = drawn.target_pose[0, 2]
            experiment.stop_and_turn_target(P.TARGET_TURN)
        drawn.step(a[None])
        experiment.step(a)
        assert np.array_equal(drawn.target_pose[0], experiment.env.target_pose[0])
        assert np.array_equal(drawn.q[0], experiment.env.q[0])
    assert drawn.stops.applied[0]
    assert drawn.target_vel[0, 2] == 0.0
    assert drawn.target_pose[0, 2] == pytest.approx(attitude + P.TARGET_TURN)


def test_no_stop_once_the_chaser_is_inside_the_midway_disc():
    stops = TargetStops(3, share=1.0, seed=1)
    stops.draw(np.ones(3, dtype=bool))
    stops.at_step[:] = 10
    stops.turn[:] = 0.5
    pose, vel = np.zeros((3, 3)), np.tile([0.0, 0.0, 0.1], (3, 1))
    armed = np.array([True, False, True])
    hit = stops.apply(np.array([10, 10, 9]), armed, pose, vel)
    assert hit.tolist() == [True, False, False]
    assert vel[:, 2].tolist() == [0.0, 0.1, 0.1] and pose[:, 2].tolist() == [0.5, 0.0, 0.0]
    hit = stops.apply(np.array([11, 11, 10]), np.ones(3, dtype=bool), pose, vel)
    assert hit.tolist() == [False, False, True]  # env 1's stop fell inside the disc: it is not retried
    assert stops.applied.all()


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, math.inf, True, "0.3"])
def test_bad_shares_are_refused(bad):
    with pytest.raises(ValueError, match="target_stop_share"):
        CaptureEnv(1, target_stop_share=bad)


def test_the_preset_field_reaches_the_env_and_old_configs_load_without_it():
    preset = PRESETS["v3-slow"].with_changes(train_target_stop_share=0.3)
    env = CaptureEnv(8, seed=0, **preset.env_kwargs())
    assert env.stops.share == 0.3
    old = PRESETS["v3-slow"].as_dict()
    del old["train_target_stop_share"]
    assert Preset.from_dict(old) == PRESETS["v3-slow"]
    assert PRESETS["v3-slow"].env_kwargs()["target_stop_share"] == 0.0
