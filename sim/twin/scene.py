"""The pymunk scene of the physics twin: building it from a generalised state, and reading it back.

Five dynamic bodies, each with its origin at its centre of mass and the paper's mass and
inertia set on the body (shapes are massless):

* ``chaser``: the 0.3 m base square;
* ``link1``, ``link2``, ``link3``: the arm, each a capsule along its body +x axis from the
  proximal joint at ``(-a_i, 0)`` to the distal end at ``(b_i, 0)``; the end-effector is link 3's
  distal end;
* ``target``: the 0.3 m square plus the docking cone, built as the two convex halves of the
  forbidden polygon (the cone walls and the shoulders beside them).

The arm hangs on three ``PivotJoint``s (shoulder, elbow, wrist) with ``RotaryLimitJoint``s at
the +/-90 deg joint limits. pymunk limits the raw ``child.angle - parent.angle``; link 1's
absolute angle is ``q_c + q1 + pi/2``, so its limit is written as ``[0, pi]`` about the base.
All chaser shapes share one ``ShapeFilter`` group, so the arm never collides with itself or
with its base; every chaser shape collides with the target.

Capture detection runs inside pymunk's collision pass: two sensor circles, one at the
end-effector (radius :data:`SENSOR_RADIUS`) and one of the docking radius about the port, touch
when the end-effector is within the docking radius (plus 1 um); the world's callback then
applies the task's exact strict test. The sensors' own filter category keeps them away from
every physical shape.

Generalised coordinates are those of :mod:`sim.kinematics`: ``q = [x_c, y_c, q_c, q1, q2, q3]``
(m, rad) and rates ``qd``; the target pose is ``(x_t, y_t, q_t)`` with velocity ``(vx, vy, w)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pymunk

from sim import params as P
from sim.kinematics import body_angles, body_positions, body_rates, body_velocities
from sim.momentum import body_angular_momenta, centre_of_mass, inertia_about

BODY_NAMES = ("chaser", "link1", "link2", "link3", "target")
"""Names of the five bodies, in the order of :data:`sim.params.BODY_MASSES` then the target."""
CHASER_BODY_NAMES = BODY_NAMES[:4]
CHASER_GROUP = 1
"""Shape-filter group of every chaser shape: shapes in one group never collide."""
PHYSICAL_CATEGORY = 0b01
CAPTURE_CATEGORY = 0b10
"""Filter categories: physical shapes only meet physical shapes, capture sensors only each other."""
END_EFFECTOR_SENSOR = 1
DOCKING_PORT_SENSOR = 2
"""Collision types of the two capture sensors."""
SENSOR_RADIUS = 1e-6
"""Radius of the end-effector sensor circle [m] (a point, in effect)."""
SHOULDER_LOCAL = (P.SHOULDER_DISTANCE * math.cos(P.SHOULDER_ANGLE), P.SHOULDER_DISTANCE * math.sin(P.SHOULDER_ANGLE))
"""The shoulder joint in the base frame [m]."""
END_EFFECTOR_LOCAL = (float(P.LINK_B[2]), 0.0)
"""The end-effector (link 3's distal end) in link 3's frame [m]."""
DOCKING_PORT_LOCAL = (float(P.DOCKING_PORT[0]), float(P.DOCKING_PORT[1]))
"""The docking port (cone apex) in the target frame [m]."""
set_force, set_torque = pymunk.Body.force.fset, pymunk.Body.torque.fset
"""``set_force(body, (fx, fy))`` [N, world frame, at the centre of gravity] and ``set_torque(body, t)``
[N m]: pymunk routes attribute assignment on bodies through a typing mixin, and its property setters
called directly cost about a third as much, which counts on the per-sub-step path (pymunk clears
both after every step, so the held effort is set again before each)."""
LIMIT_OFFSETS = (math.pi / 2, 0.0, 0.0)
"""Raw relative angle ``child.angle - parent.angle`` at q_i = 0, joints 1..3 [rad]."""


def cone_halves() -> tuple[np.ndarray, np.ndarray]:
    """The forbidden polygon split into two convex pieces at the apex's x, target frame [m].

    The polygon (+y face corner, cone corner 1, apex, cone corner 2, other +y face corner) is
    not convex; cutting it along the vertical through the apex gives two convex quadrilaterals.
    """
    face_right, corner1, apex, corner2, face_left = P.FORBIDDEN_POLYGON
    foot = np.array([apex[0], P.PLATFORM_HALF_SIDE])
    return np.array([face_right, corner1, apex, foot]), np.array([foot, apex, corner2, face_left])


@dataclass
class Scene:
    """A built pymunk world. ``bodies`` maps :data:`BODY_NAMES` to bodies; ``arm_pivots`` and
    ``arm_limits`` hold the shoulder, elbow and wrist joints; ``names`` maps a body back to its name."""

    space: pymunk.Space
    bodies: dict[str, pymunk.Body]
    arm_pivots: tuple[pymunk.PivotJoint, ...]
    arm_limits: tuple[pymunk.RotaryLimitJoint, ...]
    names: dict[pymunk.Body, str]

    def ordered(self) -> list[pymunk.Body]:
        """The five bodies in :data:`BODY_NAMES` order."""
        return [self.bodies[n] for n in BODY_NAMES]


def build_scene(
    q: np.ndarray,
    qd: np.ndarray,
    target_pose: np.ndarray,
    target_vel: np.ndarray,
    *,
    iterations: int,
    collision_slop: float,
    link_radius: float,
    friction: float,
    elasticity: float,
) -> Scene:
    """A new space holding the chaser, its arm and the target at the given state.

    ``q``, ``qd`` (6,), ``target_pose`` (3,), ``target_vel`` (3,); body velocities are the
    kinematic ones (centre-of-mass velocity ``Jv qd`` and the absolute angular rates).
    """
    space = pymunk.Space()
    space.iterations = iterations
    space.collision_slop = collision_slop
    q1, qd1 = q[None, :], qd[None, :]
    positions, velocities = body_positions(q1)[0], body_velocities(q1, qd1)[0]
    angles, rates = body_angles(q1)[0], body_rates(qd1)[0]
    chaser_filter = pymunk.ShapeFilter(group=CHASER_GROUP, categories=PHYSICAL_CATEGORY, mask=PHYSICAL_CATEGORY)
    target_filter = pymunk.ShapeFilter(categories=PHYSICAL_CATEGORY, mask=PHYSICAL_CATEGORY)
    material = (friction, elasticity)
    side = (P.PLATFORM_SIDE, P.PLATFORM_SIDE)
    chaser_shapes = [[lambda b: pymunk.Poly.create_box(b, side)]] + [
        [
            lambda body, a=float(P.LINK_A[i]), b_=float(P.LINK_B[i]): pymunk.Segment(
                body, (-a, 0.0), (b_, 0.0), link_radius
            )
        ]
        for i in range(3)
    ]
    bodies = {
        name: _add_body(
            space,
            (P.CHASER_MASS, *P.LINK_MASS)[i],
            (P.CHASER_INERTIA, *P.LINK_INERTIA)[i],
            (positions[i], angles[i], velocities[i], rates[i]),
            chaser_shapes[i],
            material,
            chaser_filter,
        )
        for i, name in enumerate(CHASER_BODY_NAMES)
    }
    bodies["target"] = _add_body(
        space,
        P.TARGET_MASS,
        P.TARGET_INERTIA,
        (target_pose[:2], target_pose[2], target_vel[:2], target_vel[2]),
        [lambda b: pymunk.Poly.create_box(b, side)]
        + [lambda b, h=h: pymunk.Poly(b, [tuple(map(float, v)) for v in h]) for h in cone_halves()],
        material,
        target_filter,
    )
    _add_capture_sensors(space, bodies)
    pivots, limits = _add_arm_joints(space, bodies)
    return Scene(space, bodies, pivots, limits, {b: n for n, b in bodies.items()})


def _add_body(space, mass, inertia, motion, shapes, material, shape_filter) -> pymunk.Body:
    """A body of ``mass`` [kg] and ``inertia`` [kg m^2] at ``motion`` = (position (2,), angle,
    velocity (2,), rate), with the shapes ``shapes`` make, of ``material`` (friction, elasticity)."""
    position, angle, velocity, rate = motion
    body = pymunk.Body(float(mass), float(inertia))
    body.position = (float(position[0]), float(position[1]))
    body.angle = float(angle)
    body.velocity = (float(velocity[0]), float(velocity[1]))
    body.angular_velocity = float(rate)
    made = [make(body) for make in shapes]
    for shape in made:
        shape.friction, shape.elasticity = material
        shape.filter = shape_filter
    space.add(body, *made)
    return body


def _add_capture_sensors(space: pymunk.Space, bodies: dict[str, pymunk.Body]) -> None:
    """The end-effector's point sensor and the docking port's radius sensor (module docstring)."""
    sensor_filter = pymunk.ShapeFilter(categories=CAPTURE_CATEGORY, mask=CAPTURE_CATEGORY)
    for body, radius, offset, kind in (
        (bodies["link3"], SENSOR_RADIUS, END_EFFECTOR_LOCAL, END_EFFECTOR_SENSOR),
        (bodies["target"], P.DOCKING_RADIUS, DOCKING_PORT_LOCAL, DOCKING_PORT_SENSOR),
    ):
        sensor = pymunk.Circle(body, radius, offset)
        sensor.sensor, sensor.collision_type, sensor.filter = True, kind, sensor_filter
        space.add(sensor)


def _add_arm_joints(space: pymunk.Space, bodies: dict[str, pymunk.Body]) -> tuple[tuple, tuple]:
    """The shoulder, elbow and wrist pivots and their +/-90 deg limit joints."""
    pivots, limits = [], []
    chain = [bodies[n] for n in CHASER_BODY_NAMES]
    parent_anchor = SHOULDER_LOCAL
    for i, (parent, child) in enumerate(itertools.pairwise(chain)):
        pivot = pymunk.PivotJoint(parent, child, parent_anchor, (-float(P.LINK_A[i]), 0.0))
        offset = LIMIT_OFFSETS[i]
        limit = pymunk.RotaryLimitJoint(parent, child, offset - P.JOINT_LIMIT, offset + P.JOINT_LIMIT)
        space.add(pivot, limit)
        pivots.append(pivot)
        limits.append(limit)
        parent_anchor = (float(P.LINK_B[i]), 0.0)
    return tuple(pivots), tuple(limits)


def origin_velocity(body: pymunk.Body) -> pymunk.Vec2d:
    """Velocity of a body's origin [m/s]: its centre of mass's, unless the centre of mass is offset
    (:mod:`sim.twin.lab.physics`), when the origin is the platform's geometric centre."""
    if body.center_of_gravity == (0.0, 0.0):
        return body.velocity
    return body.velocity_at_world_point(body.position)


def centre_of_gravity(body: pymunk.Body) -> pymunk.Vec2d:
    """World position of a body's centre of mass [m] (its origin unless offset)."""
    if body.center_of_gravity == (0.0, 0.0):
        return body.position
    return body.local_to_world(body.center_of_gravity)


def generalised_state(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read ``(q (6,), qd (6,), target_pose (3,), target_vel (3,))`` back from the bodies.

    The base gives ``x_c, y_c, q_c`` (its raw, unwrapped angle) and their rates; each joint
    angle is the child's angle minus its parent's, less the joint-zero offset.
    """
    base, l1, l2, l3, tgt = scene.ordered()
    (x, y), (vx, vy) = base.position, origin_velocity(base)
    a0, a1, a2, a3 = base.angle, l1.angle, l2.angle, l3.angle
    w0, w1, w2, w3 = base.angular_velocity, l1.angular_velocity, l2.angular_velocity, l3.angular_velocity
    q = np.array([x, y, a0, a1 - a0 - LIMIT_OFFSETS[0], a2 - a1, a3 - a2])
    qd = np.array([vx, vy, w0, w1 - w0, w2 - w1, w3 - w2])
    (xt, yt), (vxt, vyt) = tgt.position, origin_velocity(tgt)
    return q, qd, np.array([xt, yt, tgt.angle]), np.array([vxt, vyt, tgt.angular_velocity])


def end_effector_point(scene: Scene) -> pymunk.Vec2d:
    """The end-effector's world position [m]."""
    return scene.bodies["link3"].local_to_world(END_EFFECTOR_LOCAL)


def docking_port_point(scene: Scene) -> pymunk.Vec2d:
    """The docking port's world position [m]."""
    return scene.bodies["target"].local_to_world(DOCKING_PORT_LOCAL)


def pivot_separation(joint: pymunk.PivotJoint) -> float:
    """Distance between a pivot joint's two anchors in the world [m] (0 for a perfect joint)."""
    return float((joint.a.local_to_world(joint.anchor_a) - joint.b.local_to_world(joint.anchor_b)).length)


@dataclass
class Momenta:
    """Momentum bookkeeping measured from the five bodies themselves (not from the generalised
    state, whose kinematic velocities ignore the joints' tiny stabilisation drift).

    ``linear`` {chaser, target, total} (2,) [kg m/s]; ``angular`` {chaser, target, total} about
    the combined centre of mass [N m s]; ``inertia_total`` about that point [kg m^2];
    ``kinetic_energy`` [J] (physical, with the 1/2); ``combined_com`` (2,) [m].
    """

    linear: dict[str, np.ndarray]
    angular: dict[str, float]
    inertia_total: float
    kinetic_energy: float
    combined_com: np.ndarray


def body_momenta(scene: Scene) -> Momenta:
    """P, L about the combined centre of mass, I_total, kinetic energy and the combined centre of
    mass of the five bodies, read from pymunk (``sum I w + m (p - p_cm) x v``)."""
    bodies = scene.ordered()
    m = np.array([b.mass for b in bodies])
    inertia = np.array([b.moment for b in bodies])
    p = np.array([tuple(centre_of_gravity(b)) for b in bodies])
    v = np.array([tuple(b.velocity) for b in bodies])
    w = np.array([b.angular_velocity for b in bodies])
    com = centre_of_mass(m, p)
    linear = m[:, None] * v
    angular = body_angular_momenta(m, inertia, p, v, w, com)
    return Momenta(
        linear={"chaser": linear[:4].sum(0), "target": linear[4], "total": linear.sum(0)},
        angular={"chaser": float(angular[:4].sum()), "target": float(angular[4]), "total": float(angular.sum())},
        inertia_total=float(inertia_about(m, inertia, p, com)),
        kinetic_energy=float(0.5 * (m * (v**2).sum(-1) + inertia * w**2).sum()),
        combined_com=com,
    )
