"""The platforms' eight on/off thrusters and their jets: geometry shared by both simulators.

The thruster layout (:class:`ThrusterLayout`, :data:`LAYOUT`) and the plume's ray geometry
(:func:`jet_rays`, :func:`plume_wrenches`) are pure numpy, used by the pymunk twin's lab physics
(:mod:`sim.twin.lab.thrusters`, :mod:`sim.twin.lab.plume`) and by the analytic model's batched
approximation of them (:mod:`sim.thruster_allocation`, :mod:`sim.thrust_effects`).

Layout (the lab's is not published; this is the usual design, a modelling choice)
---------------------------------------------------------------------------------
A pair of thrusters at each corner of the 0.3 m square, each exhausting along one of the two sides
that meet there, away from the platform. Two thrusters push along each of +x, -x, +y, -y of the body
frame; of each two, one turns the platform one way and the other the other way (lever arm: the half
side).

Plume
-----
A thruster's jet carries its thrust as momentum flux, spread evenly over a cone of half angle
``theta`` about the exhaust direction. In the plane the cone is cut into ``RAYS`` equal fans, each
carrying ``1 / RAYS`` of the flux along its centre ray. A ray that meets the target's square (the
docking cone's thin walls are left out) at distance ``r`` delivers there the share of its flux that
the target's side face intercepts vertically, ``min(1, H / (2 r tan theta))`` (the cone is ``2 r tan
theta`` tall there, the face ``H``), times the plume efficiency ``eta`` (the fraction of the
intercepted momentum the face takes up), pushing along the ray. So the force of a jet of thrust
``F`` is ``eta F`` at close range on a broad face and falls as ``1 / r^2`` once the cone outgrows the
target (its width and height); nothing outside the cone is pushed. The arm does not shadow jets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim import params as P


@dataclass(frozen=True)
class ThrusterLayout:
    """Thruster nozzles in the platform's body frame, origin at its geometric centre.

    positions (K, 2) [m]; directions (K, 2): unit direction of each thruster's force on the platform
    (its plume leaves the other way); names (K,).
    """

    positions: np.ndarray
    directions: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def corner_pairs(cls, half_side: float = P.PLATFORM_HALF_SIDE) -> ThrusterLayout:
        """Two thrusters at each corner, exhausting outward along the two sides that meet there."""
        positions, directions, names = [], [], []
        for cx, cy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            for axis in (0, 1):
                force = np.zeros(2)
                force[axis] = -(cx, cy)[axis]  # the plume leaves outward along the side
                positions.append((cx * half_side, cy * half_side))
                directions.append(force)
                names.append(
                    f"{'+-'[int(force[axis] < 0)]}{'xy'[axis]} at ({cx * half_side:+.2f}, {cy * half_side:+.2f})"
                )
        return cls(np.array(positions, dtype=float), np.array(directions, dtype=float), tuple(names))

    def wrench_matrix(self, com_offset=(0.0, 0.0)) -> np.ndarray:
        """(3, K): force (x, y) and torque about the centre of mass at ``com_offset`` (2,) [m], per unit thrust."""
        r = self.positions - np.asarray(com_offset, dtype=float)
        d = self.directions
        return np.stack([d[:, 0], d[:, 1], r[:, 0] * d[:, 1] - r[:, 1] * d[:, 0]])


LAYOUT = ThrusterLayout.corner_pairs()
"""The layout of both platforms (:data:`sim.params.THRUSTERS_PER_PLATFORM` thrusters)."""
assert len(LAYOUT.names) == P.THRUSTERS_PER_PLATFORM

RAYS = 9
"""Rays per plume cone."""


def jet_rays(exhaust: np.ndarray, half_angle: float) -> np.ndarray:
    """(K, RAYS, 2) unit directions of the rays of K jets exhausting along ``exhaust`` (K, 2), spread
    evenly over the cone's +/-``half_angle`` [rad] (the centres of RAYS equal fans)."""
    offsets = (np.arange(RAYS) + 0.5) / RAYS * 2.0 * half_angle - half_angle
    ca, sa = np.cos(offsets), np.sin(offsets)
    ex, ey = exhaust[:, 0:1], exhaust[:, 1:2]
    return np.stack([ex * ca - ey * sa, ex * sa + ey * ca], axis=-1)


def plume_wrenches(
    nozzles: np.ndarray,
    rays: np.ndarray,
    target_com: np.ndarray,
    half_angle: float,
    half_side: float = P.PLATFORM_HALF_SIDE,
    height: float = P.PLATFORM_HEIGHT,
) -> np.ndarray:
    """(..., K, 3): force (x, y) and torque about ``target_com`` that each jet puts on the target, per
    unit thrust and unit efficiency, all in the target's frame (origin at the square's centre).

    ``nozzles`` (..., K, 2) [m] and ``rays`` (..., K, RAYS, 2) (:func:`jet_rays`) in that frame;
    ``target_com`` (..., 2) [m]; a leading batch shape (N envs) is broadcast. Rays from a nozzle
    inside the square push nothing.
    """
    ox, oy = nozzles[..., 0:1], nozzles[..., 1:2]
    lx, ly = rays[..., 0], rays[..., 1]
    com = np.asarray(target_com, dtype=float)[..., None, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (-half_side - ox) / lx, (half_side - ox) / lx
        ty1, ty2 = (-half_side - oy) / ly, (half_side - oy) / ly
        enter = np.fmax(np.fmin(tx1, tx2), np.fmin(ty1, ty2))
        leave = np.fmin(np.fmax(tx1, tx2), np.fmax(ty1, ty2))
    hit = (enter > 0.0) & (enter <= leave)
    r = np.where(hit, enter, 1.0)
    share = np.where(hit, np.minimum(1.0, height / (2.0 * math.tan(half_angle)) / r), 0.0) / RAYS
    fx, fy = share * lx, share * ly
    px, py = ox + r * lx - com[..., 0], oy + r * ly - com[..., 1]
    return np.stack([fx.sum(-1), fy.sum(-1), (px * fy - py * fx).sum(-1)], axis=-1)
