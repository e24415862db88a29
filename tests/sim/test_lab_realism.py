"""The lab's imperfections in the pymunk twin (sim.realism, sim.twin.lab.thrusters, sim.twin.lab.plume, sim.twin.lab.physics):
each does what it claims physically, the ideal twin is today's twin (bit for bit on one machine), and bad settings are
refused before anything reaches the physics. Real pymunk and SciPy throughout."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from policies import cli
from policies.evaluation.evaluate import evaluate
from sim import params as P
from sim.controller import control_effort
from sim.initial_conditions import InitialConditions
from sim.realism import REALISM, Realism, get_realism
from sim.task import observe
from sim.twin import TwinConfig, TwinWorld
from sim.twin.lab.plume import RAYS, jet_rays
from sim.twin.lab.thrusters import LAYOUT, Allocator, thrust_profile
from sim.twin.scene import CHASER_BODY_NAMES, centre_of_gravity

REFERENCE = Path(__file__).parent / "data" / "twin_ideal_reference.npz"
"""Trajectories of the twin recorded before the lab imperfections existed (3 seeds x 50 random steps)."""
IDEAL = REALISM["ideal"]
SUBSTEP = TwinConfig().substep
CHASER_AT = (1.0, 1.2)
"""Where the plume and thruster tests put the chaser base [m] (at rest, q_c = 0, arm straight up)."""


def start(target_xy=(2.3, 1.2), target_angle=0.0, spin=0.0) -> InitialConditions:
    return InitialConditions.from_fields(
        x_c=CHASER_AT[0], y_c=CHASER_AT[1], q_c=0.0, q1=0.0, q2=0.0, q3=0.0,
        x_t=target_xy[0], y_t=target_xy[1], q_t=target_angle, qd_t=spin,
    )  # fmt: skip


def custom(**changes) -> Realism:
    return IDEAL.with_changes(name="custom", **changes)


def bodies_of(world, names):
    return [world.scene.bodies[n] for n in names]


def linear_momentum(world, names=None) -> np.ndarray:
    return sum(b.mass * np.array(b.velocity) for b in bodies_of(world, names or world.scene.bodies))


def angular_momentum_about(world, point, names=None) -> float:
    """sum I w + m (p_com - point) x v_com over ``names`` [N m s]."""
    total = 0.0
    for b in bodies_of(world, names or world.scene.bodies):
        r = np.array(centre_of_gravity(b)) - point
        v = np.array(b.velocity)
        total += b.moment * b.angular_velocity + b.mass * (r[0] * v[1] - r[1] * v[0])
    return total


def kinetic_energy(world) -> float:
    return world.telemetry()["kinetic_energy"]


# ---------------------------------------------------------------------------------------------- ideal
def record(world: TwinWorld, seed: int):
    obs = world.reset()
    rng = np.random.default_rng(100 + seed)
    rows, observations, rewards = [], [obs], []
    for _ in range(50):
        obs, reward, *_ = world.step(rng.uniform(-1, 1, 6) * P.ACTION_BOUNDS)
        snapshot = world.state()["bodies"].values()
        rows.append([[*b["position"], b["angle"], *b["velocity"], b["angular_velocity"]] for b in snapshot])
        observations.append(obs)
        rewards.append(reward)
    return np.array(rows), np.array(observations), np.array(rewards)


NOISE = ("position_noise", "attitude_noise", "joint_noise", "velocity_noise", "attitude_rate_noise", "joint_rate_noise")
ALL_OFF = REALISM["spot-lab"].with_changes(
    name="all off, levels moved",
    **dict.fromkeys(NOISE, 0.0),
    action_delay_steps=0,
    discrete_thrusters=False,
    plume_efficiency=0.0,
    table_slope=0.0,
    bearing_drag_rate=0.0,
    joint_coulomb_friction=(0.0, 0.0, 0.0),
    joint_viscous_friction=(0.0, 0.0, 0.0),
    chaser_com_offset=(0.0, 0.0),
    target_com_offset=(0.0, 0.0),
    thruster_force=0.3,
    modulation_period=0.05,
    plume_half_angle=0.3,
    table_slope_direction=1.0,
)
"""Every imperfection off, the levels that only matter when one is on moved away from their defaults."""


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_the_ideal_twin_reproduces_todays_trajectories(seed):
    assert not ALL_OFF.twin_physics and not ALL_OFF.noisy
    plain = record(TwinWorld(seed=seed), seed)
    reference = np.load(REFERENCE)
    for got, key in zip(plain, ("bodies", "obs", "reward"), strict=True):
        # recorded on another CPU: its libm and SIMD paths may round the last bits differently
        np.testing.assert_allclose(got, reference[f"seed{seed}_{key}"], rtol=1e-9, atol=1e-12)
    for realism in ("ideal", ALL_OFF):
        for got, want in zip(record(TwinWorld(seed=seed, realism=realism), seed), plain, strict=True):
            np.testing.assert_array_equal(got, want)  # on one machine: bit for bit


# ---------------------------------------------------------------------------------------------- thrusters
def thruster_effort(k: int, angle: float = 0.0) -> np.ndarray:
    """The effort u (6,) whose base wrench is thruster k held open (world frame, nominal torque)."""
    fx, fy, torque = Allocator().wrench_per_duty[:, k]
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * fx - s * fy, s * fx + c * fy, torque, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("k", [0, 3, 5])
def test_a_thruster_firing_alone_gives_its_force_and_its_torque_about_the_centre_of_mass(k):
    offset = (0.01, -0.02)
    world = TwinWorld(realism=custom(discrete_thrusters=True, chaser_com_offset=offset))
    world.reset(start())
    chaser = list(CHASER_BODY_NAMES)
    base = world.scene.bodies["chaser"]
    com0 = np.array(centre_of_gravity(base))
    assert np.allclose(com0, np.array(CHASER_AT) + offset)  # q_c = 0: body frame = world frame
    p0, l0 = linear_momentum(world, chaser), angular_momentum_about(world, com0, chaser)
    world.hold_effort(thruster_effort(k))
    period = P.THRUSTER_MODULATION_PERIOD
    world.advance(period)
    lab = world.lab_readout()
    expected_on = np.zeros(8)
    expected_on[k] = period
    np.testing.assert_allclose(lab["on_times"], expected_on, atol=1e-6)  # the fuel row's bias: ~1e-6 relative
    force = P.THRUSTER_FORCE * LAYOUT.directions[k]
    r = LAYOUT.positions[k] - offset
    torque = r[0] * force[1] - r[1] * force[0]  # about the true centre of mass, not the geometric centre
    assert abs(torque - Allocator().wrench_per_duty[2, k]) > 1e-3 * P.THRUSTER_FORCE  # the offset matters here
    # the base turns by under 1 mrad in the period, so the force turns with it by as little
    np.testing.assert_allclose(
        linear_momentum(world, chaser) - p0, force * period, atol=1e-3 * np.abs(force).max() * period
    )
    assert angular_momentum_about(world, com0, chaser) - l0 == pytest.approx(torque * period, rel=2e-3)
    assert lab["thruster_impulse"] == pytest.approx(P.THRUSTER_FORCE * period, rel=1e-5)


def reachable_wrenches(rng, n):
    """Wrenches the thrusters can make: sparse random duties through the layout."""
    a = Allocator()
    d = rng.uniform(0, 1, (n, 8)) * (rng.uniform(0, 1, (n, 8)) < 0.4) * rng.choice([1.0, 0.05, 0.01], (n, 8))
    return d @ a.wrench_per_duty.T


def controller_wrenches(rng, n):
    """Body-frame wrenches within the controller's effort limits, at random base attitudes."""
    f = rng.uniform(-1, 1, (n, 3)) * P.EFFORT_LIMITS[:3]
    angle = rng.uniform(-math.pi, math.pi, n)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * f[:, 0] + s * f[:, 1], -s * f[:, 0] + c * f[:, 1], f[:, 2]], axis=1)


def test_the_allocation_reproduces_wrenches_within_one_impulse_bit_and_never_commands_a_negative_on_time():
    a = Allocator()
    rng = np.random.default_rng(0)
    small = rng.uniform(-1, 1, (300, 3)) * np.array([0.02, 0.02, 0.003])  # a few impulse bits per period
    box = controller_wrenches(rng, 1500)
    reach = np.array([np.abs(a.wrench(a.duties(w) * a.period) - w).max() < 1e-5 for w in box])
    assert reach.sum() > 50  # (the box's corners are beyond the thrusters' reach: docs/realism.md)
    for w in np.concatenate([reachable_wrenches(rng, 1500), small, box[reach]]):
        t = a.on_times(w)
        assert (t >= 0).all() and (t <= a.period + 1e-12).all()
        assert ((t == 0) | (t >= a.minimum_on_time - 1e-12)).all()
        assert a.normalised_error(t, w).max() <= 1.0 + 1e-9, (w, t)
    for w in box[~reach]:  # beyond reach: bounded, and BVLS's best fit in the scaled least-squares sense
        t = a.on_times(w)
        assert (t >= 0).all() and (t <= a.period + 1e-12).all()
        rhs = np.append(w * a.row_scale, 0.0)
        best = lsq_linear(a.matrix, rhs, bounds=(0.0, 1.0), method="bvls").x
        cost = (np.sum((a.matrix @ x - rhs) ** 2) for x in (a.duties(w), best))
        assert next(cost) <= next(cost) + 1e-12
    # the least-fuel choice: a pure force fires only the two thrusters along it, equally
    t = a.on_times([0.2, 0.0, 0.0])
    assert set(np.flatnonzero(t)) == {2, 4} and t[2] == pytest.approx(t[4]) == pytest.approx(0.4 * a.period, rel=1e-5)
    # below one impulse bit a request rounds to nothing or to minimum pulses
    np.testing.assert_array_equal(a.on_times([0.3 * P.MINIMUM_IMPULSE_BIT / a.period, 0.0, 0.0]), np.zeros(8))


def test_the_supply_pressure_drops_with_the_number_of_open_thrusters():
    kappa = 0.1
    on = np.array([0.1, 0.05, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    profile = thrust_profile(on, SUBSTEP, 100, P.THRUSTER_FORCE, kappa)
    for s, n in ((0, 3), (30, 2), (70, 1), (99, 1)):
        expected = P.THRUSTER_FORCE * (1 + kappa) / (1 + kappa * n)
        np.testing.assert_allclose(profile[s][profile[s] > 0], expected)
    # in the twin: a pure force along -x opens two thrusters all period, each at (1 + k) / (1 + 2 k) of full thrust
    world = TwinWorld(realism=custom(discrete_thrusters=True, pressure_drop=kappa))
    world.reset(start())
    p0 = linear_momentum(world, CHASER_BODY_NAMES)
    world.hold_effort([-2 * P.THRUSTER_FORCE, 0, 0, 0, 0, 0])
    world.advance(P.THRUSTER_MODULATION_PERIOD)
    dp = linear_momentum(world, CHASER_BODY_NAMES) - p0
    want = -2 * P.THRUSTER_FORCE * (1 + kappa) / (1 + 2 * kappa) * P.THRUSTER_MODULATION_PERIOD
    assert dp[0] == pytest.approx(want, rel=1e-5) and abs(dp[1]) < 1e-5 * abs(want)


def test_the_discrete_thrusters_make_the_desired_base_motion_in_a_guided_step():
    """Over one guidance step the base's velocity change under the thrusters matches the ideal twin's
    within the impulse bits (the allocation tracks the controller), and the jets are reported open."""
    action = np.array([0.02, -0.015, 0.03, 0.0, 0.0, 0.0])
    worlds = {name: TwinWorld(realism=name) for name in ("ideal", "thrusters")}
    dv = {}
    for name, world in worlds.items():
        world.reset(start())
        v0 = linear_momentum(world, CHASER_BODY_NAMES)
        world.act(action)
        if name == "thrusters":
            readout = world.lab_readout()
            assert any(readout["thrusters_open"])
            # the drawing's cheap view says the same as the readout
            assert world.jets() == {
                "thrusters_open": tuple(readout["thrusters_open"]),
                "plume_efficiency": readout["realism"]["plume_efficiency"],
                "plume_half_angle": readout["realism"]["plume_half_angle"],
            }
        world.advance(P.CONTROL_DT)
        dv[name] = linear_momentum(world, CHASER_BODY_NAMES) - v0
    # at most one impulse bit per body axis per period, in any world direction
    bits = math.sqrt(2) * P.MINIMUM_IMPULSE_BIT * (P.CONTROL_DT / P.THRUSTER_MODULATION_PERIOD)
    assert np.abs(dv["thrusters"] - dv["ideal"]).max() < bits
    assert np.abs(dv["ideal"]).min() > 5 * bits


# ---------------------------------------------------------------------------------------------- plume
def plume_world(target_offset):
    """Thruster 0 (force -x, jet +x from the (+0.15, +0.15) corner) held open; the target's centre at
    ``target_offset`` (2,) [m] from the nozzle, unturned and at rest."""
    world = TwinWorld(realism=custom(plume_efficiency=0.5))
    nozzle = np.array(CHASER_AT) + LAYOUT.positions[0]
    world.reset(start(tuple(nozzle + target_offset)))
    world.hold_effort(thruster_effort(0))
    return world


def test_a_plume_pushes_the_target_only_inside_its_cone():
    eta, theta, duration = 0.5, P.PLUME_HALF_ANGLE, 0.2
    # on the axis, 0.45 m from the near face: every ray meets that face and the face is taller than the cone
    world = plume_world((0.6, 0.0))
    world.advance(duration)
    target = ["target"]
    dp = linear_momentum(world, target)
    offsets = jet_rays(np.array([[1.0, 0.0]]), theta)[0]
    face = 0.45 / offsets[:, 0]  # distance of each ray to the near face
    assert (P.PLATFORM_HEIGHT / (2 * face * math.tan(theta)) >= 1).all()
    want = eta * P.THRUSTER_FORCE * offsets[:, 0].sum() / RAYS * duration
    assert dp[0] == pytest.approx(want, rel=5e-3) and abs(dp[1]) < 1e-2 * want
    # symmetric about the axis: no torque but for the chaser turning slightly under the thruster's own torque
    turn = world.scene.bodies["target"].angular_velocity * P.TARGET_INERTIA
    assert abs(turn) < 0.02 * dp[0] * P.PLATFORM_HALF_SIDE
    lab = world.lab_readout()
    np.testing.assert_allclose(lab["linear_impulse"]["plume"], dp, rtol=1e-6, atol=1e-12)
    # outside the cone (the square's nearest corner 0.2 m off the axis where the cone is 0.16 m wide): nothing
    world = plume_world((0.6, 0.35))
    world.advance(duration)
    np.testing.assert_array_equal(linear_momentum(world, target), np.zeros(2))
    # partly inside: some rays, a push smaller than on the axis, and a turn
    world = plume_world((0.6, 0.25))
    world.advance(duration)
    partial = linear_momentum(world, target)
    assert 0 < partial[0] < 0.9 * want
    assert abs(world.scene.bodies["target"].angular_velocity) > 1e-4
    # farther away the push falls (the cone outgrows the target)
    world = plume_world((2.0, 0.0))
    world.advance(duration)
    assert 0 < linear_momentum(world, target)[0] < 0.5 * want


def test_plume_avoidance_makes_the_wrench_from_the_other_jets_and_else_trades_it_against_the_push():
    plain, avoiding = Allocator(), Allocator(avoidance=2.0)
    wrench = np.array([-0.1, 0.0, 0.0])  # a pure -x force: thrusters 0 and 6 at 0.2 each
    duties = plain.duties(wrench)
    np.testing.assert_allclose(duties, [0.2, 0, 0, 0, 0, 0, 0.2, 0], atol=1e-6)
    np.testing.assert_array_equal(avoiding.duties(wrench), duties)  # nothing to avoid: the plain allocation
    one = np.zeros(len(LAYOUT.names), dtype=bool)
    one[0] = True
    d = avoiding.duties(wrench, one)
    assert d[0] < 1e-5, "thruster 6 at twice the duty, its torque taken out by side jets (the fuel row: ~4e-7)"
    np.testing.assert_allclose(plain.wrench_per_duty @ d, wrench, atol=1e-6)
    assert d.sum() > duties.sum() + 0.1, "at more fuel"
    both = one.copy()
    both[6] = True
    d = avoiding.duties(wrench, both)  # no other jet pushes -x: the force shrinks to 2 / (2 + lambda^2)
    np.testing.assert_allclose(plain.wrench_per_duty @ d, wrench * 2 / (2 + 2.0**2), atol=1e-6)
    np.testing.assert_array_equal(Allocator(avoidance=0.0).duties(wrench, both), duties)  # off: no effect


def test_plume_avoidance_spares_the_target_in_the_twin_and_changes_nothing_out_of_the_cones():
    def pushed(target_offset, avoidance):
        world = TwinWorld(realism=custom(plume_efficiency=0.5, discrete_thrusters=True, plume_avoidance=avoidance))
        nozzle = np.array(CHASER_AT) + LAYOUT.positions[0]
        world.reset(start(tuple(nozzle + target_offset)))
        world.hold_effort(thruster_effort(0))
        world.advance(0.2)
        return linear_momentum(world, ["target"]), linear_momentum(world, list(CHASER_BODY_NAMES))

    (target_plain, chaser_plain), (target_avoiding, chaser_avoiding) = pushed((0.6, 0.0), 0.0), pushed((0.6, 0.0), 3.0)
    assert target_plain[0] > 0 and 0 <= target_avoiding[0] < 0.25 * target_plain[0]
    assert chaser_plain[0] < chaser_avoiding[0] < 0.0, "the base still pushed the way asked, less hard"
    for a, b in zip(pushed((0.6, 0.6), 0.0), pushed((0.6, 0.6), 3.0), strict=True):
        np.testing.assert_array_equal(a, b)  # no jet's cone can meet the target: the same allocation


# ---------------------------------------------------------------------------------------------- table and mechanics
def test_the_slope_accelerates_a_free_platform_at_the_stated_rate():
    a, direction, duration = 2e-3, math.radians(30.0), 2.0
    world = TwinWorld(realism=custom(table_slope=a, table_slope_direction=direction))
    world.reset(start(spin=0.05))
    target = world.scene.bodies["target"]
    x0, v0 = np.array(target.position), np.array(target.velocity)
    p0, mass = linear_momentum(world), sum(b.mass for b in world.scene.bodies.values())
    world.hold_effort(np.zeros(6))
    world.advance(duration)
    accel = a * np.array([math.cos(direction), math.sin(direction)])
    np.testing.assert_allclose(np.array(target.velocity) - v0, accel * duration, rtol=1e-9)
    np.testing.assert_allclose(np.array(target.position) - x0, 0.5 * accel * duration**2, rtol=1e-3)
    np.testing.assert_allclose(linear_momentum(world) - p0, mass * accel * duration, rtol=1e-9)


def moving_world(realism: Realism) -> TwinWorld:
    world = TwinWorld(realism=realism)
    world.reset(start(spin=0.1))
    world.apply_impulse("chaser", (0.3, -0.2))
    world.apply_impulse("target", (-0.2, 0.1), (2.3, 1.3))
    world.hold_effort(np.zeros(6))
    return world


def test_bearing_drag_dissipates_energy_at_the_stated_rate():
    k, duration = 0.05, 10.0
    world, ideal = moving_world(custom(bearing_drag_rate=k)), moving_world(IDEAL)
    e0, p0 = kinetic_energy(world), linear_momentum(world)
    l0 = world.telemetry()["angular_momentum"]["total"]
    world.advance(duration)
    ideal.advance(duration)
    decay = math.exp(-k * duration)
    np.testing.assert_allclose(linear_momentum(world), p0 * decay, rtol=1e-9)
    assert world.telemetry()["angular_momentum"]["total"] == pytest.approx(l0 * decay, rel=1e-4)
    ideal_loss = kinetic_energy(ideal) / e0  # the integrator's own slight dissipation
    assert kinetic_energy(world) / e0 == pytest.approx(decay**2 * ideal_loss, rel=1e-3)


def test_joint_friction_dissipates_energy_at_the_stated_rates():
    coulomb, viscous = (0.004, 0.003, 0.0001), (0.01, 0.008, 0.0002)
    realism = custom(joint_coulomb_friction=coulomb, joint_viscous_friction=viscous)
    world = TwinWorld(realism=realism)
    ic = start()
    ic.qd[0, 3:] = (0.3, -0.4, 0.5)
    world.reset(ic)
    world.hold_effort(np.zeros(6))
    e0, dissipated = kinetic_energy(world), 0.0
    p0, l0 = linear_momentum(world), world.telemetry()["angular_momentum"]["total"]
    for _ in range(100):  # 0.1 s, while every joint still slides
        before = world.generalised_state()[1][3:]
        world.advance(SUBSTEP)
        rates = 0.5 * (before + world.generalised_state()[1][3:])
        assert (np.sign(rates) == np.sign(before)).all()
        dissipated += (np.array(coulomb) * np.abs(rates) + np.array(viscous) * rates**2).sum() * SUBSTEP
    assert e0 - kinetic_energy(world) == pytest.approx(dissipated, rel=0.02)
    # internal: momentum is untouched
    np.testing.assert_allclose(linear_momentum(world), p0, atol=1e-12)
    assert world.telemetry()["angular_momentum"]["total"] == pytest.approx(l0, abs=1e-6)
    # Coulomb friction alone brings the joints to rest and holds them there, without chatter
    world = TwinWorld(realism=custom(joint_coulomb_friction=(0.02, 0.02, 0.001)))
    world.reset(ic)
    world.hold_effort(np.zeros(6))
    world.advance(3.0)
    assert np.abs(world.generalised_state()[1][3:]).max() < 1e-6


def test_momentum_is_accounted_for_by_the_external_impulses():
    """Thrusters (with pressure drop and offsets), plume and joint friction on: the system's momentum
    changes by exactly the thrusters' and the plume's impulses."""
    realism = REALISM["spot-lab"].with_changes(
        name="no slope, no drag, no noise", table_slope=0.0, bearing_drag_rate=0.0, **dict.fromkeys(NOISE, 0.0)
    )
    world = TwinWorld(realism=realism, seed=2)
    nozzle = np.array(CHASER_AT) + LAYOUT.positions[0]
    world.reset(start(tuple(nozzle + (0.6, 0.0)), spin=0.05))
    origin = np.zeros(2)
    p0, l0 = linear_momentum(world), angular_momentum_about(world, origin)
    for k in range(10):  # backing away from the target: the -x jets blow at it
        world.step(np.array([-0.02, 0.01 * (-1) ** k, 0.03, 0.05, -0.05, 0.05]))
    lab = world.lab_readout()
    assert not world.telemetry()["contacts"]
    pushed = sum(np.array(v) for v in lab["linear_impulse"].values())
    assert np.abs(lab["linear_impulse"]["plume"]).max() > 1e-4  # the plume did push
    np.testing.assert_allclose(linear_momentum(world) - p0, pushed, rtol=1e-9, atol=1e-12)
    turned = sum(lab["angular_impulse"].values())
    assert angular_momentum_about(world, origin) - l0 == pytest.approx(turned, abs=2e-6)


def test_centre_of_mass_offsets_move_the_mass_not_what_is_measured():
    offset_c, offset_t = REALISM["com_offset"].chaser_com_offset, REALISM["com_offset"].target_com_offset
    world, ideal = TwinWorld(realism="com_offset"), TwinWorld()
    spin = 0.3
    for w in (world, ideal):
        w.reset(start(spin=spin))
    for name, offset in (("chaser", offset_c), ("target", offset_t)):
        assert tuple(world.scene.bodies[name].center_of_gravity) == pytest.approx(offset)
    # the motion capture reads the geometric centres, where the initial conditions put them
    (q, _, pose, _), (q_ideal, _, pose_ideal, _) = world.generalised_state(), ideal.generalised_state()
    np.testing.assert_allclose(q, q_ideal, atol=1e-15)
    np.testing.assert_allclose(pose, pose_ideal, atol=1e-15)
    # the momentum is the stated one: the target spins about its centre of mass, its centre circles it
    np.testing.assert_allclose(linear_momentum(world), linear_momentum(ideal), atol=1e-15)
    world.hold_effort(np.zeros(6))
    world.advance(2.0)
    target = world.scene.bodies["target"]
    com = np.add((2.3, 1.2), offset_t)
    assert np.linalg.norm(np.array(centre_of_gravity(target)) - com) < 1e-9
    chord = 2 * math.hypot(*offset_t) * math.sin(spin * 2.0 / 2)
    assert np.linalg.norm(np.array(target.position) - (2.3, 1.2)) == pytest.approx(chord, rel=1e-3)


# ---------------------------------------------------------------------------------------------- sensing
def test_the_twin_measures_with_noise_and_applies_the_delay():
    world = TwinWorld(realism="sensor_noise", seed=3)
    world.reset(start())
    condition = REALISM["sensor_noise"]
    errors = []
    for _ in range(150):
        q_m, qd_m, pose_m, vel_m = world.measured_state()
        q, qd, pose, _ = world.generalised_state()
        np.testing.assert_array_equal(world.observation(), observe(q_m[None], qd_m[None], pose_m[None], vel_m[None])[0])
        action = np.zeros(6)
        effort = world.act(action)
        np.testing.assert_array_equal(effort, control_effort(q_m[None], qd_m[None], action[None])[0])
        errors.append(np.concatenate([q_m - q, qd_m - qd, pose_m - pose]))
        world.advance(P.CONTROL_DT)
    stds = condition.state_noise_std()
    ratio = np.array(errors).std(axis=0) / np.concatenate(stds[:3])
    assert np.all(np.abs(ratio - 1) < 0.25), ratio
    # the delay: each action acts one guidance step later, bit for bit
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (20, 6)) * P.ACTION_BOUNDS
    delayed, shifted = TwinWorld(realism="delay"), TwinWorld()
    delayed.reset(start()), shifted.reset(start())
    for k in range(20):
        a, _, _, _, info_a = delayed.step(actions[k])
        b, _, _, _, _ = shifted.step(actions[k - 1] if k else np.zeros(6))
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(info_a["desired_acceleration"], actions[k - 1] if k else np.zeros(6))


def test_target_mass_and_spin_draws_reach_the_twin():
    world = TwinWorld(realism="target_mass", seed=8)
    masses = set()
    for _ in range(4):
        world.reset()
        target = world.scene.bodies["target"]
        assert 0.8 * P.TARGET_MASS <= target.mass <= 1.2 * P.TARGET_MASS
        assert 0.8 * P.TARGET_INERTIA <= target.moment <= 1.2 * P.TARGET_INERTIA
        masses.add(target.mass)
    assert len(masses) == 4
    world = TwinWorld(realism="wide_spin", seed=9)
    spins = [abs(world.reset(seed=s)[12]) * P.OBSERVATION_HALF_RANGE[12] for s in range(40)]
    assert max(spins) > P.TARGET_SPIN_TRAINING_RANGE and max(spins) <= math.radians(15) + 1e-9


# ---------------------------------------------------------------------------------------------- live settings, bad input
def test_set_realism_switches_the_lab_physics_live_and_back():
    world = TwinWorld(seed=1)
    world.reset(start())
    space = world.scene.space
    constraints = len(space.constraints)
    world.set_realism("spot-lab")
    assert space.gravity.length == pytest.approx(REALISM["spot-lab"].table_slope)
    assert len(space.constraints) == constraints + 6
    opened = []
    for _ in range(5):
        world.act(np.array([0.02, 0.0, 0.05, 0.0, 0.0, 0.0]))
        while not world.guidance_due:
            world.advance(0.01)
            opened.append(world.lab_readout()["thrusters_open"])
    assert np.array(opened).any() and not np.array(opened).all()
    world.set_realism(IDEAL.with_changes(plume_efficiency=0.2))
    assert world.realism.name == "custom" and world.lab_readout()["realism"]["plume_efficiency"] == 0.2
    world.set_realism("ideal")
    assert len(space.constraints) == constraints and tuple(space.gravity) == (0.0, 0.0) and space.damping == 1.0
    assert np.isfinite(np.concatenate(world.generalised_state())).all()


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"plume_efficiency": -0.1}, "plume_efficiency"),
        ({"table_slope": float("nan")}, "table_slope"),
        ({"bearing_drag_rate": float("inf")}, "bearing_drag_rate"),
        ({"joint_coulomb_friction": (0.001, -0.001, 0.0)}, "joint_coulomb_friction"),
        ({"joint_viscous_friction": (0.001, 0.0)}, "joint_viscous_friction"),
        ({"chaser_com_offset": (0.0, float("nan"))}, "chaser_com_offset"),
        ({"target_com_offset": "near"}, "target_com_offset"),
        ({"discrete_thrusters": 1}, "discrete_thrusters"),
        ({"thruster_force": 0.0}, "thruster_force"),
        ({"modulation_period": 0.07}, "modulation_period"),
        ({"minimum_impulse_bit": 0.04}, "minimum_impulse_bit"),
        ({"pressure_drop": 2.0}, "pressure_drop"),
        ({"plume_half_angle": True}, "plume_half_angle"),
        ({"plume_avoidance": -1.0}, "plume_avoidance"),
        ({"plume_avoidance": 11.0}, "plume_avoidance"),
        ({"plume_avoidance": float("inf")}, "plume_avoidance"),
    ],
)
def test_a_bad_lab_level_is_a_clear_error_and_nothing_reaches_the_physics(changes, field):
    with pytest.raises(ValueError, match=field):
        custom(**changes)
    world = TwinWorld(seed=0)
    world.reset(start())
    before = world.state()
    with pytest.raises(ValueError, match=field):
        world.set_realism(custom(**changes))
    assert world.realism is IDEAL and world.state() == before
    world.step(np.zeros(6))
    assert np.isfinite(np.concatenate(world.generalised_state())).all()


def test_unknown_names_and_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="'spot_lab'.*spot-lab"):
        get_realism("spot_lab")
    world = TwinWorld()
    world.reset(start())
    with pytest.raises(ValueError, match="'spot_lab'"):
        world.set_realism("spot_lab")
    with pytest.raises(ValueError, match="'plume'.*plume_efficiency"):
        IDEAL.with_changes(plume=0.5)
    with pytest.raises(ValueError, match="modulation_period"):  # not a whole number of 4 ms sub-steps
        TwinWorld(config=TwinConfig(substep=0.004), realism=custom(modulation_period=0.2 / 35))
    with pytest.raises(ValueError, match="'spot-lab'.*twin.*discrete_thrusters.*pymunk"):
        evaluate("zero", 2, 0, "analytic", realism="spot-lab")
    with pytest.raises(ValueError, match="twin.*plume_avoidance.*pymunk"):  # the twin's allocation only
        evaluate("zero", 2, 0, "analytic", realism=custom(plume_avoidance=1.0))


def test_the_cli_names_a_bad_condition(capsys):
    parser = argparse.ArgumentParser(prog="capturelab")
    cli.register(parser.add_subparsers())
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["evaluate", "--realism", "bogus"])
    assert exit_.value.code == 2 and "'bogus'" in capsys.readouterr().err
    args = parser.parse_args(["evaluate", "--policy", "zero", "--episodes", "2", "--realism", "spot-lab"])
    assert args.func(args) == 2
    assert "'spot-lab'" in capsys.readouterr().err
    for bad in ("-1", "11", "nan", "some"):
        with pytest.raises(SystemExit) as exit_:
            parser.parse_args(["evaluate", "--sim", "pymunk", "--plume-avoidance", bad])
        assert (
            exit_.value.code == 2
            and f"plume avoidance must be a number in [0, 10], got '{bad}'" in capsys.readouterr().err
        )


@pytest.mark.slow
def test_evaluate_flies_a_condition_in_the_twin(capsys):
    summary = evaluate("zero", 2, 0, "pymunk", realism="spot-lab")
    assert (
        summary["realism"] == "spot-lab"
        and summary["episodes"] == 2
        and summary["approach_fuel_n_s"]["all"]["mean"] > 0
    )
    parser = argparse.ArgumentParser(prog="capturelab")
    cli.register(parser.add_subparsers())
    command = "evaluate --policy zero --episodes 1 --sim pymunk --realism plume --plume-avoidance 1.5 --json"
    args = parser.parse_args(command.split())
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["realism"], summary["plume_avoidance"]) == ("plume, plume avoidance 1.5", 1.5)
