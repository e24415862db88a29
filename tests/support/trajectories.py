"""Scripted flights shared by the tests that compare the analytic model's lab physics with the twin's."""

from __future__ import annotations

import math

import numpy as np

from sim import params as P
from sim.initial_conditions import InitialConditions

IC = InitialConditions.table4("ic1")
"""The start of the scripted flights."""


def scripted_action(k: int) -> np.ndarray:
    """Sines at 30 % of the bounds (6,) at guidance step k: 12 s periods on the base, 8 s on the joints."""
    t = k * P.CONTROL_DT
    phase = np.array([0.0, 1.0, 2.0])
    return (
        0.3
        * P.ACTION_BOUNDS
        * np.concatenate([np.sin(2 * math.pi * t / 12 + phase), np.sin(2 * math.pi * t / 8 + phase)])
    )


def table_start(chaser_xy, target_xy, target_angle: float = 0.0, spin: float = 0.0) -> InitialConditions:
    """The chaser base at rest at ``chaser_xy`` [m] (q_c = 0, arm straight up), the target at
    ``target_xy`` [m], turned ``target_angle`` [rad], spinning at ``spin`` [rad/s]."""
    return InitialConditions.from_fields(
        x_c=chaser_xy[0], y_c=chaser_xy[1], q_c=0.0, q1=0.0, q2=0.0, q3=0.0,
        x_t=target_xy[0], y_t=target_xy[1], q_t=target_angle, qd_t=spin,
    )  # fmt: skip
