"""The capture task itself: observation, reward (paper Eq. 5) and termination.

These functions take a batched physical state, so the analytic training model and the
pymunk twin share one definition of the task. State arguments (N = batch):

* ``q``, ``qd``: chaser generalised coordinates and rates (N, 6), see :mod:`sim.kinematics`;
* ``target_pose`` (N, 3) = (x_t, y_t, q_t) [m, m, rad] and ``target_vel`` (N, 3) [m/s, rad/s].

Outcomes are checked in the original's order: captured, off table, collided, timeout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sim import params as P
from sim.geometry import point_in_polygon, point_in_square, square_within_table, squares_intersect, wrap_angle
from sim.kinematics import (
    arm_points,
    docking_port,
    docking_port_velocity,
    end_effector_angle,
    end_effector_velocity,
)
from sim.momentum import angular_momentum


class Outcome(IntEnum):
    """How an episode ended (``RUNNING`` while it has not)."""

    RUNNING = 0
    CAPTURED = 1
    COLLIDED = 2
    OFF_TABLE = 3
    TIMEOUT = 4

    @property
    def label(self) -> str:
        return self.name.lower()


class Collision(IntEnum):
    """Which contact ended the episode (the first that applies, in the original's order)."""

    NONE = 0
    END_EFFECTOR_IN_TARGET = 1
    END_EFFECTOR_IN_CONE_WALL = 2
    CHASER_HITS_TARGET = 3
    ELBOW_IN_TARGET = 4


def observe(q: np.ndarray, qd: np.ndarray, target_pose: np.ndarray, target_vel: np.ndarray) -> np.ndarray:
    """The 16-D normalised observation (N, 16) float32, in :data:`sim.params.OBSERVATION_NAMES` order.

    Angles are wrapped to [0, 2 pi) before normalisation; nothing is clipped, so a
    velocity past its limit reads slightly beyond +/-1.
    """
    raw = np.concatenate(
        [
            q[:, 0:2],
            (q[:, 2:3] % (2 * math.pi)),
            qd[:, 0:3],
            q[:, 3:6],
            qd[:, 3:6],
            target_vel[:, 2:3],
            target_pose[:, 0:2] - q[:, 0:2],
            (target_pose[:, 2:3] - q[:, 2:3]) % (2 * math.pi),
        ],
        axis=1,
    )
    return ((raw - P.OBSERVATION_MEAN) / P.OBSERVATION_HALF_RANGE).astype(np.float32)


def state_from_observation(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Undo :func:`observe`: ``(q (N, 6), qd (N, 6), target_pose (N, 3), target_vel (N, 3))``
    from observations (N, 16), in SI units.

    ``q_c`` and ``q_t`` come back wrapped to [0, 2 pi) and [q_c, q_c + 2 pi), as observed. The
    target's linear velocity is not observed and comes back as zero (the target does not
    translate in the analytic model); its spin is.
    """
    raw = np.asarray(obs, dtype=float) * P.OBSERVATION_HALF_RANGE + P.OBSERVATION_MEAN
    q = np.concatenate([raw[:, 0:3], raw[:, 6:9]], axis=1)
    qd = np.concatenate([raw[:, 3:6], raw[:, 9:12]], axis=1)
    target_pose = raw[:, 0:3] + raw[:, 13:16]
    target_vel = np.zeros_like(target_pose)
    target_vel[:, 2] = raw[:, 12]
    return q, qd, target_pose, target_vel


def docking_angle_penalty(q: np.ndarray, target_pose: np.ndarray, variant: P.TaskVariant) -> np.ndarray:
    """The docking-angle term of Eq. 5 (before subtraction), (N,)."""
    alpha3 = end_effector_angle(q)
    if variant.docking_angle == "code":
        error = wrap_angle((target_pose[:, 2] - math.pi / 2) - alpha3)
        return P.DOCKING_ANGLE_WEIGHT * np.abs(np.sin(error / 2))
    return P.DOCKING_ANGLE_WEIGHT * np.abs(np.sin(alpha3 - math.pi / 2 - target_pose[:, 2] - math.pi / 2))


REWARD_TERMS = (
    "approach",
    "capture",
    "docking_angle",
    "ee_velocity",
    "ee_rate",
    "post_capture_spin",
    "joint_limit",
    "off_table",
    "collision",
)
"""The terms of Eq. 5 in the order of :attr:`StepResult.reward_terms`, signed as paid: the mid-way
(approach) bonus, the capture reward, the docking-angle, end-effector velocity and rate
penalties and the momentum (post-capture spin) penalty paid at capture, the joint-limit,
off-table and collision penalties. The step reward is their sum."""


@dataclass
class StepResult:
    """What the task says about a post-step state; every field is (N,).

    ``reward`` is the variant's Eq. 5 reward; ``outcome`` an :class:`Outcome` code;
    ``collision`` a :class:`Collision` code; ``midway_armed`` the updated mid-way flag;
    ``h_cmt`` [N m s] and ``post_capture_rate`` [rad/s] at this state; ``docking_distance``
    [m] from end-effector to port; ``capture_terms`` the docking terms (angle, velocity,
    rate, momentum penalties) of this state, shape (N, 4); ``reward_terms`` the signed terms
    of ``reward`` (N, len(:data:`REWARD_TERMS`)), whose sum it is.
    """

    reward: np.ndarray
    outcome: np.ndarray
    collision: np.ndarray
    midway_armed: np.ndarray
    h_cmt: np.ndarray
    post_capture_rate: np.ndarray
    docking_distance: np.ndarray
    capture_terms: np.ndarray
    reward_terms: np.ndarray


def capture_terms(q, qd, target_pose, target_vel, h, variant: P.TaskVariant) -> np.ndarray:
    """The four penalties of a capture, paper Eq. 5 (N, 4): the docking-angle term, the end-effector's
    speed relative to the port, its rate relative to the target's spin and |h_cmt| (``h`` (N,)
    [N m s]), each with its weight."""
    ee_rate = qd[:, 2] + qd[:, 3] + qd[:, 4] + qd[:, 5]
    relative_speed = np.linalg.norm(
        end_effector_velocity(q, qd) - docking_port_velocity(target_pose, target_vel), axis=-1
    )
    return np.stack(
        [
            docking_angle_penalty(q, target_pose, variant),
            P.EE_VELOCITY_WEIGHT * relative_speed,
            variant.ee_rate_weight * np.abs(ee_rate - target_vel[:, 2]),
            P.MOMENTUM_WEIGHT * np.abs(h),
        ],
        axis=1,
    )


def leaves_table(q: np.ndarray, variant: P.TaskVariant) -> np.ndarray:
    """The off-table test of ``variant`` (N,) bool: the code's whole-square test (plus too many base
    turns) or the paper's centre-of-mass test."""
    if variant.off_table == "square":
        return ~square_within_table(q[:, :3]) | (np.abs(q[:, 2]) > P.MAX_BASE_TURNS)
    return (q[:, 0] < 0) | (q[:, 0] > P.TABLE_X) | (q[:, 1] < 0) | (q[:, 1] > P.TABLE_Y)


def collision_kind(q: np.ndarray, target_pose: np.ndarray, ee: np.ndarray, elbow: np.ndarray) -> np.ndarray:
    """The first collision predicate that holds (N,) :class:`Collision` codes, in the original's
    order: end-effector in the target, in the cone walls, chaser square meeting the target's,
    elbow in the target; ``ee`` and ``elbow`` are the arm's points (N, 2) [m]."""
    return np.select(
        [
            point_in_square(ee, target_pose),
            point_in_polygon(ee, target_pose, P.FORBIDDEN_POLYGON),
            squares_intersect(q[:, :3], target_pose),
            point_in_square(elbow, target_pose),
        ],
        [
            Collision.END_EFFECTOR_IN_TARGET,
            Collision.END_EFFECTOR_IN_CONE_WALL,
            Collision.CHASER_HITS_TARGET,
            Collision.ELBOW_IN_TARGET,
        ],
        Collision.NONE,
    )


def evaluate(
    q: np.ndarray,
    qd: np.ndarray,
    target_pose: np.ndarray,
    target_vel: np.ndarray,
    joints_at_limit: np.ndarray,
    midway_armed: np.ndarray,
    steps_taken: np.ndarray,
    variant: P.TaskVariant,
    original_momentum_bugs: bool = False,
    max_steps: int = P.MAX_EPISODE_STEPS,
    target_scale: np.ndarray | None = None,
) -> StepResult:
    """Reward and termination of the state reached after a step.

    ``joints_at_limit`` (N,) counts the joints clamped (or held at a limit) this step;
    ``midway_armed`` (N,) bool says the +25 is still to be paid; ``steps_taken`` (N,) is the
    number of guidance steps done including this one; ``target_scale`` (N, 2) scales the
    target's mass and inertia in the momentum terms (:mod:`sim.realism`).
    """
    points = arm_points(q)
    ee, elbow = points["end_effector"], points["elbow"]
    port = docking_port(target_pose)
    distance = np.linalg.norm(ee - port, axis=-1)
    momentum = angular_momentum(q, qd, target_pose, target_vel, original_momentum_bugs, target_scale)
    h = momentum["total"]

    terms = capture_terms(q, qd, target_pose, target_vel, h, variant)
    captured = distance < P.DOCKING_RADIUS
    midway = midway_armed & (distance < P.MIDWAY_RADIUS)
    off_table = leaves_table(q, variant)
    collision = collision_kind(q, target_pose, ee, elbow)

    limit_count = joints_at_limit if variant.arm_limit == "per_joint" else (joints_at_limit > 0)
    reward_terms = np.column_stack(
        [
            np.where(midway, P.MIDWAY_REWARD, 0.0),
            np.where(captured, P.CAPTURE_REWARD, 0.0),
            -np.where(captured[:, None], terms, 0.0),
            -P.ARM_LIMIT_PENALTY * limit_count,
            -np.where(off_table, P.OFF_TABLE_PENALTY, 0.0),
            -np.where(collision != Collision.NONE, P.COLLISION_PENALTY, 0.0),
        ]
    )
    reward = reward_terms.sum(axis=1)
    outcome = np.select(
        [captured, off_table, collision != Collision.NONE, steps_taken >= max_steps],
        [Outcome.CAPTURED, Outcome.OFF_TABLE, Outcome.COLLIDED, Outcome.TIMEOUT],
        Outcome.RUNNING,
    )
    return StepResult(
        reward=reward,
        outcome=outcome,
        collision=np.where(outcome == Outcome.COLLIDED, collision, Collision.NONE),
        midway_armed=midway_armed & ~midway,
        h_cmt=h,
        post_capture_rate=h / momentum["inertia_total"],
        docking_distance=distance,
        capture_terms=terms,
        reward_terms=reward_terms,
    )


def start_is_infeasible(q: np.ndarray, target_pose: np.ndarray, reject_zone_starts: bool = True) -> np.ndarray:
    """The reset rejection test (N,): end-effector in the target or behind the cone walls,
    chaser and target squares intersecting, elbow in the target, chaser not wholly on the
    table; with ``reject_zone_starts`` also a start already inside the mid-way disc
    (which the original allowed ~0.1 % of the time, paying the bonus for nothing)."""
    points = arm_points(q)
    ee = points["end_effector"]
    bad = (
        point_in_square(ee, target_pose)
        | point_in_polygon(ee, target_pose, P.FORBIDDEN_POLYGON)
        | squares_intersect(q[:, :3], target_pose)
        | point_in_square(points["elbow"], target_pose)
        | ~square_within_table(q[:, :3])
    )
    if reject_zone_starts:
        bad |= np.linalg.norm(ee - docking_port(target_pose), axis=-1) < P.MIDWAY_RADIUS
    return bad
