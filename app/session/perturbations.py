"""Perturbations of the live world while the guidance flies: the paper's two experiments (push
the chaser, stop the target), a new target spin, releasing a capture, and the direct ones of a
mouse or a script (grab and drag with the twin's force-capped spring, a rigid move, an impulse).

:class:`Perturbations` validates each request (ValueError naming the bad value, the world
unchanged), applies it to the twin and counts it in the episode
(:meth:`app.session.control.ControlStep.perturbed`). The live session calls it under its lock.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from app.session.control import ControlStep
from app.session.limits import excerpt
from app.session.starts import checked_spin
from app.session.telemetry import Event
from sim import params as P
from sim.kinematics import rotate
from sim.twin import ASSEMBLIES
from sim.twin.scene import BODY_NAMES
from sim.validation import finite_scalar


class DragLine:
    """Where a mouse drag's spring is drawn: the grab point, fixed in the pulled body's frame,
    and the pointer, both in the table frame [m]."""

    def __init__(self):
        self.body: str | None = None
        self.local = np.zeros(2)
        self.pointer = np.zeros(2)

    def start(self, body: str, pose: Mapping, point: np.ndarray) -> None:
        """Grab ``body`` (``pose``: its position and angle from the twin's state) at ``point``."""
        self.body = body
        self.local = rotate(np.array([-pose["angle"]]), point - np.array(pose["position"]))[0]
        self.pointer = point

    def clear(self) -> None:
        self.body = None

    def segment(self, bodies: Mapping) -> tuple[np.ndarray, np.ndarray] | None:
        """``(grab point, pointer)`` now (``bodies``: the twin's state of every body), or None."""
        if self.body is None:
            return None
        pose = bodies[self.body]
        anchor = np.array(pose["position"]) + rotate(np.array([pose["angle"]]), self.local)[0]
        return anchor, self.pointer.copy()


def point(name: str, value) -> np.ndarray:
    """A finite 2-D point (2,), else ValueError naming ``name``."""
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair in metres, got {excerpt(value)}") from None
    return np.array([finite_scalar(f"{name}[0]", x), finite_scalar(f"{name}[1]", y)])


def checked_body(body) -> str:
    if body not in BODY_NAMES:
        raise ValueError(f"unknown body {excerpt(body)}; expected one of {BODY_NAMES}")
    return body


class Perturbations:
    """The perturbations of ``control``'s world (see the module docstring); ``emit`` queues an event."""

    def __init__(self, control: ControlStep, emit: Callable[[Event], None]):
        self._control = control
        self._emit = emit
        self.drag = DragLine()

    @property
    def _world(self):
        return self._control.world

    def set_target_spin(self, rad_s) -> None:
        rate = checked_spin(rad_s)
        self._world.set_target_spin(rate)
        self._emit({"type": "settings", "changes": {"target_spin": rate}})

    def push_chaser(self) -> None:
        impulse = P.CHASER_MASS * P.PUSH_DELTA_V
        self._world.apply_impulse("chaser", impulse)
        self._control.perturbed("push_chaser", impulse=impulse.tolist())

    def stop_target_spin(self) -> None:
        world = self._world
        world.stop_target()
        x, y, angle = world.generalised_state()[2]
        applied = 0.0
        for turn in (P.TARGET_TURN, -P.TARGET_TURN):
            try:
                world.set_pose("target", x, y, angle + turn)
            except ValueError:
                continue
            applied = turn
            break
        self._control.perturbed("stop_target", turn=applied)
        self._emit({"type": "settings", "changes": {"target_spin": 0.0}})

    def release_capture(self) -> None:
        self._world.release_capture()
        self._control.perturbed("release_capture")

    def grab(self, body, at) -> None:
        body, p = checked_body(body), point("grab point", at)
        self._world.grab(body, p)
        self.drag.start(body, self._world.state()["bodies"][body], p)
        self._control.perturbed("grab", body=body, point=p.tolist())

    def drag_to(self, at) -> None:
        p = point("drag point", at)
        self._world.drag_to(p)
        self.drag.pointer = p

    def release_grab(self) -> bool:
        self.drag.clear()
        return self._world.release_grab()

    def set_pose(self, assembly, x, y, angle) -> None:
        if assembly not in ASSEMBLIES:
            raise ValueError(f"unknown assembly {excerpt(assembly)}; expected one of {ASSEMBLIES}")
        pose = tuple(finite_scalar(n, v) for n, v in (("x", x), ("y", y), ("angle", angle)))
        self._world.set_pose(assembly, *pose)
        if self.drag.body is not None and self._world.telemetry()["grab"] is None:
            self.drag.clear()  # the twin let go of a body it moved
        self._control.perturbed("set_pose", assembly=assembly, pose=list(pose))

    def apply_impulse(self, body, impulse, at=None) -> None:
        body, j = checked_body(body), point("impulse", impulse)
        p = None if at is None else point("impulse point", at)
        self._world.apply_impulse(body, j, p)
        self._control.perturbed("impulse", body=body, impulse=j.tolist())
