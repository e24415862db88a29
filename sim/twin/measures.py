"""Measures of a twin world's episode: the thruster impulse it has spent, the verdict of a detumble and
the arm's touches of the target.

Shared by evaluation (:mod:`policies.evaluation.evaluate`) and the live playground: both judge a
:class:`sim.twin.TwinWorld` the same way.
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P
from sim.controller import thruster_impulse
from sim.momentum import SYSTEM_MASSES
from sim.twin.scene import CHASER_BODY_NAMES

ARM_LINKS = frozenset(CHASER_BODY_NAMES[1:])
"""The arm's three links (the pymunk bodies after the chaser's base)."""


def fuel_spent(world) -> float:
    """The thruster impulse a twin ``world`` has spent since its reset [N s]."""
    fuel = world.telemetry()["fuel"]
    return float(thruster_impulse(fuel["force"], fuel["base_torque"]))


def combined_motion(world) -> tuple[float, float]:
    """Speed of the combined centre of mass [m/s] and spin h / I about it [rad/s] of a twin ``world``."""
    tel = world.telemetry()
    speed = float(np.hypot(*tel["linear_momentum"]["total"]) / SYSTEM_MASSES.sum())
    return speed, tel["angular_momentum"]["total"] / tel["inertia_total"]


def detumble_verdict(world, steps: int) -> float | None:
    """Where the detumble of a captured twin ``world`` stands after ``steps`` post-capture guidance
    steps: None while it goes on, else the time to rest [s] (``steps`` x 0.2 s once the combined
    body is at rest, :data:`sim.params.REST_ANGULAR_RATE` and :data:`sim.params.REST_LINEAR_SPEED`),
    or NaN when it is not at rest within :data:`sim.params.DETUMBLE_DURATION` or was released."""
    speed, spin = combined_motion(world)
    if abs(spin) < P.REST_ANGULAR_RATE and speed < P.REST_LINEAR_SPEED:
        return steps * P.CONTROL_DT
    if steps * P.CONTROL_DT >= P.DETUMBLE_DURATION or not world.captured:
        return math.nan
    return None


def arm_touches(contacts: list[dict], before: float = math.inf) -> int:
    """How many contacts between an arm link and the target began before ``before`` [s], from a twin's
    contact log (:meth:`sim.twin.TwinWorld.telemetry`'s ``contacts``: events {time, event, bodies, point}).
    The twin's target is a free body: a touch pushes it."""
    return sum(
        1
        for c in contacts
        if c["event"] == "begin" and c["time"] < before and "target" in c["bodies"] and ARM_LINKS & set(c["bodies"])
    )
