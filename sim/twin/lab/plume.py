"""Thruster plumes meeting the target in the twin: the force a jet puts on the target's square.

The ray geometry (:func:`jet_rays`, :func:`plume_wrenches`) is :mod:`sim.jets`', shared with the
analytic model and re-exported here; :func:`may_reach` is the twin's cheap test of a jet.

The model (a jet's momentum flux over its cone, the share the target's face intercepts, the
efficiency) is described in :mod:`sim.jets`; the numbers are in :mod:`sim.realism` and ``docs/realism.md``.

Shapes: K nozzles; forces per unit jet thrust [N / N]; torques about the target's centre of mass.
"""

from __future__ import annotations

import math

from sim import params as P
from sim.jets import RAYS, jet_rays, plume_wrenches

__all__ = ["RAYS", "jet_rays", "may_reach", "plume_wrenches"]


def may_reach(nozzle, exhaust, half_angle: float, half_side: float = P.PLATFORM_HALF_SIDE) -> bool:
    """Whether a jet's cone can meet the target's square at all (a cheap test on its bounding circle).

    ``nozzle`` (2,) [m] and unit ``exhaust`` (2,) in the target's frame (origin at the square's centre).
    """
    radius = half_side * math.sqrt(2.0)
    distance = math.hypot(nozzle[0], nozzle[1])
    if distance <= radius:
        return True
    cosine = -(exhaust[0] * nozzle[0] + exhaust[1] * nozzle[1]) / distance
    return math.acos(max(-1.0, min(1.0, cosine))) <= half_angle + math.asin(radius / distance)
