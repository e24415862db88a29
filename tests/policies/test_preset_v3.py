"""The v3 preset: its fields reach the workers' CaptureEnv, and run folders written before the
fields existed load with the behaviour they trained with."""

from __future__ import annotations

import math

import numpy as np

from policies.d4pg.presets import Preset, get_preset
from policies.training.workers import RolloutWorker
from sim import params as P
from sim.randomisation import NO_RANDOMISATION, Randomisation


def test_v3_is_v2_plus_the_lab_fields():
    v2, v3 = get_preset("v2").as_dict(), get_preset("v3").as_dict()
    changed = {k for k in v3 if v3[k] != v2[k]}
    assert changed == {
        "name",
        "bf16",
        "train_spin_half_range",
        "randomise_sensor_noise",
        "randomise_action_delay",
        "randomise_target_mass",
        "despin_penalty",
    }
    assert v3["train_spin_half_range"] >= math.radians(15.0) - 1e-12


def test_a_preset_dict_without_the_new_fields_loads_as_before():
    old = get_preset("v2").as_dict()
    for k in (
        "train_spin_half_range",
        "randomise_sensor_noise",
        "randomise_action_delay",
        "randomise_target_mass",
        "despin_penalty",
        "despin_penalty_cap",
        "randomise_joint_friction",
        "randomise_table_slope",
        "randomise_bearing_drag",
        "randomise_thruster_quantisation",
        "randomise_plume",
        "randomise_com_offset",
        "tracking_gain",
        "train_slow_spin_share",
        "train_slow_spin_half_range",
    ):
        old.pop(k)
    preset = Preset(**{**old, "hidden": tuple(old["hidden"])})
    assert preset == get_preset("v2")
    assert preset.randomisation() == NO_RANDOMISATION
    assert preset.training_realism().name == "ideal"
    assert preset.despin_penalty_at(10**9) == 0.0
    assert preset.env_kwargs()["tracking_gain"] == 0.0
    assert preset.env_kwargs()["slow_spin_share"] == 0.0


def test_the_new_randomisation_fields_reach_the_randomisation():
    preset = get_preset("v3").with_changes(
        randomise_thruster_quantisation=1.5, randomise_plume=0.5, randomise_com_offset=2.0, tracking_gain=0.2
    )
    r = preset.env_kwargs()["randomisation"]
    assert (r.thruster_quantisation, r.plume, r.com_offset) == (1.5, 0.5, 2.0)
    assert preset.env_kwargs()["tracking_gain"] == 0.2
    v3 = get_preset("v3").randomisation()
    assert (v3.thruster_quantisation, v3.plume, v3.com_offset) == (0.0, 0.0, 0.0) and not v3.in_periods


def test_the_workers_env_takes_the_presets_fields():
    preset = get_preset("v3").with_changes(num_envs=8, penalty_start_steps=0, penalty_ramp_steps=100)
    worker = RolloutWorker(preset, 0, 1, seed=0)
    worker.collect(2, env_steps=5, start=0)
    env = worker.env
    assert env.randomisation == Randomisation(sensor_noise=2.0, action_delay=2.0, target_mass=2.0)
    assert env.realism.target_spin_half_range == preset.train_spin_half_range
    assert (
        env.despin_penalty == preset.despin_penalty * 13 / 100
    )  # last step at 5 + 8 env steps: phased in with the collision penalty
    assert env.despin_penalty_cap == P.MIDWAY_REWARD
    assert (env.strengths[:, :3] > 0).all() and (env.strengths[:, 3:] == 0).all()
    # spins are drawn over the preset's wider range
    spins = np.concatenate([(env.reset(), env.target_vel[:, 2].copy())[1] for _ in range(50)])
    assert np.abs(spins).max() > math.radians(10.5)
    assert np.abs(spins).max() <= preset.train_spin_half_range + 1e-9


def test_v3_lab_is_v3_with_every_imperfection_randomised():
    v3, lab = get_preset("v3").as_dict(), get_preset("v3-lab").as_dict()
    changed = {k for k in lab if lab[k] != v3[k]}
    lab_fields = {k for k in lab if k.startswith("randomise_")}
    assert changed == {"name"} | (
        lab_fields - {f"randomise_{k}" for k in ("sensor_noise", "action_delay", "target_mass")}
    )
    assert all(lab[k] == 2.0 for k in lab_fields), "each between none and twice the lab's"
    assert lab["tracking_gain"] == 0.0, "the original controller"
    preset = get_preset("v3-lab").with_changes(num_envs=4)
    worker = RolloutWorker(preset, 0, 1, seed=0)
    worker.collect(1, env_steps=4, start=0)
    assert (worker.env.strengths > 0).all(), "every env draws every strength"


def test_v3_slow_is_v3_with_a_share_of_slow_spins():
    v3, slow = get_preset("v3").as_dict(), get_preset("v3-slow").as_dict()
    assert {k for k in slow if slow[k] != v3[k]} == {"name", "train_slow_spin_share", "train_slow_spin_half_range"}
    preset = get_preset("v3-slow").with_changes(num_envs=400)
    worker = RolloutWorker(preset, 0, 1, seed=0)
    worker.collect(1, env_steps=0, start=0)
    spins = np.abs(np.concatenate([(worker.env.reset(), worker.env.target_vel[:, 2].copy())[1] for _ in range(10)]))
    slow_range = preset.train_slow_spin_half_range
    # Uniform over +/-15 deg/s puts 20 % within +/-3 deg/s; the share adds 30 % of all draws there.
    within = (spins <= slow_range).mean()
    expected = (
        preset.train_slow_spin_share + (1 - preset.train_slow_spin_share) * slow_range / preset.train_spin_half_range
    )
    assert abs(within - expected) < 0.03, (within, expected)
    assert spins.max() > math.radians(14.0), "the wide draw remains"


def test_the_tune_presets_change_only_the_start_from_a_trained_actor():
    """``v3-tune`` and ``v3-lab-tune`` are ``v3-slow`` and ``v3-lab`` (with the slow spins) plus a
    critic warm-up, a slower actor and the penalties on from the first step."""
    tune_fields = {
        "name",
        "critic_warmup_updates",
        "actor_lr",
        "anchor_alpha",
        "penalty_start_steps",
        "penalty_ramp_steps",
    }
    for tuned, base, extra in (
        ("v3-tune", "v3-slow", set()),
        ("v3-lab-tune", "v3-lab", {"train_slow_spin_share", "train_slow_spin_half_range"}),
    ):
        a, b = get_preset(tuned).as_dict(), get_preset(base).as_dict()
        assert {k for k in a if a[k] != b[k]} == tune_fields | extra, tuned
        preset = get_preset(tuned)
        assert preset.critic_warmup_updates > 0 and preset.actor_lr < b["actor_lr"]
        assert preset.collision_penalty_at(0) == preset.collision_penalty and preset.despin_penalty_at(0) > 0
