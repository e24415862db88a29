"""The analytic model's batched thruster allocation (sim.thruster_allocation) against the twin's
(sim.twin.lab.thrusters): least fuel and exact within reach, pulses of none or at least one
impulse bit, and along a scripted trajectory the twin's per-period impulses to the stated bits."""

from __future__ import annotations

import numpy as np
from support.trajectories import IC, scripted_action

from sim import params as P
from sim.thruster_allocation import LEVER_ARM, least_fuel_duties, quantised_on_times, thruster_wrench
from sim.twin import TwinWorld
from sim.twin.lab.thrusters import Allocator

BIT = P.MINIMUM_IMPULSE_BIT
PERIOD = P.THRUSTER_MODULATION_PERIOD
IN_BITS = np.array([1.0, 1.0, 1.0 / LEVER_ARM]) * PERIOD / BIT
"""Wrench (N, N, N m) -> impulse over one period in impulse bits (the torque's over the lever arm)."""


def test_least_fuel_duties_are_exact_and_as_frugal_as_the_twins():
    rng = np.random.default_rng(0)
    w = rng.uniform(-1, 1, (300, 3)) * np.array([0.2, 0.2, 0.03])
    w[:100] *= 0.02  # small requests too
    duties = least_fuel_duties(w)
    twin = Allocator()
    assert duties.min() >= 0.0 and duties.max() <= 1.0 and ((duties > 0).sum(axis=1) <= 4).all()
    assert np.abs(duties @ twin.wrench_per_duty.T - w).max() < 1e-12
    twin_fuel = np.array([twin.duties(x).sum() for x in w])
    assert np.allclose(duties.sum(axis=1), twin_fuel, rtol=1e-4, atol=1e-6)  # the twin's fuel row biases ~1e-6


def test_a_request_beyond_reach_is_scaled_into_it_keeping_its_direction():
    w = np.array([[0.45, 0.3, 0.05], [0.0, 0.0, 0.2]])
    duties = least_fuel_duties(w)
    assert np.allclose(duties.max(axis=1), 1.0)
    achieved = thruster_wrench(duties * PERIOD)
    scale = achieved[0] / w[0]
    assert np.allclose(scale, scale[0]) and scale[0] < 1.0
    assert np.allclose(achieved[1, :2], 0.0) and 0.0 < achieved[1, 2] < w[1, 2]


def _twin_periods(steps: int):
    """The twin's desired and achieved body wrenches (2 steps, 3) of every modulation period of a
    scripted flight under ``thrusters``."""
    world = TwinWorld(realism="thrusters", seed=0)
    world.reset(initial_conditions=IC)
    desired, achieved = [], []
    for k in range(steps):
        world.act(scripted_action(k))
        for second in (False, True):
            if second:
                world.advance(PERIOD + P.CONTROL_DT / 200)  # the second period is planned at its first sub-step
            desired.append(world.lab.desired_wrench.copy())
            achieved.append(thruster_wrench(world.lab.on_times[None])[0])
        world.advance(PERIOD - P.CONTROL_DT / 200)
    return np.array(desired), np.array(achieved)


def test_quantised_pulses_follow_the_twins_along_a_scripted_flight():
    """25 steps (50 periods) of the twin under ``thrusters``; each period's request allocated here:
    every pulse is none or between one impulse bit and the whole period; the period's impulse is
    within one bit of the request on every axis and within 1.05 bits of the twin's, 0.4 bit RMS
    (measured over 100 periods: 1.0, 0.87, 1.0 bits at most, 0.27, 0.25, 0.31 RMS on x, y, torque)."""
    desired, twin = _twin_periods(25)
    on = quantised_on_times(desired, np.full(len(desired), BIT))
    assert ((on == 0) | ((on >= BIT / P.THRUSTER_FORCE - 1e-15) & (on <= PERIOD))).all()
    assert ((on > 0) & (on < BIT / P.THRUSTER_FORCE)).sum() == 0
    achieved = thruster_wrench(on)
    assert (np.abs(achieved - desired) * IN_BITS).max() <= 1.0 + 1e-6
    error = np.abs(achieved - twin) * IN_BITS
    assert error.max() <= 1.05 and (np.sqrt((error**2).mean(axis=0)) < 0.4).all()
    assert np.abs(desired * IN_BITS).max() > 2.0  # the flight asks for several bits, not only zero
