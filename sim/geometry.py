"""Batched planar geometry for the task: collision and zone predicates, angle wrapping, bearings seen from the docking port.

All predicates take inertial points/poses with a leading N axis and return (N,) booleans.
Squares are the 0.3 m chaser and target platforms, given by pose (x, y, angle).
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P
from sim.kinematics import rotate


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi) (an angle a rounding error below -pi would come out as +pi: it is -pi)."""
    wrapped = (angle + math.pi) % (2 * math.pi) - math.pi
    return np.where(wrapped >= math.pi, wrapped - 2 * math.pi, wrapped)


def to_body_frame(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Express inertial points (N, 2) in the body frame of ``pose`` (N, 3) [m]."""
    return rotate(-pose[:, 2], points - pose[:, :2])


def point_in_square(points: np.ndarray, pose: np.ndarray, half_side: float = P.PLATFORM_HALF_SIDE) -> np.ndarray:
    """Strictly inside the square of half side ``half_side`` centred at ``pose``."""
    local = to_body_frame(points, pose)
    return (np.abs(local) < half_side).all(axis=-1)


def point_in_polygon(points: np.ndarray, pose: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Inside a body-frame polygon (K, 2) carried by ``pose``: even-odd ray casting."""
    local = to_body_frame(points, pose)
    x, y = local[:, 0:1], local[:, 1:2]
    xa, ya = polygon[:, 0], polygon[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    straddles = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = xa + (y - ya) * (xb - xa) / (yb - ya)
    return (straddles & (x < x_cross)).sum(axis=-1) % 2 == 1


def squares_intersect(pose_a: np.ndarray, pose_b: np.ndarray, half_side: float = P.PLATFORM_HALF_SIDE) -> np.ndarray:
    """Exact separating-axis test of two equal squares; touching counts as intersecting."""
    d = pose_b[:, :2] - pose_a[:, :2]
    rel = pose_b[:, 2] - pose_a[:, 2]
    c, s = np.abs(np.cos(rel)), np.abs(np.sin(rel))
    reach = half_side * (1.0 + c + s)  # a's half-extent plus b's projected half-extent
    separated = np.zeros(len(d), dtype=bool)
    for angle in (pose_a[:, 2], pose_b[:, 2]):
        axes = np.stack([np.cos(angle), np.sin(angle)], -1), np.stack([-np.sin(angle), np.cos(angle)], -1)
        for axis in axes:
            separated |= np.abs((d * axis).sum(-1)) > reach
    return ~separated


def square_within_table(pose: np.ndarray, half_side: float = P.PLATFORM_HALF_SIDE) -> np.ndarray:
    """The whole square lies on the table [0, 3.5] x [0, 2.4] (boundary contact allowed)."""
    extent = half_side * (np.abs(np.cos(pose[:, 2])) + np.abs(np.sin(pose[:, 2])))
    x, y = pose[:, 0], pose[:, 1]
    return (x - extent >= 0) & (x + extent <= P.TABLE_X) & (y - extent >= 0) & (y + extent <= P.TABLE_Y)


def point_on_table(points: np.ndarray) -> np.ndarray:
    """The point lies on the table rectangle (boundary included)."""
    x, y = points[:, 0], points[:, 1]
    return (x >= 0) & (x <= P.TABLE_X) & (y >= 0) & (y <= P.TABLE_Y)


_MOUTH = P.DOCKING_CONE_CORNERS.mean(axis=0) - P.DOCKING_PORT
CONE_AXIS = _MOUTH / np.linalg.norm(_MOUTH)
"""The docking cone's axis in the target body frame, from the port out of the cone's mouth (unit; +y)."""
CONE_AXIS_ANGLE = math.atan2(CONE_AXIS[1], CONE_AXIS[0])
"""Angle of :data:`CONE_AXIS` in the target body frame [rad]; the end-effector docks pointing the other way."""


def cone_bearing(points: np.ndarray, target_pose: np.ndarray) -> np.ndarray:
    """Where inertial points (N, 2) lie as seen from the docking port of the target at
    ``target_pose`` (N, 3): the angle from the cone's axis to the line port -> point, (N,)
    [rad] in [-pi, pi). 0 is straight in front of the cone's mouth, +/-pi behind the target,
    positive anticlockwise of the axis (the way a positive spin turns the cone)."""
    local = to_body_frame(points, target_pose) - P.DOCKING_PORT
    return wrap_angle(np.arctan2(local[:, 1], local[:, 0]) - CONE_AXIS_ANGLE)
