"""The pushes a person (or a test) gives the twin: grab and drag a body, teleport an assembly, an
impulse, the target's spin set or stopped.

Every request is validated first and rejected with a ValueError naming the bad value; a rejected
request leaves the world as it was. :func:`overlap` is also the twin's test of a feasible start.
"""

from __future__ import annotations

import numpy as np
import pymunk

from sim import params as P
from sim.geometry import point_on_table, square_within_table, wrap_angle
from sim.twin.capture import Docking, Grab, make_grab, move_grab
from sim.twin.config import TwinConfig
from sim.twin.scene import BODY_NAMES, CHASER_BODY_NAMES, Scene, centre_of_gravity
from sim.validation import finite_scalar, finite_vector

ASSEMBLIES = ("chaser", "target")
"""Names accepted by :meth:`Perturbations.set_pose`."""


def overlap(scene: Scene, moved: set[str], slop: float) -> str | None:
    """Describe the first overlap deeper than ``slop`` [m] between a shape of the ``moved`` bodies
    and another body's shape, or None."""
    for name in sorted(moved):
        for shape in scene.bodies[name].shapes:
            if shape.sensor:
                continue
            for hit in scene.space.shape_query(shape):
                other = scene.names.get(hit.shape.body)
                if other in moved or hit.shape.sensor:
                    continue
                depth = -min((p.distance for p in hit.contact_point_set.points), default=0.0)
                if depth > slop:
                    return f"{name} would overlap {other} by {depth * 1000:.1f} mm"
    return None


class Perturbations:
    """The perturbations of one scene, and the grab in progress (``grabbed``: None or a :class:`Grab`)."""

    def __init__(self, scene: Scene, config: TwinConfig, docking: Docking):
        self.scene, self.config, self.docking = scene, config, docking
        self.grabbed: Grab | None = None

    def _body(self, name: str) -> pymunk.Body:
        if name not in self.scene.bodies:
            raise ValueError(f"unknown body {name!r}; expected one of {BODY_NAMES}")
        return self.scene.bodies[name]

    def _near_body(self, body: pymunk.Body, point: np.ndarray, what: str) -> None:
        distance = min(shape.point_query(tuple(point)).distance for shape in body.shapes if not shape.sensor)
        if distance > self.config.grab_tolerance:
            raise ValueError(
                f"{what} {point.tolist()} m is {distance:.3f} m from {self.scene.names[body]!r} "
                f"(more than {self.config.grab_tolerance} m)"
            )

    def grab(self, body_name: str, world_point) -> None:
        """Grab ``body_name`` at ``world_point`` (2,) [m] (on or within grab_tolerance of it) with a
        kinematic mouse body and a pivot of finite max_force; replaces any earlier grab."""
        body = self._body(body_name)
        p = finite_vector("grab point", world_point, 2)
        self._near_body(body, p, "grab point")
        self.release_grab()
        self.grabbed = make_grab(self.scene, body_name, p, self.config.drag_max_force)

    def drag_to(self, world_point) -> None:
        """Move the grab point towards ``world_point`` (2,) [m] on the table, at up to drag_speed."""
        p = finite_vector("drag point", world_point, 2)
        if self.grabbed is None:
            raise ValueError("drag_to(): nothing is grabbed; call grab() first")
        if not point_on_table(p[None])[0]:
            raise ValueError(f"drag point {p.tolist()} m is off the {P.TABLE_X} x {P.TABLE_Y} m table")
        self.grabbed.goal = (float(p[0]), float(p[1]))

    def release_grab(self) -> bool:
        """Let go of the grabbed body; returns whether anything was grabbed."""
        if self.grabbed is None:
            return False
        self.scene.space.remove(self.grabbed.joint)
        self.grabbed = None
        return True

    def move_grab(self, dt: float) -> None:
        """One sub-step ``dt`` [s] of the grab point's motion towards its goal."""
        move_grab(self.grabbed, dt, self.config.drag_speed)

    def _assembly(self, name: str) -> list[str]:
        if self.docking.capture is not None:
            return list(BODY_NAMES)
        return list(CHASER_BODY_NAMES) if name == "chaser" else ["target"]

    def set_pose(self, assembly: str, x: float, y: float, angle: float) -> None:
        """Teleport a whole connected assembly rigidly: ``'chaser'`` (base and arm) or ``'target'``,
        so that its reference body (the base or the target) lands at (x, y) [m] with attitude
        ``angle`` [rad] (reached by the shortest rotation, so raw angles stay continuous).
        Velocities turn with the assembly. A captured target and the chaser move together.
        A grab on a moved body is released. Rejected (world unchanged) when a square would leave
        the table or a moved shape would overlap an unmoved one."""
        scene = self.scene
        if assembly not in ASSEMBLIES:
            raise ValueError(f"unknown assembly {assembly!r}; expected one of {ASSEMBLIES}")
        x, y, angle = (finite_scalar(n, v) for n, v in (("x", x), ("y", y), ("angle", angle)))
        names = self._assembly(assembly)
        reference = scene.bodies[assembly]
        turn = float(wrap_angle(np.array(angle - reference.angle)))
        origin = reference.position
        saved = {n: (scene.bodies[n].position, scene.bodies[n].angle, scene.bodies[n].velocity) for n in names}
        for n in names:
            body = scene.bodies[n]
            body.position = pymunk.Vec2d(x, y) + (body.position - origin).rotated(turn)
            body.angle = body.angle + turn
            body.velocity = body.velocity.rotated(turn)
            scene.space.reindex_shapes_for_body(body)
        problem = self._pose_problem(set(names))
        if problem:
            for n, (position, body_angle, velocity) in saved.items():
                body = scene.bodies[n]
                body.position, body.angle, body.velocity = position, body_angle, velocity
                scene.space.reindex_shapes_for_body(body)
            raise ValueError(f"set_pose({assembly!r}, {x}, {y}, {angle}) rejected: {problem}")
        if self.grabbed is not None and self.grabbed.body in names:
            self.release_grab()

    def _pose_problem(self, moved: set[str]) -> str | None:
        for name in ("chaser", "target"):
            if name in moved:
                body = self.scene.bodies[name]
                pose = np.array([[body.position.x, body.position.y, body.angle]])
                if not square_within_table(pose)[0]:
                    return f"the {name} at ({pose[0, 0]:.3f}, {pose[0, 1]:.3f}) m would not be wholly on the table"
        return overlap(self.scene, moved, self.config.collision_slop)

    def apply_impulse(self, body_name: str, impulse, point=None) -> None:
        """Apply an impulse (2,) [N s] to ``body_name`` at ``point`` (2,) [m] (default: its centre
        of mass); |impulse| is limited to max_impulse."""
        body = self._body(body_name)
        j = finite_vector("impulse", impulse, 2)
        if np.hypot(*j) > self.config.max_impulse:
            raise ValueError(f"impulse {j.tolist()} N s exceeds max_impulse = {self.config.max_impulse} N s")
        if point is None:
            p = np.array(centre_of_gravity(body))
        else:
            p = finite_vector("impulse point", point, 2)
            self._near_body(body, p, "impulse point")
        body.apply_impulse_at_world_point((float(j[0]), float(j[1])), (float(p[0]), float(p[1])))

    def set_target_spin(self, rad_s: float) -> None:
        """Set the free target's spin rate [rad/s] (|rate| <= max_target_spin); refused once captured."""
        rate = finite_scalar("target spin", rad_s)
        target = self._body("target")
        if abs(rate) > self.config.max_target_spin:
            raise ValueError(f"target spin {rate} rad/s exceeds max_target_spin = {self.config.max_target_spin} rad/s")
        if self.docking.capture is not None:
            raise ValueError("set_target_spin(): the target is captured; release_capture() first")
        target.angular_velocity = rate

    def stop_target(self) -> None:
        """Bring the free target to rest (the paper's second perturbation); refused once captured."""
        target = self._body("target")
        if self.docking.capture is not None:
            raise ValueError("stop_target(): the target is captured; release_capture() first")
        target.velocity = (0.0, 0.0)
        target.angular_velocity = 0.0
