"""A simple PD guidance on the generalised coordinates, for exercising the simulators.

It is not a task policy and is not part of the installed package: tests and benchmarks use it to fly the same closed loop in the
analytic model and the pymunk twin. It reads only the 16-D observation, so it runs in either
simulator unchanged, and returns desired accelerations within :data:`sim.params.ACTION_BOUNDS`:

``a = clip(qdd_goal + kp * wrap(q_goal - q) + kd * (qd_goal - qd))``.

Two goals: a fixed configuration (:meth:`PDGuidance.hold`), or the docked pose that follows
the spinning target (:meth:`PDGuidance.dock`): the chaser pose rigidly attached to the target
that puts the end-effector on the docking port, pointing into the cone, with the joints at 0.

Two reference starts go with it: :data:`FREE_FLIGHT_START` (joints well inside their limits,
far from the target) and :func:`approach_start` (on the docking axis, short of the docked pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim import params as P
from sim.geometry import wrap_angle
from sim.initial_conditions import InitialConditions
from sim.kinematics import end_effector, rotate
from sim.task import state_from_observation

DEFAULT_KP = np.array([0.1, 0.1, 0.2, 0.25, 0.25, 0.25])
"""Proportional gains [1/s^2] on (x_c, y_c, q_c, q1, q2, q3)."""
DEFAULT_KD = np.array([0.6, 0.6, 0.9, 1.0, 1.0, 1.0])
"""Derivative gains [1/s] (close to critical damping for DEFAULT_KP)."""
END_EFFECTOR_AT_ZERO = end_effector(np.zeros((1, 6)))[0]
"""The end-effector in the chaser frame with the joints at 0 [m]."""


def observed_state(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Undo the observation's normalisation for one observation (16,): ``(q (6,), qd (6,),
    target_pose (3,), target_spin)`` (see :func:`sim.task.state_from_observation`)."""
    q, qd, target_pose, target_vel = state_from_observation(np.asarray(obs)[None])
    return q[0], qd[0], target_pose[0], float(target_vel[0, 2])


def docked_goal(target_pose: np.ndarray, target_spin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The docked chaser state ``(q, qd, qdd)`` (each (6,)) for a target pose (3,) and spin
    [rad/s]: the chaser rides on the target's frame, so its centre circles the target's."""
    offset = rotate(np.array([target_pose[2]]), P.DOCKING_PORT + END_EFFECTOR_AT_ZERO)[0]
    position = target_pose[:2] + offset
    velocity = target_spin * np.array([-offset[1], offset[0]])
    q = np.array([position[0], position[1], target_pose[2] - math.pi, 0.0, 0.0, 0.0])
    qd = np.array([velocity[0], velocity[1], target_spin, 0.0, 0.0, 0.0])
    qdd = np.concatenate([-(target_spin**2) * offset, np.zeros(4)])
    return q, qd, qdd


@dataclass
class PDGuidance:
    """PD law from observation to action. ``goal`` (6,) holds a fixed configuration; ``None``
    tracks the docked pose of :func:`docked_goal`."""

    goal: np.ndarray | None = None
    kp: np.ndarray = field(default_factory=lambda: DEFAULT_KP.copy())
    kd: np.ndarray = field(default_factory=lambda: DEFAULT_KD.copy())

    @classmethod
    def hold(cls, goal: np.ndarray, **gains) -> PDGuidance:
        """Drive to and hold the configuration ``goal`` = (x_c, y_c, q_c, q1, q2, q3)."""
        return cls(np.asarray(goal, dtype=float), **gains)

    @classmethod
    def dock(cls, **gains) -> PDGuidance:
        """Track the docked pose of the spinning target."""
        return cls(None, **gains)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        q, qd, target_pose, spin = observed_state(obs)
        if self.goal is None:
            q_goal, qd_goal, qdd_goal = docked_goal(target_pose, spin)
        else:
            q_goal, qd_goal, qdd_goal = self.goal, np.zeros(6), np.zeros(6)
        error = q_goal - q
        error[2:] = wrap_angle(error[2:])
        return np.clip(qdd_goal + self.kp * error + self.kd * (qd_goal - qd), -P.ACTION_BOUNDS, P.ACTION_BOUNDS)


FREE_FLIGHT_START = InitialConditions.from_fields(
    x_c=1.17, y_c=1.2, q_c=0.3, q1=0.4, q2=-0.5, q3=0.3, x_t=2.33, y_t=1.2, q_t=0.5, qd_t=0.1
)
"""A start whose arm is well inside its limits and far from the target: the analytic model's
joint clamp and its missing arm-target contacts stay out of play."""
INTERNAL_TORQUE_START = InitialConditions(
    q=FREE_FLIGHT_START.q,
    target_pose=FREE_FLIGHT_START.target_pose,
    target_spin=0.15,
    qd=np.array([[0.02, -0.01, 0.05, 0.1, -0.1, 0.05]]),
)
"""The free-flight start, moving: the reference case of momentum conservation under joint torques."""


def internal_joint_torques(t: float) -> list[float]:
    """A smooth joint-motor schedule with no base force or torque [N, N m], at time ``t`` [s]."""
    return [0, 0, 0, 0.002 * math.sin(0.7 * t), -0.0015 * math.cos(0.5 * t), 5e-5 * math.sin(1.3 * t)]


def internal_torque_drift(world, seconds: float = 60.0) -> dict[str, float]:
    """Fly :data:`INTERNAL_TORQUE_START` in a twin ``world`` under :func:`internal_joint_torques`.

    Returns the largest relative drifts of the total linear momentum (``linear``) and of the
    angular momentum about the combined centre of mass (``angular``), the largest joint
    separation [m] and the time flown [s].
    """

    def momenta():
        tel = world.telemetry()
        return np.array(tel["linear_momentum"]["total"]), tel["angular_momentum"]["total"], tel["joint_separation"]

    world.reset(INTERNAL_TORQUE_START)
    p0, h0, _ = momenta()
    drift = {"linear": 0.0, "angular": 0.0, "separation": 0.0}
    for k in range(round(seconds / P.CONTROL_DT)):
        world.hold_effort(internal_joint_torques(k * P.CONTROL_DT))
        world.advance(P.CONTROL_DT)
        p, h, separation = momenta()
        drift["linear"] = max(drift["linear"], float(np.linalg.norm(p - p0) / np.linalg.norm(p0)))
        drift["angular"] = max(drift["angular"], abs(h - h0) / abs(h0))
        drift["separation"] = max(drift["separation"], separation)
    return dict(drift, time=world.time, initial_angular=h0)


DOCKING_TARGET_POSE = np.array([2.33, 1.2, 1.69])
"""A target pose (x, y, q_t) whose cone faces the chaser's side of the table [m, m, rad]."""
APPROACH_ARM_OFFSET = np.array([0.0, 0.0, 0.1, 0.2, -0.2, 0.1])
"""Offset of a guided approach's start from the docked configuration [rad]."""


def approach_start(
    spin: float, back_off: float, speed: float = 0.0, target_pose: np.ndarray = DOCKING_TARGET_POSE
) -> InitialConditions:
    """The chaser on the docking axis, ``back_off`` [m] short of the docked pose for a target
    spinning at ``spin`` [rad/s]. With ``speed`` = 0 the arm starts bent by
    :data:`APPROACH_ARM_OFFSET` (for guided runs); with ``speed`` > 0 [m/s] the arm is straight
    and the chaser coasts towards the port."""
    q_goal, _, _ = docked_goal(target_pose, spin)
    axis = q_goal[:2] - target_pose[:2]
    axis = axis / np.linalg.norm(axis)
    q = q_goal.copy()
    q[:2] += back_off * axis
    qd = np.zeros(6)
    if speed > 0.0:
        qd[:2] = -speed * axis
    else:
        q += APPROACH_ARM_OFFSET
    return InitialConditions(q=q, target_pose=target_pose, target_spin=spin, qd=qd)
