"""What the twin records and reports: the contact log, the episode's record, and the plain-data
read views :meth:`sim.twin.TwinWorld.state` and :meth:`sim.twin.TwinWorld.telemetry` return.

Everything is plain data in SI units and radians; momentum, energy and the combined centre of
mass are measured from the bodies (:func:`sim.twin.scene.body_momenta`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymunk

from sim import params as P
from sim.task import REWARD_TERMS
from sim.twin.capture import Capture, Grab
from sim.twin.scene import Scene, body_momenta, docking_port_point, end_effector_point, pivot_separation

APPROACHING = "approaching"
MID_WAY = "mid_way"


class ContactLog:
    """Every physical contact of a scene as an event {time, event begin|end, bodies, point}: the
    last ``limit`` kept, ``count`` of all so far. ``time_of_step()`` is the time at the end of the
    sub-step in progress [s]."""

    def __init__(self, scene: Scene, limit: int, time_of_step: Callable[[], float]):
        self.scene, self.time_of_step = scene, time_of_step
        self.events: deque = deque(maxlen=limit)
        self.count = 0
        scene.space.on_collision(None, None, begin=self._begin, separate=self._end)

    def since(self, count: int) -> list[dict]:
        """The kept events after the first ``count`` ones."""
        new = self.count - count
        return list(self.events)[-new:] if new else []

    def _event(self, kind: str, arbiter: pymunk.Arbiter) -> None:
        a, b = arbiter.shapes
        if a.sensor or b.sensor:
            return
        points = arbiter.contact_point_set.points if kind == "begin" else ()
        names = self.scene.names
        self.events.append(
            {
                "time": self.time_of_step(),
                "event": kind,
                "bodies": (names.get(a.body, "?"), names.get(b.body, "?")),
                "point": (float(points[0].point_a.x), float(points[0].point_a.y)) if points else None,
            }
        )
        self.count += 1

    def _begin(self, arbiter, space, data) -> None:
        self._event("begin", arbiter)

    def _end(self, arbiter, space, data) -> None:
        self._event("end", arbiter)


@dataclass
class EpisodeRecord:
    """The episode so far: guidance steps, return and its terms (each of :data:`sim.task.REWARD_TERMS`),
    whether the mid-way bonus is still armed, whether the episode is over, the task's status and
    the first time [s] of each status."""

    steps: int = 0
    episode_return: float = 0.0
    return_terms: np.ndarray = field(default_factory=lambda: np.zeros(len(REWARD_TERMS)))
    midway_armed: bool = True
    over: bool = False
    status: str = APPROACHING
    status_times: dict = field(default_factory=lambda: {APPROACHING: 0.0})

    def set_status(self, status: str, time: float) -> None:
        self.status = status
        self.status_times.setdefault(status, time)

    def as_dict(self) -> dict:
        return {
            "steps": self.steps,
            "return": self.episode_return,
            "return_terms": dict(zip(REWARD_TERMS, self.return_terms.tolist(), strict=True)),
            "midway_armed": self.midway_armed,
            "over": self.over,
        }


def state_view(scene: Scene, time: float, generalised: tuple[np.ndarray, ...]) -> dict:
    """Plain-data snapshot: ``time`` [s], the ``generalised`` state (q, qd, target pose, target
    velocity) and every body's pose and velocity, the end-effector and the docking port."""
    q, qd, tp, tv = generalised
    bodies = {
        name: {
            "position": (float(b.position.x), float(b.position.y)),
            "angle": float(b.angle),
            "velocity": (float(b.velocity.x), float(b.velocity.y)),
            "angular_velocity": float(b.angular_velocity),
        }
        for name, b in scene.bodies.items()
    }
    ee, port = end_effector_point(scene), docking_port_point(scene)
    return {
        "time": time,
        "q": q.tolist(),
        "qd": qd.tolist(),
        "target_pose": tp.tolist(),
        "target_velocity": tv.tolist(),
        "bodies": bodies,
        "end_effector": (float(ee.x), float(ee.y)),
        "docking_port": (float(port.x), float(port.y)),
    }


def telemetry_view(
    scene: Scene,
    state: dict,
    *,
    capture: Capture | None,
    grab: Grab | None,
    record: EpisodeRecord,
    status: str,
    fuel: np.ndarray,
    effort: np.ndarray,
    contacts: ContactLog,
    lab: dict,
    limit_tolerance: float,
) -> dict:
    """The telemetry dict of :meth:`sim.twin.TwinWorld.telemetry` (its docstring lists the keys)."""
    momenta = body_momenta(scene)
    q = np.array(state["q"])
    ee, port = np.array(state["end_effector"]), np.array(state["docking_port"])
    pivots = list(scene.arm_pivots) + ([capture.joints[0]] if capture else [])
    grabbed = None
    if grab is not None:
        grabbed = {
            "body": grab.body,
            "goal": grab.goal,
            "point": (float(grab.mouse.position.x), float(grab.mouse.position.y)),
        }
    return {
        "state": state,
        "linear_momentum": {k: v.tolist() for k, v in momenta.linear.items()},
        "angular_momentum": momenta.angular,
        "inertia_total": momenta.inertia_total,
        "kinetic_energy": momenta.kinetic_energy,
        "combined_com": momenta.combined_com.tolist(),
        "post_capture_rate": {
            "predicted": momenta.angular["total"] / momenta.inertia_total,
            "at_capture": capture.predicted_rate if capture else None,
            "measured": state["target_velocity"][2] if capture else None,
        },
        "fuel": {"force": float(fuel[0]), "base_torque": float(fuel[1]), "joint_torque": float(fuel[2])},
        "effort": effort.tolist(),
        "status": status,
        "status_times": dict(record.status_times),
        "episode": record.as_dict(),
        "capture": None
        if capture is None
        else {"time": capture.time, "pin": capture.pin, "predicted_rate": capture.predicted_rate},
        "grab": grabbed,
        "docking_distance": float(np.linalg.norm(ee - port)),
        "joints_at_limit": (np.abs(q[3:]) >= P.JOINT_LIMIT - limit_tolerance).tolist(),
        "joint_separation": max(pivot_separation(j) for j in pivots),
        "contacts": list(contacts.events),
        "lab": lab,
    }
