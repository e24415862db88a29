"""The joints the twin adds to its scene: the capture pin with its arm locks, and the grab's mouse joint.

* :class:`Docking` watches the two capture sensors of :mod:`sim.twin.scene` and makes the rigid
  capture after the sub-step in which the end-effector comes strictly within the docking radius:
  a ``PivotJoint`` at the end-effector point and a ``GearJoint`` weld link 3 to the target, and
  three more ``GearJoint``s lock the arm; the solver runs ``capture_iterations`` sweeps while the
  capture lasts. After :meth:`Docking.release` capture re-arms once the end-effector has left the
  radius.
* :func:`make_grab` pins a body to a kinematic mouse body with a pivot of finite max force;
  :func:`move_grab` moves the mouse towards its goal at a bounded speed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pymunk

from sim import params as P
from sim.twin.config import TwinConfig
from sim.twin.scene import (
    CHASER_BODY_NAMES,
    DOCKING_PORT_SENSOR,
    END_EFFECTOR_SENSOR,
    Scene,
    body_momenta,
    docking_port_point,
    end_effector_point,
)


@dataclass
class Capture:
    """A rigid capture: when it happened [s], the pin point [m], the spin predicted just before
    [rad/s], and the joints that hold it (pin, weld, three arm locks)."""

    time: float
    pin: tuple[float, float]
    predicted_rate: float
    joints: tuple[pymunk.Constraint, ...]


@dataclass
class Grab:
    """A drag in progress: the grabbed body's name, the kinematic mouse body, its joint, the goal [m]."""

    body: str
    mouse: pymunk.Body
    joint: pymunk.PivotJoint
    goal: tuple[float, float]


class Docking:
    """The capture of one scene: ``capture`` (None until the pin is made), ``pending`` (the sensors
    flagged a capture during the sub-step in progress) and whether capture is armed."""

    def __init__(self, scene: Scene, config: TwinConfig):
        self.scene, self.config = scene, config
        self.capture: Capture | None = None
        self.pending = False
        self._armed = True
        scene.space.on_collision(
            END_EFFECTOR_SENSOR,
            DOCKING_PORT_SENSOR,
            pre_solve=self._in_docking_radius,
            separate=self._left_docking_radius,
        )

    def _in_docking_radius(self, arbiter, space, data) -> None:
        """Sensors touch: capture (after this sub-step) if armed and strictly within the radius."""
        if self.capture is None and self._armed and not self.pending:
            gap = (end_effector_point(self.scene) - docking_port_point(self.scene)).length
            self.pending = gap < P.DOCKING_RADIUS

    def _left_docking_radius(self, arbiter, space, data) -> None:
        self._armed = True

    def attach(self, time: float) -> Capture:
        """Pin the end-effector to the target where it is now (``time`` [s]), and lock the arm."""
        scene = self.scene
        b = scene.bodies
        momenta = body_momenta(scene)
        predicted = momenta.angular["total"] / momenta.inertia_total
        link3, target = b["link3"], b["target"]
        ee = end_effector_point(scene)
        pin = pymunk.PivotJoint(link3, target, ee)
        pin.collide_bodies = False
        weld = pymunk.GearJoint(link3, target, target.angle - link3.angle, 1.0)
        chain = [b[n] for n in CHASER_BODY_NAMES]
        locks = [pymunk.GearJoint(p, c, c.angle - p.angle, 1.0) for p, c in itertools.pairwise(chain)]
        scene.space.add(pin, weld, *locks)
        scene.space.iterations = int(self.config.capture_iterations)
        self.pending = False
        self.capture = Capture(time, (float(ee.x), float(ee.y)), predicted, (pin, weld, *locks))
        return self.capture

    def release(self) -> None:
        """Remove the pin and the arm locks; capture re-arms once the end-effector has left the
        docking radius. ValueError if nothing is captured."""
        if self.capture is None:
            raise ValueError("release_capture(): the target is not captured")
        self.scene.space.remove(*self.capture.joints)
        self.scene.space.iterations = int(self.config.iterations)
        self.capture = None
        self._armed = False


def make_grab(scene: Scene, body_name: str, point: np.ndarray, max_force: float) -> Grab:
    """Pin ``body_name`` at the world ``point`` (2,) [m] to a new kinematic mouse body, with a pivot
    of ``max_force`` [N]."""
    body = scene.bodies[body_name]
    mouse = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    mouse.position = (float(point[0]), float(point[1]))
    joint = pymunk.PivotJoint(mouse, body, (0.0, 0.0), body.world_to_local(mouse.position))
    joint.max_force = max_force
    scene.space.add(joint)
    return Grab(body_name, mouse, joint, (float(point[0]), float(point[1])))


def move_grab(grab: Grab, dt: float, speed: float) -> None:
    """Move the mouse body towards the grab's goal by at most ``speed`` x ``dt`` [m] over one sub-step."""
    mouse = grab.mouse
    delta = pymunk.Vec2d(*grab.goal) - mouse.position
    reach = speed * dt
    if delta.length > reach:
        delta = delta * (reach / delta.length)
    mouse.velocity = delta / dt  # the joint sees the mouse's motion, not only its position error
    mouse.position = mouse.position + delta
