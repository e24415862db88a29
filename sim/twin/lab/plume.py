"""Thruster plumes meeting the target: the force a jet puts on the target's square.

Model (physically stated; the numbers are in :mod:`sim.realism` and ``docs/realism.md``)
---------------------------------------------------------------------------------------
A thruster's jet carries its thrust as momentum flux, spread evenly over a cone of half angle
``theta`` about the exhaust direction. In the plane the cone is cut into ``RAYS`` equal fans, each
carrying ``1 / RAYS`` of the flux along its centre ray. A ray that meets the target's square (the
docking cone's thin walls are left out) at distance ``r`` delivers there the share of its flux that
the target's side face intercepts vertically, ``min(1, H / (2 r tan theta))`` (the cone is ``2 r tan
theta`` tall there, the face ``H``), times the plume efficiency ``eta`` (the fraction of the
intercepted momentum the face takes up), pushing along the ray. So the force of a jet of thrust
``F`` is ``eta F`` at close range on a broad face and falls as ``1 / r^2`` once the cone outgrows the
target (its width and height); nothing outside the cone is pushed. The arm does not shadow jets.

Shapes: K nozzles; forces per unit jet thrust [N / N]; torques about the target's centre of mass.
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P

RAYS = 9
"""Rays per plume cone."""


def jet_rays(exhaust: np.ndarray, half_angle: float) -> np.ndarray:
    """(K, RAYS, 2) unit directions of the rays of K jets exhausting along ``exhaust`` (K, 2), spread
    evenly over the cone's +/-``half_angle`` [rad] (the centres of RAYS equal fans)."""
    offsets = (np.arange(RAYS) + 0.5) / RAYS * 2.0 * half_angle - half_angle
    ca, sa = np.cos(offsets), np.sin(offsets)
    ex, ey = exhaust[:, 0:1], exhaust[:, 1:2]
    return np.stack([ex * ca - ey * sa, ex * sa + ey * ca], axis=-1)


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


def plume_wrenches(
    nozzles: np.ndarray,
    rays: np.ndarray,
    target_com: np.ndarray,
    half_angle: float,
    half_side: float = P.PLATFORM_HALF_SIDE,
    height: float = P.PLATFORM_HEIGHT,
) -> np.ndarray:
    """(K, 3): force (x, y) and torque about ``target_com`` that each jet puts on the target, per unit
    thrust and unit efficiency, all in the target's frame (origin at the square's centre).

    ``nozzles`` (K, 2) [m] and ``rays`` (K, RAYS, 2) (:func:`jet_rays`) in that frame; ``target_com``
    (2,) [m]. Rays from a nozzle inside the square push nothing.
    """
    ox, oy = nozzles[:, 0:1], nozzles[:, 1:2]
    lx, ly = rays[..., 0], rays[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (-half_side - ox) / lx, (half_side - ox) / lx
        ty1, ty2 = (-half_side - oy) / ly, (half_side - oy) / ly
        enter = np.fmax(np.fmin(tx1, tx2), np.fmin(ty1, ty2))
        leave = np.fmin(np.fmax(tx1, tx2), np.fmax(ty1, ty2))
    hit = (enter > 0.0) & (enter <= leave)
    r = np.where(hit, enter, 1.0)
    share = np.where(hit, np.minimum(1.0, height / (2.0 * math.tan(half_angle)) / r), 0.0) / RAYS
    fx, fy = share * lx, share * ly
    px, py = ox + r * lx - target_com[0], oy + r * ly - target_com[1]
    return np.stack([fx.sum(1), fy.sum(1), (px * fy - py * fx).sum(1)], axis=1)
