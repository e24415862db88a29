"""``classical``: a model-based capture-then-detumble guidance, written from textbook control.

No learning: every number below is a geometric fact of the system, a limit of
:mod:`sim.params`, or a gain. The guidance reads the full state back from the 16-D observation
(:func:`sim.task.state_from_observation`) and outputs the same six desired accelerations as the
learned policy, within :data:`sim.params.ACTION_BOUNDS`, at 5 Hz, through the same feed-forward
controller (:mod:`sim.controller`). Every step is vectorised over a batch of N environments.

Approach (``policy(obs)``), in four coupled parts
--------------------------------------------------
1. **Capture windows** (computed once, :func:`capture_windows`). With the base on a stand-off
   circle of radius :data:`STATION_RADIUS` about the target, the arm can reach along the docking
   cone's axis (from :data:`READY_STANDOFF` out to :data:`CAPTURE_STANDOFF` from the port) with
   every joint inside +/-90 deg only when the base sits in a window of polar angle ``delta``
   measured from the cone's axis; the window depends on the elbow's sign (the shoulder sits off
   the base's centre line). Closed-form inverse kinematics over a grid gives both windows.
2. **Stand-off and phasing** (base translation). The base keeps the stand-off radius and moves
   round the circle so that the spinning port's window comes to it: a time-optimal ("square
   root") braking law in the relative angle, towards the nearest window edge when the base can
   co-rotate with the target (|spin| <= max base speed / radius), otherwise towards a point just
   before the edge the port will enter by, arriving co-rotating at full speed so the port slips
   through the window slowly. The window is the one of the arm's elbow sign: the elbow never
   flips (that would swing the straightened arm through the space round the base). The radius
   follows the elbow's bend at the capture pose, and the base backs off while it is still turning.
3. **Base attitude**: the attitude that leaves the arm the most joint margin for the whole final
   approach from the stand-off point (grid over the attitude, parabolic refinement), tracked with
   the rotation of the frame the arm works in as feed-forward.
4. **End-effector** (inverse differential kinematics). Far from the target, the arm is shaped
   in joint space towards the inverse-kinematics posture of the ready pose. Near it, a damped
   least-squares resolved-rate law on the arm Jacobian (:func:`sim.kinematics.link_jacobians`),
   which skips joints at their limits, drives the end-effector to a goal that never crosses the
   target: round a safe circle until it is in the approach corridor (a funnel about the cone's
   axis), then along the axis onto the port, advancing only while aligned (lateral offset and
   heading within tolerance) and matching the port's velocity and spin (feed-forward). The
   heading has a light weight in the task (:data:`HEADING_LENGTH`): the wrist's 0.0002 N m motor
   cannot hold a stiff heading loop, and fighting it swings the arm. The elbow is kept bent
   (:data:`MIN_BEND`). Capture is the task's: the end-effector within
   :data:`sim.params.DOCKING_RADIUS` of the port.

Detumble (``policy.post_capture(obs)``)
---------------------------------------
After the pin (pymunk twin), the chaser, its locked arm and the target are one rigid body. The
detumble law reads that body's centre-of-mass velocity and spin from the observation (the target
moves rigidly with the base) and commands a base force and torque within
:data:`sim.params.EFFORT_LIMITS`: ``F = -M v / T_v`` per axis, and the torque about the combined
centre of mass ``-I w / T_w`` (both T = :data:`DETUMBLE_TIME`), produced by the base torque
together with the force's moment; rotation has priority (the force is scaled down when the base
torque cannot cancel its moment).

Fuel and rest are defined in :mod:`sim.params` (:data:`~sim.params.THRUSTER_LEVER_ARM`,
:data:`~sim.params.REST_ANGULAR_RATE`, :data:`~sim.params.REST_LINEAR_SPEED`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policies.base import Policy
from sim import params as P
from sim.geometry import CONE_AXIS, CONE_AXIS_ANGLE, wrap_angle
from sim.kinematics import POINT_LEVERS, end_effector, end_effector_angle, link_jacobians, rotate
from sim.momentum import angular_momentum, combined_centre_of_mass, linear_momentum, true_masses
from sim.task import state_from_observation

# ----------------------------------------------------------------------------- geometry
AXIS_NORMAL = np.array([-CONE_AXIS[1], CONE_AXIS[0]])

STATION_RADIUS = 0.875
"""Stand-off radius of the base about the target's centre [m]: the circle stays on the table."""
READY_STANDOFF = 0.16
"""Where the final approach starts: this far out along the axis from the port [m]."""
CAPTURE_STANDOFF = 0.03
"""Innermost point of the final approach used in the reachability analysis [m]."""
SAFE_RADIUS = 0.40
"""Outside the corridor the end-effector stays this far from the target's centre [m] (cone mouth: 0.30 m)."""
WINDOW_MARGIN = math.radians(8.0)
"""Joint margin to +/-90 deg that defines a capture window [rad]."""

# ----------------------------------------------------------------------------- gains and limits
BASE_SPEED = 0.099
"""Base speed command limit [m/s] (the controller's gate is at 0.1)."""
BASE_POLAR_ACCEL = 0.015
"""Polar angular acceleration the phasing plans with [rad/s^2] (about 0.014 m/s^2 at the station)."""
K_RADIAL = 0.3
"""Radial speed per metre of radius error [1/s]."""
K_PHASE = 0.5
"""Polar rate per radian near the phasing goal [1/s]."""
K_BASE_VELOCITY = 1.0
"""Base acceleration per m/s of velocity error [1/s]."""
RETREAT = 0.15
"""Extra stand-off while the base attitude is far from its goal [m]."""
ATTITUDE_READY = math.radians(30.0)
"""Attitude error at which the full retreat applies [rad]."""
BEND_NOMINAL = math.radians(50.0)
"""Elbow bend the base's radius adapts to at capture [rad]."""
K_BEND = 0.2
"""Stand-off change per radian of elbow-bend error [m/rad]."""
ENTRY_MARGIN = math.radians(8.0)
"""Co-rotating port: the base stops this far inside the window's nearest edge [rad]."""
PRE_ENTRY = math.radians(5.0)
"""Slipping port: the base arrives co-rotating this far before the entry edge [rad]."""
EXIT_MARGIN = math.radians(5.0)
"""Slipping port: it is still followed this far past the exit edge [rad]."""
TABLE_MARGIN = 0.03
"""Clearance kept between the base's square and the table's edge [m]."""
K_TABLE = 0.5
"""Largest outward base speed per metre of clearance left [1/s]."""

RATE_FRACTION = 0.8
"""Commanded rates stay within this fraction of the controller's velocity gate."""
K_ATTITUDE = 0.25
"""Base rate per radian of attitude error [1/s]."""
ATTITUDE_GRID = np.radians(np.arange(-180.0, 180.0, 5.0))
"""Attitude offsets searched for the best base attitude [rad]."""
JOINT_SOFT_LIMIT = math.radians(80.0)
"""Joint angle scale of the attitude cost and limit of the posture [rad]."""
W_BASE_TURN = 0.3
"""Attitude cost of a half turn of the base (in units of the joint cost)."""
K_POSTURE = 0.5
"""Joint rate per radian of posture error [1/s]."""
NEAR_RADIUS = 0.55
"""Within this distance of the target's centre the end-effector task has full weight [m]..."""
BLEND_WIDTH = 0.15
"""... fading out over this band [m], beyond which only the posture drives the arm."""
HEADING_LENGTH = 0.05
"""Length that weighs the heading against position in the end-effector task [m/rad]."""
K_EE = 1.0
"""End-effector speed per metre of position error [1/s]..."""
EE_SPEED = 0.06
"""... up to this speed [m/s] (plus the goal's own velocity)."""
K_HEADING = 1.0
"""End-effector rate per radian of heading error [1/s]."""
DAMPING = 0.05
"""Damping of the least-squares inverse [m]."""
LIMIT_BAND = math.radians(5.0)
"""A joint this close to +/-90 deg stops moving outwards [rad]..."""
MIN_BEND = math.radians(45.0)
"""... and the elbow is kept bent at least this much [rad]: a straight elbow is a singularity, and
past it the elbow would flip and the arm swing through the space round the base."""
K_LIMIT = 0.5
"""Inward joint rate per radian at a limit [1/s]."""
K_JOINT_VELOCITY = 2.0
"""Joint acceleration per rad/s of rate error [1/s]."""

ARC_STEP = math.radians(20.0)
"""Outside the corridor the goal leads the end-effector round the safe circle by this angle [rad]."""
FUNNEL_WIDTH = 0.03
FUNNEL_SLOPE = 0.6
FUNNEL_LENGTH = 0.5
"""The corridor: |lateral| < FUNNEL_WIDTH + FUNNEL_SLOPE * s, 0 < s < FUNNEL_LENGTH [m], s along the axis."""
CARROT = 0.03
"""While aligned the goal leads the end-effector along the axis by this much [m] (about 3 cm/s)."""
LATERAL_TOLERANCE = 0.01
LATERAL_SLOPE = 0.15
"""Aligned: lateral offset below LATERAL_TOLERANCE + LATERAL_SLOPE * s [m] ..."""
HEADING_TOLERANCE = math.radians(15.0)
"""... and heading error below this [rad]. Twice that holds; four times that backs off."""
REACH_MARGIN = math.radians(3.0)
"""The final approach needs the capture pose reachable with this joint margin [rad] ..."""
WINDOW_OVERRUN = math.radians(30.0)
"""... and the base at most this far outside the window [rad]."""

DETUMBLE_TIME = 0.6
"""Time constant of the detumble law for both spin and drift [s]."""
DETUMBLE_FRACTION = 0.9
"""Share of the base's effort limits the detumble law uses."""

_L1, _L2, _L3 = P.LINK_LENGTH
_MAX_STRETCH = math.cos(math.radians(10.0))


# ----------------------------------------------------------------------------- kinematics
def arm_ik(base_xy, q_c, ee, ee_angle, elbow):
    """Closed-form inverse kinematics of the planar 3-link arm.

    ``base_xy`` (..., 2) and ``q_c`` (...) place the base [m, rad]; ``ee`` (..., 2) and
    ``ee_angle`` (...) are the end-effector's position and pointing angle [m, rad]; ``elbow``
    (...) is +1 or -1, the sign of q2. Shapes broadcast. Returns joints (..., 3) [rad] and
    whether the wrist is within reach (...); out of reach, the elbow is bent by at least 10 deg
    and the arm points at the wrist.
    """
    shoulder = base_xy + P.SHOULDER_DISTANCE * np.stack(
        [np.cos(q_c + P.SHOULDER_ANGLE), np.sin(q_c + P.SHOULDER_ANGLE)], -1
    )
    wrist = ee - _L3 * np.stack([np.cos(ee_angle), np.sin(ee_angle)], -1)
    d = wrist - shoulder
    c2 = (d[..., 0] ** 2 + d[..., 1] ** 2 - _L1**2 - _L2**2) / (2 * _L1 * _L2)
    reach = (c2 >= -1.0) & (c2 <= 1.0)
    q2 = elbow * np.arccos(np.clip(c2, -1.0, _MAX_STRETCH))
    a1 = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(_L2 * np.sin(q2), _L1 + _L2 * np.cos(q2))
    q1 = wrap_angle(a1 - q_c - math.pi / 2)
    q3 = wrap_angle(ee_angle - a1 - q2)
    return np.stack([q1, q2, q3], -1), reach


def _approach_pose(target_pose: np.ndarray, standoff: float) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position (N, 2) and heading (N,) ``standoff`` [m] out along the cone's axis."""
    position = target_pose[:, :2] + rotate(target_pose[:, 2], P.DOCKING_PORT + standoff * CONE_AXIS)
    return position, target_pose[:, 2] + CONE_AXIS_ANGLE + math.pi


def capture_windows(
    radius: float = STATION_RADIUS, step: float = math.radians(2.0)
) -> dict[float, tuple[float, float]]:
    """For each elbow sign (+1.0, -1.0): the window ``(lo, hi)`` of the base's polar angle about
    the target, measured from the cone's axis [rad], round the angle with the most joint margin,
    where from one base pose at ``radius`` [m] (its attitude searched) the arm reaches both ends
    of the final approach with every joint at least :data:`WINDOW_MARGIN` inside its limit."""
    deltas = np.arange(-math.pi, math.pi, step)
    attitudes = np.arange(-math.pi, math.pi, step)
    target = np.zeros((1, 3))
    target[0, 2] = -CONE_AXIS_ANGLE  # the axis points along +x
    base = radius * np.stack([np.cos(deltas), np.sin(deltas)], -1)[:, None, :]
    windows = {}
    for elbow in (1.0, -1.0):
        margins = []
        for standoff in (CAPTURE_STANDOFF, READY_STANDOFF):
            ee, heading = _approach_pose(target, standoff)
            joints, reach = arm_ik(base, attitudes[None, :], ee[0], heading[0], elbow)
            margins.append(np.where(reach, P.JOINT_LIMIT - np.abs(joints).max(-1), -1.0))
        margin = np.minimum(*margins).max(axis=1)
        k = int(np.argmax(margin))
        lo, hi = k, k
        while margin[(lo - 1) % len(margin)] >= WINDOW_MARGIN and k - lo < len(margin):
            lo -= 1
        while margin[(hi + 1) % len(margin)] >= WINDOW_MARGIN and hi - k < len(margin):
            hi += 1
        windows[elbow] = (float(deltas[k] + (lo - k) * step), float(deltas[k] + (hi - k) * step))
    return windows


WINDOWS = capture_windows()
"""The capture windows at :data:`STATION_RADIUS`, by elbow sign (see :func:`capture_windows`)."""


def _corridor_coordinates(ee: np.ndarray, target_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end-effector's offsets (N,) from the port along and across the cone's axis [m]."""
    rel = rotate(-target_pose[:, 2], ee - target_pose[:, :2]) - P.DOCKING_PORT
    return rel @ CONE_AXIS, rel @ AXIS_NORMAL


def _in_corridor(axial: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """Inside the approach corridor (the funnel about the cone's axis)."""
    return (axial > 0.0) & (axial < FUNNEL_LENGTH) & (np.abs(lateral) < FUNNEL_WIDTH + FUNNEL_SLOPE * axial)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], -1)


def _cap(v, limit):
    """Scale rows of v (..., 2) down to norm ``limit``."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, limit / np.maximum(norm, 1e-12))


def _dls(jac, v, w=None):
    """Damped least squares: argmin |W^1/2 (J x - v)|^2 + DAMPING^2 |x|^2, batched; jac (N, m, k), v (N, m)."""
    jt = jac.transpose(0, 2, 1) if w is None else jac.transpose(0, 2, 1) * w[:, None, :]
    k = jac.shape[2]
    return np.linalg.solve(jt @ jac + DAMPING**2 * np.eye(k), jt @ v[..., None])[..., 0]


def check_observation(obs) -> np.ndarray:
    """``obs`` as a float array (N, 16), or ValueError naming the first bad value."""
    a = np.asarray(obs, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(P.OBSERVATION_NAMES):
        raise ValueError(f"observations must have shape (N, {len(P.OBSERVATION_NAMES)}), got {a.shape}")
    if not np.isfinite(a).all():
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"observation[{i}, {j}] ({P.OBSERVATION_NAMES[j]}) = {a[i, j]} is not finite")
    return a


# ----------------------------------------------------------------------------- the guidance
@dataclass
class Plan:
    """Per-environment quantities of one guidance step (each (N,) unless noted), for inspection.

    ``elbow`` the chosen elbow sign; ``delta`` the base's polar angle from the cone's axis [rad];
    ``in_window``; ``in_corridor``; ``aligned`` (the final approach may advance); ``axial``,
    ``lateral`` the end-effector's offsets from the port along and across the axis [m];
    ``heading_error`` [rad]; ``attitude_goal`` the base attitude goal [rad].
    """

    elbow: np.ndarray
    delta: np.ndarray
    in_window: np.ndarray
    in_corridor: np.ndarray
    aligned: np.ndarray
    axial: np.ndarray
    lateral: np.ndarray
    heading_error: np.ndarray
    attitude_goal: np.ndarray


def _geometry(q, qd, target_pose, target_vel) -> dict:
    """Where the chaser stands about the target (each (N,) or (N, 2)): the target spin ``spin``, its
    centre ``r_t``, the base's distance ``rho``, direction ``e_r`` and polar rate ``beta_rate`` about
    it, its angle ``delta`` from the docking axis, the stand-off point ``station``, the end-effector
    point ``p_e``, heading ``phi_e`` and distance ``r_ee`` from the target, and the elbow sign."""
    spin = target_vel[:, 2]
    r_t = target_pose[:, :2]
    offset = q[:, :2] - r_t
    rho = np.hypot(offset[:, 0], offset[:, 1])
    e_r = offset / rho[:, None]
    beta = np.arctan2(offset[:, 1], offset[:, 0])
    beta_rate = _cross(offset, qd[:, :2]) / rho**2
    delta = wrap_angle(beta - (target_pose[:, 2] + CONE_AXIS_ANGLE))
    p_e = end_effector(q)
    return {
        "spin": spin,
        "r_t": r_t,
        "rho": rho,
        "e_r": e_r,
        "beta_rate": beta_rate,
        "delta": delta,
        "station": r_t + STATION_RADIUS * e_r,
        "p_e": p_e,
        "phi_e": end_effector_angle(q),
        "r_ee": np.linalg.norm(p_e - r_t, axis=1),
        "elbow": np.where(q[:, 4] >= 0.0, 1.0, -1.0),
    }


def _working_frame(q, target_pose, geo, phase) -> dict:
    """The frame the arm works in: the real target attitude inside the window or once engaged in
    its corridor, else one turned to the window's edge, where the end-effector waits. The final
    approach may go on while the capture pose is reachable and the base is not too far out of the
    window. Returns ``in_window``, the capture pose's joints ``j_cap`` and reach ``reach_cap``,
    the frame's rate ``frame_rate`` [rad/s] and its pose ``virtual`` (N, 3)."""
    delta, spin, r_t = geo["delta"], geo["spin"], geo["r_t"]
    delta_v = np.clip(delta, phase["lo"], phase["hi"])
    in_window = delta == delta_v
    capture_pose, capture_heading = _approach_pose(target_pose, CAPTURE_STANDOFF)
    j_cap, reach_cap = arm_ik(q[:, :2], q[:, 2], capture_pose, capture_heading, geo["elbow"])
    reachable = reach_cap & (np.abs(j_cap).max(-1) < P.JOINT_LIMIT - REACH_MARGIN)
    reachable &= np.abs(delta - delta_v) < WINDOW_OVERRUN
    axial, lateral = _corridor_coordinates(geo["p_e"], target_pose)
    engaged = reachable & _in_corridor(axial, lateral)
    real = in_window | engaged
    q_tv = np.where(real, target_pose[:, 2], target_pose[:, 2] + (delta - delta_v))
    return {
        "in_window": in_window,
        "j_cap": j_cap,
        "reach_cap": reach_cap,
        "reachable": reachable,
        "frame_rate": np.where(real, spin, geo["beta_rate"]),
        "virtual": np.stack([r_t[:, 0], r_t[:, 1], q_tv], 1),
    }


def _end_effector_goal(geo, frame) -> dict:
    """The end-effector's goal in the working frame: along the docking corridor when in it (a
    carrot that advances as the alignment improves), else round the target on a safe arc to the
    ready point. Returns the corridor coordinates ``axial``, ``lateral`` [m], ``heading_error``
    [rad], ``in_corridor``, ``misalignment`` (inf where the capture pose is out of reach), the goal
    ``point`` (N, 2) [m] and its ``velocity`` (N, 2) [m/s]."""
    p_e, r_t, virtual = geo["p_e"], geo["r_t"], frame["virtual"]
    q_tv = virtual[:, 2]
    p_body = rotate(-q_tv, p_e - r_t)
    axial, lateral = _corridor_coordinates(p_e, virtual)
    heading_error = wrap_angle(q_tv + CONE_AXIS_ANGLE + math.pi - geo["phi_e"])
    in_corridor = _in_corridor(axial, lateral)
    tolerance = LATERAL_TOLERANCE + LATERAL_SLOPE * np.maximum(axial, 0.0)
    misalignment = np.maximum(np.abs(lateral) / tolerance, np.abs(heading_error) / HEADING_TOLERANCE)
    misalignment = np.where(frame["reachable"], misalignment, np.inf)
    advance = CARROT * np.clip(2.0 - misalignment, 0.0, 1.0)
    floor = READY_STANDOFF * np.clip(misalignment - 3.0, 0.0, 1.0)
    s_goal = np.clip(axial - advance, floor, READY_STANDOFF)
    corridor_goal = P.DOCKING_PORT + s_goal[:, None] * CONE_AXIS
    ready = P.DOCKING_PORT + READY_STANDOFF * CONE_AXIS
    theta = np.arctan2(p_body[:, 1], p_body[:, 0])
    turn = wrap_angle(math.atan2(ready[1], ready[0]) - theta)
    arc_radius = max(SAFE_RADIUS, float(np.linalg.norm(ready)))
    theta_goal = theta + np.clip(turn, -ARC_STEP, ARC_STEP)
    arc_goal = np.where(
        (np.abs(turn) <= ARC_STEP)[:, None],
        ready,
        arc_radius * np.stack([np.cos(theta_goal), np.sin(theta_goal)], 1),
    )
    goal_rel = rotate(q_tv, np.where(in_corridor[:, None], corridor_goal, arc_goal))
    return {
        "axial": axial,
        "lateral": lateral,
        "heading_error": heading_error,
        "in_corridor": in_corridor,
        "misalignment": misalignment,
        "point": r_t + goal_rel,
        "velocity": frame["frame_rate"][:, None] * _perp(goal_rel),
    }


def _translation_command(q, qd, geo, phase, frame) -> np.ndarray:
    """Desired base accelerations (N, 2) [m/s^2]: the stand-off radius (adapted to the arm's bend),
    the phasing round the target and the table's edges."""
    rho, e_r, r_ee = geo["rho"], geo["e_r"], geo["r_ee"]
    j_cap = frame["j_cap"]
    misturn = np.clip(np.abs(wrap_angle(phase["attitude"] - q[:, 2])) / ATTITUDE_READY, 0.0, 1.0)
    bend_error = np.where(frame["reach_cap"] & (r_ee < NEAR_RADIUS), np.abs(j_cap[:, 1]) - BEND_NOMINAL, 0.0)
    rho_goal = STATION_RADIUS + RETREAT * misturn + K_BEND * np.clip(bend_error, -0.5, 0.5)
    v_r = np.clip(K_RADIAL * (rho_goal - rho), -BASE_SPEED, BASE_SPEED)
    v_t = np.clip(phase["polar_rate"] * rho, -BASE_SPEED, BASE_SPEED)
    v_cmd = _cap(v_r[:, None] * e_r + v_t[:, None] * _perp(e_r), BASE_SPEED)
    extent = P.PLATFORM_HALF_SIDE * math.sqrt(2.0) + TABLE_MARGIN
    room_low = np.maximum(q[:, :2] - extent, 0.0)
    room_high = np.maximum(np.array([P.TABLE_X, P.TABLE_Y]) - q[:, :2] - extent, 0.0)
    v_cmd = np.clip(v_cmd, -K_TABLE * room_low, K_TABLE * room_high)
    return -(v_t**2 / rho)[:, None] * e_r + K_BASE_VELOCITY * (v_cmd - qd[:, :2])


class ClassicalGuidance(Policy):
    """The classical capture-then-detumble guidance (see the module docstring).

    ``guidance(obs (N, 16))`` -> actions (N, 6) [m/s^2, rad/s^2] within the bounds;
    ``guidance.post_capture(obs (N, 16))`` -> base effort (N, 3) = [F_x, F_y, tau_c] [N, N m]
    within :data:`sim.params.EFFORT_LIMITS`. NaN, infinite or misshapen observations raise
    ``ValueError``. Stateless: each step depends on the observation alone.
    """

    name = "classical"

    def __call__(self, obs) -> np.ndarray:
        return self.plan(obs)[0]

    # ------------------------------------------------------------------ approach
    def plan(self, obs) -> tuple[np.ndarray, Plan]:
        """Actions (N, 6) and the :class:`Plan` behind them."""
        q, qd, target_pose, target_vel = state_from_observation(check_observation(obs))
        geo = _geometry(q, qd, target_pose, target_vel)
        phase = self._phasing(
            geo["elbow"], q, target_pose, geo["spin"], geo["delta"], geo["rho"], geo["beta_rate"], geo["station"]
        )
        frame = _working_frame(q, target_pose, geo, phase)
        goal = _end_effector_goal(geo, frame)
        a_rot = self._rotation_command(q, qd, geo, phase, frame, goal)
        a_xy = _translation_command(q, qd, geo, phase, frame)
        action = np.clip(np.concatenate([a_xy, a_rot], 1), -P.ACTION_BOUNDS, P.ACTION_BOUNDS)
        plan = Plan(
            elbow=geo["elbow"],
            delta=geo["delta"],
            in_window=frame["in_window"],
            in_corridor=goal["in_corridor"],
            aligned=goal["misalignment"] <= 1.0,
            axial=goal["axial"],
            lateral=goal["lateral"],
            heading_error=goal["heading_error"],
            attitude_goal=phase["attitude"],
        )
        return action, plan

    def _rotation_command(self, q, qd, geo, phase, frame, goal) -> np.ndarray:
        """Desired accelerations (N, 4) of the base attitude and the three joints [rad/s^2]: the base
        attitude towards its goal with the working frame's rotation as feed-forward; the arm in its
        posture far away, limit-aware resolved rate near the target."""
        n = len(q)
        rate_c = RATE_FRACTION * P.VELOCITY_LIMITS[2]
        qd_c = np.clip(frame["frame_rate"] + K_ATTITUDE * wrap_angle(phase["attitude"] - q[:, 2]), -rate_c, rate_c)
        elbow, r_ee, p_e = geo["elbow"], geo["r_ee"], geo["p_e"]
        ready_pose, ready_heading = _approach_pose(frame["virtual"], READY_STANDOFF)
        posture, _ = arm_ik(geo["station"], phase["attitude"], ready_pose, ready_heading, elbow)
        qd_posture = K_POSTURE * (np.clip(posture, -JOINT_SOFT_LIMIT, JOINT_SOFT_LIMIT) - q[:, 3:6])
        jv, _ = link_jacobians(q, POINT_LEVERS["end_effector"][None])
        jac = np.concatenate([jv[:, 0, :, 2:6], np.ones((n, 1, 4))], 1)  # (x, y, heading) by (q_c, q1, q2, q3)
        v_task = np.concatenate(
            [
                goal["velocity"] + _cap(K_EE * (goal["point"] - p_e), EE_SPEED) - qd[:, :2],
                (frame["frame_rate"] + K_HEADING * goal["heading_error"])[:, None],
            ],
            1,
        )
        v_task = v_task - jac[:, :, 0] * qd[:, 2:3]
        qd_arm = self._resolved_rate(q, jac[:, :, 1:], v_task, r_ee, elbow)
        far = np.clip((r_ee - NEAR_RADIUS - BLEND_WIDTH) / BLEND_WIDTH, 0.0, 1.0)
        far = far[:, None]
        qd_arm = far * qd_posture + (1 - far) * qd_arm
        rate_arm = RATE_FRACTION * P.VELOCITY_LIMITS[3:]
        qd_arm = qd_arm * np.minimum(1.0, np.min(rate_arm / np.maximum(np.abs(qd_arm), 1e-12), axis=1, keepdims=True))
        # the elbow keeps its sign: below the minimum bend it is driven back, whatever the mode
        bend = elbow * q[:, 4]
        qd_arm[:, 1] = np.where(
            bend < MIN_BEND, elbow * np.maximum(elbow * qd_arm[:, 1], K_LIMIT * (MIN_BEND - bend)), qd_arm[:, 1]
        )
        return K_JOINT_VELOCITY * (np.concatenate([qd_c[:, None], qd_arm], 1) - qd[:, 2:6])

    @staticmethod
    def _phasing(elbow, q, target_pose, spin, delta, rho, beta_rate, station) -> dict:
        """The window of each environment's elbow sign ``elbow`` (N,), the phasing command towards
        it and the base attitude goal (each (N,))."""
        n = len(q)
        lo = np.where(elbow > 0, WINDOWS[1.0][0], WINDOWS[-1.0][0])
        hi = np.where(elbow > 0, WINDOWS[1.0][1], WINDOWS[-1.0][1])
        omega_max = BASE_SPEED / rho
        omega_f = np.clip(spin, -omega_max, omega_max)
        slip = spin - omega_f
        slipping = np.abs(slip) > 1e-9
        sign = np.sign(slip)
        entry, exit_ = np.where(sign > 0, hi, lo), np.where(sign > 0, lo, hi)
        pre = entry + sign * PRE_ENTRY

        def phase_time(e):
            closing = omega_max - np.sign(e) * spin
            ok = (closing > 1e-6) & (np.sign(e) * slip <= 0)
            reverse = np.abs(np.sign(e) * omega_max - beta_rate) / BASE_POLAR_ACCEL
            return np.where(ok, np.abs(e) / np.maximum(closing, 1e-6) + 0.5 * reverse, np.inf)

        best_time, e_goal = np.full(n, np.inf), np.zeros(n)
        for edge, use in ((lo + ENTRY_MARGIN, ~slipping), (hi - ENTRY_MARGIN, ~slipping), (pre, slipping)):
            e0 = wrap_angle(edge - delta)
            for e in (e0, e0 - 2 * math.pi * np.sign(e0)):
                t = np.where(use, phase_time(e), np.inf)
                better = t < best_time
                best_time, e_goal = np.where(better, t, best_time), np.where(better, e, e_goal)
        brake = np.minimum(
            np.sqrt(slip**2 + 2 * BASE_POLAR_ACCEL * np.abs(e_goal)), np.abs(slip) + K_PHASE * np.abs(e_goal)
        )
        polar_rate = spin + np.sign(e_goal) * brake
        inner = ~slipping & (delta > lo + ENTRY_MARGIN) & (delta < hi - ENTRY_MARGIN)
        passing = slipping & (sign * wrap_angle(pre - delta) >= 0) & (sign * wrap_angle(delta - exit_) >= -EXIT_MARGIN)
        holding = inner | passing
        polar_rate = np.where(holding, omega_f, polar_rate)
        phase = np.where(holding, 0.0, best_time)

        # the attitude with the most joint margin for the whole final approach from the stand-off point
        delta_v = np.clip(delta, lo, hi)
        virtual = target_pose.copy()
        virtual[:, 2] += delta - delta_v
        attitudes = q[:, 2:3] + ATTITUDE_GRID
        cost = W_BASE_TURN * np.abs(ATTITUDE_GRID) / math.pi
        for standoff in (READY_STANDOFF, CAPTURE_STANDOFF):
            pose, heading = _approach_pose(virtual, standoff)
            joints, reach = arm_ik(station[:, None], attitudes, pose[:, None], heading[:, None], elbow[:, None])
            cost = cost + np.where(reach, ((np.abs(joints) / JOINT_SOFT_LIMIT) ** 4).sum(-1), 1e3)
        k = np.argmin(cost, axis=1)
        rows, size = np.arange(n), len(ATTITUDE_GRID)
        c0, cm, cp = cost[rows, k], cost[rows, (k - 1) % size], cost[rows, (k + 1) % size]
        curvature = cm - 2 * c0 + cp
        shift = np.where(curvature > 1e-12, 0.5 * (cm - cp) / np.maximum(curvature, 1e-12), 0.0)
        attitude = attitudes[rows, k] + np.clip(shift, -0.5, 0.5) * (ATTITUDE_GRID[1] - ATTITUDE_GRID[0])
        return {"lo": lo, "hi": hi, "phase_time": phase, "polar_rate": polar_rate, "attitude": attitude}

    @staticmethod
    def _resolved_rate(q, jac, v_task, r_ee, elbow) -> np.ndarray:
        """Joint rates (N, 3) for the end-effector task ``v_task`` (N, 3) = (v_x, v_y, heading
        rate) with the arm Jacobian ``jac`` (N, 3, 3); a joint at a limit (or the elbow near
        straight) that the solution would push further is held and the rest solved again."""
        blend = np.clip((r_ee - NEAR_RADIUS) / BLEND_WIDTH, 0.0, 1.0)
        weights = np.stack([np.ones_like(blend), np.ones_like(blend), (1 - blend) * HEADING_LENGTH**2], 1)
        joints = q[:, 3:6]
        rates = _dls(jac, v_task, weights)
        held = (np.abs(joints) > P.JOINT_LIMIT - LIMIT_BAND) & (np.sign(rates) == np.sign(joints))
        straight = (elbow * joints[:, 1] < MIN_BEND) & (elbow * rates[:, 1] < 0)
        held[:, 1] |= straight
        hold_rates = np.where(held, -K_LIMIT * LIMIT_BAND * np.sign(joints), 0.0)
        hold_rates[:, 1] = np.where(straight, K_LIMIT * LIMIT_BAND * elbow, hold_rates[:, 1])
        free_jac = jac * ~held[:, None, :]
        free = _dls(free_jac, v_task - (jac @ hold_rates[..., None])[..., 0], weights)
        return np.where(held, hold_rates, free)

    # ------------------------------------------------------------------ detumble
    def post_capture(self, obs) -> np.ndarray:
        """Base effort (N, 3) = [F_x, F_y, tau_c] [N, N m] that brings the captured, rigidly
        joined body to rest (see the module docstring); within the effort limits."""
        q, qd, target_pose, target_vel = state_from_observation(check_observation(obs))
        spin = qd[:, 2]
        target_vel[:, :2] = qd[:, :2] + spin[:, None] * _perp(target_pose[:, :2] - q[:, :2])
        target_vel[:, 2] = spin
        masses, _ = true_masses(len(q))
        total_mass = masses.sum(1)
        momentum = angular_momentum(q, qd, target_pose, target_vel)
        p = linear_momentum(q, qd, target_vel)["total"]
        v_com = p / total_mass[:, None]
        lever = q[:, :2] - combined_centre_of_mass(q, target_pose)
        force_max = DETUMBLE_FRACTION * P.EFFORT_LIMITS[0:2]
        torque_max = DETUMBLE_FRACTION * P.EFFORT_LIMITS[2]
        force = np.clip(-total_mass[:, None] * v_com / DETUMBLE_TIME, -force_max, force_max)
        torque = -momentum["total"] / DETUMBLE_TIME  # wanted about the combined centre of mass
        moment = _cross(lever, force)
        # the base torque makes up the rest of the wanted torque; scale the force so it can
        with np.errstate(divide="ignore", invalid="ignore"):
            bounds = np.sort(np.stack([(torque - torque_max) / moment, (torque + torque_max) / moment]), axis=0)
        scale = np.where(np.abs(moment) > 1e-12, np.clip(1.0, bounds[0], bounds[1]), 1.0)
        scale = np.clip(np.nan_to_num(scale, nan=0.0), 0.0, 1.0)
        force = force * scale[:, None]
        tau_c = np.clip(torque - scale * moment, -torque_max, torque_max)
        return np.concatenate([force, tau_c[:, None]], 1)
