"""The randomised thrusters, plume and centre-of-mass offsets of CaptureEnv (sim.thrust_effects)
against their twin counterparts on scripted flights, each at the lab's strength (``fixed``
factor 1), with the tolerance stated in each test; every one off is bit-identical."""

from __future__ import annotations

import numpy as np
import pytest
from support.trajectories import IC, table_start

from sim import params as P
from sim.env import CaptureEnv
from sim.jets import LAYOUT
from sim.momentum import linear_momentum
from sim.randomisation import Randomisation
from sim.realism import LAB_COM_OFFSET, REALISM
from sim.twin import TwinWorld

BIT = P.MINIMUM_IMPULSE_BIT
CHASER_AT = (1.0, 1.2)
PLUME_START = table_start(CHASER_AT, tuple(np.array(CHASER_AT) + LAYOUT.positions[0] + (0.6, 0.0)))
"""The target 0.45 m beyond the +x-exhausting jet at the chaser's (+0.15, +0.15) corner, facing it."""


def _env(randomisation: Randomisation, ic) -> CaptureEnv:
    env = CaptureEnv(1, seed=0, randomisation=randomisation)
    env.reset(initial_conditions=ic)
    return env


def _twin(realism, ic) -> TwinWorld:
    world = TwinWorld(realism=realism, seed=0)
    world.reset(initial_conditions=ic)
    return world


@pytest.mark.parametrize(
    "off",
    [
        Randomisation(thruster_quantisation=0.0, plume=0.0, com_offset=0.0),
        Randomisation(thruster_quantisation=0.0, plume=0.0, com_offset=0.0, fixed=True),
    ],
)
def test_thrusters_plume_and_offsets_off_are_bit_identical(off):
    rng = np.random.default_rng(0)
    base, other = (CaptureEnv(8, seed=4, auto_reset=True, randomisation=r) for r in (Randomisation(), off))
    assert np.array_equal(base.reset(), other.reset())
    for _ in range(40):
        a = rng.uniform(-1, 1, (8, 6)) * P.ACTION_BOUNDS
        for x, y in zip(base.step(a)[:4], other.step(a)[:4], strict=True):
            assert np.array_equal(x, y)
    for name in ("q", "qd", "target_pose", "target_vel"):
        assert np.array_equal(getattr(base, name), getattr(other, name))


@pytest.mark.parametrize("bits", [0.4, 1.2, 3.0])
def test_quantised_thrusters_give_whole_impulse_bits_as_in_the_twin(bits):
    """A pure x request of ``bits`` impulse bits per 0.1 s period from rest: the step's linear
    impulse on the chaser is a whole number of bits, 0, 2 and 6 (the ideal model's 0.8, 2.4 and 6),
    the twin's to 1e-5 bit (its sub-steps)."""
    a = np.zeros(6)
    a[0] = bits * BIT / P.THRUSTER_MODULATION_PERIOD / P.CHASER_ARM_MASS
    start = table_start(CHASER_AT, (2.5, 2.0))
    env = _env(Randomisation(thruster_quantisation=1, fixed=True), start)
    before = linear_momentum(env.q, env.qd, env.target_vel)["chaser"][0].copy()
    env.step(a[None])
    impulse = (linear_momentum(env.q, env.qd, env.target_vel)["chaser"][0] - before) / BIT
    world = _twin("thrusters", start)
    world.step(a)
    twin = world.lab.linear_impulse["thrusters"] / BIT
    expected = {0.4: 0.0, 1.2: 2.0, 3.0: 6.0}[bits]
    assert impulse[0] == pytest.approx(expected, abs=1e-9)
    assert twin[0] == pytest.approx(expected, abs=1e-5)
    ideal = _env(Randomisation(), start)
    ideal.step(a[None])
    assert abs(linear_momentum(ideal.q, ideal.qd, ideal.target_vel)["chaser"][0, 0] / BIT - 2 * bits) < 1e-9


@pytest.mark.parametrize("thrusters", [False, True])
def test_the_plume_pushes_a_free_target_along_the_jet_as_in_the_twin(thrusters):
    """The base pushed away from the target at the full action bound for 4 s: its jets push the
    target along +x (2.6 cm/s by then) and turns it (0.36 deg/s); its velocity matches the twin's to
    1e-3 of the speed (measured 4e-7 with continuous jets, 1.2e-4 quantised), its spin to 1 % and
    5 % (0.2 %, 2.2 %) and its displacement to 1e-3 and 3 % of it (2.6e-4, 1.0 %: the twin's pulses
    come at the start of each period)."""
    a = np.zeros(6)
    a[0] = -P.ACTION_BOUNDS[0]
    r = Randomisation(plume=1, thruster_quantisation=1 if thrusters else 0, fixed=True)
    env = _env(r, PLUME_START)
    condition = REALISM["plume"].with_changes(discrete_thrusters=thrusters)
    world = _twin(condition, PLUME_START)
    for _ in range(20):
        env.step(a[None])
        world.step(a)
    _, _, pose, vel = world.generalised_state()
    moved = env.target_pose[0] - PLUME_START.target_pose[0]
    speed = float(np.hypot(*vel[:2]))
    assert speed > 0.02 and vel[0] > 0.99 * speed  # pushed along the jet
    assert np.abs(env.target_vel[0, :2] - vel[:2]).max() < 1e-3 * speed
    assert abs(env.target_vel[0, 2] - vel[2]) < (5e-2 if thrusters else 1e-2) * abs(vel[2])
    assert np.abs(moved - (pose - PLUME_START.target_pose[0])).max() < (3e-2 if thrusters else 1e-3) * moved[0]
    plain = _env(Randomisation(), PLUME_START)
    for _ in range(20):
        plain.step(a[None])
    assert np.array_equal(plain.target_pose[0], PLUME_START.target_pose[0])  # prescribed: it never moves


def test_the_targets_centre_circles_its_offset_centre_of_mass_as_in_the_twin():
    """A spinning target, the chaser flying the scripted start: over 10 s the target's geometric
    centre (the docking port's frame) circles its centre of mass, 5 mm off, as in the twin to
    1e-9 m; the chaser's state stays the ideal model's (its offset acts through the thrusters)."""
    r = Randomisation(com_offset=1, fixed=True)
    env, ideal = _env(r, IC), _env(Randomisation(), IC)
    world = _twin("com_offset", IC)
    offset = np.array(LAB_COM_OFFSET["target_com_offset"])
    assert np.array_equal(env.com_offsets[0, 1], offset)
    spin = IC.target_spin[0]
    assert abs(spin) > 0.05
    for _ in range(50):
        env.step(np.zeros((1, 6)))
        ideal.step(np.zeros((1, 6)))
        world.step(np.zeros(6))
    pose = world.generalised_state()[2]
    assert np.abs(env.target_pose[0] - pose).max() < 1e-9
    shift = np.hypot(*(env.target_pose[0, :2] - ideal.target_pose[0, :2]))
    assert 1e-3 < shift <= 2 * np.hypot(*offset) + 1e-12
    assert np.array_equal(env.q, ideal.q)


def test_offsets_are_drawn_per_env_and_platform_and_bad_values_refused():
    env = CaptureEnv(200, seed=1, randomisation=Randomisation(com_offset=2, plume=2, thruster_quantisation=2))
    env.reset()
    size = np.hypot(*np.moveaxis(env.com_offsets, -1, 0))  # (N, 2)
    f = env.strengths[:, -1]
    assert np.allclose(size, f[:, None] * 0.005)
    angles = np.arctan2(env.com_offsets[..., 1], env.com_offsets[..., 0])
    assert len(np.unique(angles)) == 400
    for field, bad in (("plume", 2.5), ("thruster_quantisation", -1.0), ("com_offset", float("nan"))):
        with pytest.raises(ValueError, match=f"randomisation {field}"):
            Randomisation(**{field: bad})
    with pytest.raises(ValueError, match="substeps"):
        CaptureEnv(1, substeps=3, randomisation=Randomisation(plume=1))
