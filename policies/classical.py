"""A classical capture-then-detumble guidance: model-based, no learning.

prototype
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P
from sim.kinematics import POINT_LEVERS, end_effector, end_effector_angle, link_jacobians, rotate
from sim.task import state_from_observation, wrap_angle

_AXIS = P.DOCKING_CONE_CORNERS.mean(axis=0) - P.DOCKING_PORT
PORT_AXIS = _AXIS / np.linalg.norm(_AXIS)
AXIS_ANGLE = math.atan2(PORT_AXIS[1], PORT_AXIS[0])
AXIS_PERP = np.array([-PORT_AXIS[1], PORT_AXIS[0]])

STATION_RADIUS = 0.9
CAPTURE_STANDOFF = 0.03
WINDOW_MARGIN = math.radians(8.0)
READY_STANDOFF = 0.16
SAFE_RADIUS = 0.40
ARC_STEP = math.radians(20.0)
FUNNEL_WIDTH = 0.03
FUNNEL_SLOPE = 0.6
FUNNEL_LENGTH = 0.5
CARROT = 0.03
LATERAL_TOLERANCE = 0.01
HEADING_TOLERANCE = math.radians(15.0)
LATERAL_SLOPE = 0.15
REACH_MARGIN = math.radians(3.0)
BASE_SPEED = 0.095
EE_SPEED = 0.06
K_RADIAL = 0.3
K_PHASE = 0.5
K_BASE_VEL = 1.0
K_EE = 1.0
K_HEADING = 1.0
K_JOINT_VEL = 2.0
K_ATTITUDE = 0.5
DAMPING = 0.05
RATE_FRACTION = 0.8
TABLE_MARGIN = 0.03
K_TABLE = 0.5
QC_OFFSETS = np.radians(np.arange(-180.0, 180.0, 5.0))
JOINT_SOFT_LIMIT = math.radians(80.0)
W_BASE_TURN = 0.3
_L1, _L2, _L3 = P.LINK_LENGTH
MAX_STRETCH = math.cos(math.radians(10.0))
HEADING_STEP = math.radians(20.0)
JOINT_TARGET_LIMIT = math.radians(85.0)
K_JOINT = 1.0
POSTURE_FAR = True
BEND_NOMINAL = math.radians(50.0)
K_BEND = 0.2
LIMIT_AWARE = True
LIMIT_BAND = math.radians(5.0)
K_LIMIT = 0.5
USE_ACTUAL_RATE = True
GENTLE = False
WRIST_SCALE = False
K_PRESHAPE = 0.5
NEAR_RADIUS = 0.55
BLEND_WIDTH = 0.15
OMEGA_ACCEL = 0.015
HEADING_LENGTH = 0.3
ATTITUDE_READY = math.radians(30.0)
RETREAT = 0.15
ENTRY_MARGIN = math.radians(8.0)
FINAL_BASE_ACCEL = 0.004


def arm_ik(base_xy, q_c, ee, ee_angle, elbow):
    """Closed-form planar IK of the 3-link arm for a base position and attitude and an ee pose.
    Shapes broadcast; returns joints (..., 3) and whether the wrist is within reach."""
    sh = base_xy + P.SHOULDER_DISTANCE * np.stack([np.cos(q_c + P.SHOULDER_ANGLE), np.sin(q_c + P.SHOULDER_ANGLE)], -1)
    wrist = ee - _L3 * np.stack([np.cos(ee_angle), np.sin(ee_angle)], -1)
    d = wrist - sh
    r = np.hypot(d[..., 0], d[..., 1])
    c2 = (r**2 - _L1**2 - _L2**2) / (2 * _L1 * _L2)
    reach = (c2 >= -1.0) & (c2 <= 1.0)
    q2 = elbow * np.arccos(np.clip(c2, -1.0, MAX_STRETCH))
    a1 = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(_L2 * np.sin(q2), _L1 + _L2 * np.cos(q2))
    q1 = wrap_angle(a1 - q_c - math.pi / 2)
    q3 = wrap_angle(ee_angle - a1 - q2)
    return np.stack([q1, q2, q3], -1), reach


def _pose_margin(base_xy, q_c, standoff, elbow):
    """Smallest joint margin to +/-90 deg [rad] of the arm reaching the port of a target at the
    origin whose docking axis points along +x, from base position base_xy (..., 2) and attitude
    q_c (...); -1 where out of reach or where the base or elbow would be inside the target."""
    q_t = -AXIS_ANGLE
    port = rotate(np.array([q_t]), P.DOCKING_PORT)[0]
    ee = port + standoff * np.array([1.0, 0.0])
    joints, reach = arm_ik(base_xy, q_c, ee, math.pi, elbow)
    margin = P.JOINT_LIMIT - np.abs(joints).max(-1)
    return np.where(reach, margin, -1.0)


def capture_windows(radius: float = 0.9, step: float = math.radians(2.0)) -> dict:
    """For each elbow sign: (best, lo, hi) relative base polar angle [rad] around the docking
    axis where the whole final approach is comfortably reachable from one base pose."""
    deltas = np.arange(-math.pi, math.pi, step)
    qcs = np.arange(-math.pi, math.pi, step)
    base = radius * np.stack([np.cos(deltas), np.sin(deltas)], -1)[:, None, :]
    out = {}
    for elbow in (1.0, -1.0):
        m = np.minimum(
            _pose_margin(base, qcs[None, :], CAPTURE_STANDOFF, elbow),
            _pose_margin(base, qcs[None, :], READY_STANDOFF, elbow),
        ).max(axis=1)
        k = int(np.argmax(m))
        lo = hi = k
        while m[(lo - 1) % len(m)] >= WINDOW_MARGIN and lo - k > -len(m):
            lo -= 1
        while m[(hi + 1) % len(m)] >= WINDOW_MARGIN and hi - k < len(m):
            hi += 1
        out[elbow] = (float(deltas[k]), float(deltas[k] + (lo - k) * step), float(deltas[k] + (hi - k) * step))
    return out


WRIST_TORQUE_FRACTION = 0.8


def wrist_feasible(q, qd, action):
    """Scale every acceleration but the wrist's so that the controller's wrist torque stays
    within its limit (the wrist motor is 100x weaker than the others)."""
    from sim.controller import feedforward_effort, gate_action

    a1 = gate_action(qd, action)
    a0 = a1.copy()
    a0[:, 2:5] = 0.0
    t1 = feedforward_effort(q, qd, a1)[:, 5]
    t0 = feedforward_effort(q, qd, a0)[:, 5]
    limit = WRIST_TORQUE_FRACTION * P.EFFORT_LIMITS[5]
    slope = t1 - t0
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.where(slope > 0, (limit - t0) / slope, (-limit - t0) / slope)
    lam = np.where(np.abs(t1) <= limit, 1.0, np.clip(np.nan_to_num(hi, nan=0.0), 0.0, 1.0))
    out = action.copy()
    out[:, 2:5] *= lam[:, None]
    return out


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], -1)


def _cap(v, limit):
    mag = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, limit / np.maximum(mag, 1e-12))


WINDOWS = capture_windows(STATION_RADIUS)


class ClassicalGuidance:
    name = "classical"

    def __call__(self, obs):
        q, qd, tp, tv = state_from_observation(obs)
        n = len(q)
        rows = np.arange(n)
        spin = tv[:, 2]
        r_t = tp[:, :2]
        d = q[:, :2] - r_t
        rho = np.hypot(d[:, 0], d[:, 1])
        beta = np.arctan2(d[:, 1], d[:, 0])
        e_r = d / rho[:, None]
        v_c = qd[:, :2]
        beta_rate = _cross(d, v_c) / rho**2
        elbow = np.where(q[:, 4] >= 0.0, 1.0, -1.0)
        w_c = np.where(elbow > 0, WINDOWS[1.0][0], WINDOWS[-1.0][0])
        w_lo = np.where(elbow > 0, WINDOWS[1.0][1], WINDOWS[-1.0][1])
        w_hi = np.where(elbow > 0, WINDOWS[1.0][2], WINDOWS[-1.0][2])
        psi = tp[:, 2] + AXIS_ANGLE
        delta = wrap_angle(beta - psi)
        delta_v = np.clip(delta, w_lo, w_hi)
        in_window = delta == delta_v
        q_tv = tp[:, 2] + (delta - delta_v)
        frame_rate = np.where(in_window, spin, beta_rate)

        # ---- end-effector goal in the (virtual) target frame
        p_e = end_effector(q)
        phi_e = end_effector_angle(q)
        p_body = rotate(-q_tv, p_e - r_t)
        rel = p_body - P.DOCKING_PORT
        s_cur = rel @ PORT_AXIS
        x_l = rel @ AXIS_PERP
        phi_g = q_tv + AXIS_ANGLE + math.pi
        e_phi = wrap_angle(phi_g - phi_e)
        in_funnel = (s_cur > 0.0) & (s_cur < FUNNEL_LENGTH) & (np.abs(x_l) < FUNNEL_WIDTH + FUNNEL_SLOPE * s_cur)
        # permission for the final approach: the capture pose is reachable from here within the joint limits
        capture_now = r_t + rotate(tp[:, 2], P.DOCKING_PORT + CAPTURE_STANDOFF * PORT_AXIS)
        j_cap, reach_cap = arm_ik(q[:, :2], q[:, 2], capture_now, tp[:, 2] + AXIS_ANGLE + math.pi, elbow)
        reachable = reach_cap & (np.abs(j_cap).max(-1) < P.JOINT_LIMIT - REACH_MARGIN) & (np.abs(delta - delta_v) < math.radians(30.0))
        tolerance = LATERAL_TOLERANCE + LATERAL_SLOPE * np.maximum(s_cur, 0.0)
        mis = np.maximum(np.abs(x_l) / tolerance, np.abs(e_phi) / HEADING_TOLERANCE)
        mis = np.where(reachable, mis, np.inf)
        advance = CARROT * np.clip(2.0 - mis, 0.0, 1.0)
        floor = READY_STANDOFF * np.clip(mis - 3.0, 0.0, 1.0)
        s_goal = np.clip(s_cur - advance, floor, READY_STANDOFF)
        funnel_goal = P.DOCKING_PORT + s_goal[:, None] * PORT_AXIS
        ready = P.DOCKING_PORT + READY_STANDOFF * PORT_AXIS
        theta_ready = math.atan2(ready[1], ready[0])
        r_arc = max(SAFE_RADIUS, float(np.hypot(*ready)))
        theta = np.arctan2(p_body[:, 1], p_body[:, 0])
        turn = wrap_angle(theta_ready - theta)
        near = np.abs(turn) <= ARC_STEP
        theta_g = theta + np.clip(turn, -ARC_STEP, ARC_STEP)
        arc_goal = np.where(near[:, None], ready, r_arc * np.stack([np.cos(theta_g), np.sin(theta_g)], 1))
        goal_body = np.where(in_funnel[:, None], funnel_goal, arc_goal)
        goal_rel = rotate(q_tv, goal_body)
        goal = r_t + goal_rel
        v_goal = frame_rate[:, None] * _perp(goal_rel)

        # ---- base attitude goal: best attitude for the ready pose from here (grid + parabola)
        ready_world = r_t + rotate(q_tv, ready)
        capture_world = r_t + rotate(q_tv, P.DOCKING_PORT + CAPTURE_STANDOFF * PORT_AXIS)
        station = r_t + STATION_RADIUS * e_r
        qc_grid = q[:, 2:3] + QC_OFFSETS
        cost = W_BASE_TURN * np.abs(QC_OFFSETS) / math.pi
        for pose in (ready_world, capture_world):
            joints, reach = arm_ik(station[:, None], qc_grid, pose[:, None], phi_g[:, None], elbow[:, None])
            cost = cost + np.where(reach, ((np.abs(joints) / JOINT_SOFT_LIMIT) ** 4).sum(-1), 1e3)
        k = np.argmin(cost, axis=1)
        kk = len(QC_OFFSETS)
        c0, cm, cp = cost[rows, k], cost[rows, (k - 1) % kk], cost[rows, (k + 1) % kk]
        curv = cm - 2 * c0 + cp
        shift = np.where(curv > 1e-12, 0.5 * (cm - cp) / np.maximum(curv, 1e-12), 0.0)
        step = QC_OFFSETS[1] - QC_OFFSETS[0]
        qc_star = qc_grid[rows, k] + np.clip(shift, -0.5, 0.5) * step

        # ---- arm: joint-space pre-shaping far from the target, resolved rate near it
        pre, _ = arm_ik(station, qc_star, ready_world, phi_g, elbow)
        pre = np.clip(pre, -JOINT_SOFT_LIMIT, JOINT_SOFT_LIMIT)
        qd_pre = K_PRESHAPE * (pre - q[:, 3:6])
        jv, _ = link_jacobians(q, POINT_LEVERS["end_effector"][None])
        jac = np.concatenate([jv[:, 0, :, 2:6], np.ones((n, 1, 4))], 1)  # (n, 3, 4): (x, y, phi) by (q_c, q1..3)
        qd_c_des = frame_rate + K_ATTITUDE * wrap_angle(qc_star - q[:, 2])
        qd_c_des = np.clip(qd_c_des, -RATE_FRACTION * P.VELOCITY_LIMITS[2], RATE_FRACTION * P.VELOCITY_LIMITS[2])
        v_task = np.concatenate([v_goal + _cap(K_EE * (goal - p_e), EE_SPEED) - v_c, (frame_rate + K_HEADING * e_phi)[:, None]], 1)
        v_task = v_task - jac[:, :, 0] * (qd[:, 2:3] if USE_ACTUAL_RATE else qd_c_des[:, None])
        ja = jac[:, :, 1:]
        r_ee = np.hypot(p_body[:, 0], p_body[:, 1])
        blend = np.clip((r_ee - NEAR_RADIUS) / BLEND_WIDTH, 0.0, 1.0)
        w = np.stack([np.ones(n), np.ones(n), (1 - blend) * HEADING_LENGTH**2], 1)
        jtw = ja.transpose(0, 2, 1) * w[:, None, :]
        resid = v_task - (ja @ qd_pre[..., None])[..., 0]
        qd_arm = qd_pre + np.linalg.solve(jtw @ ja + DAMPING**2 * np.eye(3), jtw @ resid[..., None])[..., 0]
        if LIMIT_AWARE:
            at_limit = (np.abs(q[:, 3:6]) > P.JOINT_LIMIT - LIMIT_BAND) & (np.sign(qd_arm) == np.sign(q[:, 3:6]))
            ja_free = ja * ~at_limit[:, None, :]
            qd_fixed = np.where(at_limit, -K_LIMIT * np.sign(q[:, 3:6]) * LIMIT_BAND, 0.0)
            jtw = ja_free.transpose(0, 2, 1) * w[:, None, :]
            resid = v_task - (ja @ qd_fixed[..., None])[..., 0]
            qd_free = np.linalg.solve(jtw @ ja_free + DAMPING**2 * np.eye(3), jtw @ resid[..., None])[..., 0]
            qd_arm = np.where(at_limit, qd_fixed, qd_free)
        if POSTURE_FAR:
            far = np.clip((r_ee - NEAR_RADIUS - BLEND_WIDTH) / BLEND_WIDTH, 0.0, 1.0)[:, None]
            qd_arm = far * qd_pre + (1 - far) * qd_arm
        lim = RATE_FRACTION * P.VELOCITY_LIMITS[3:]
        scale = np.min(lim / np.maximum(np.abs(qd_arm), 1e-12), axis=1, keepdims=True)
        qd_arm = qd_arm * np.minimum(1.0, scale)
        qd_des = np.concatenate([qd_c_des[:, None], qd_arm], 1)
        a_arm = K_JOINT_VEL * (qd_des - qd[:, 2:6])

        # ---- base translation: station keeping on the circle, phased to the window
        e_t = _perp(e_r)
        misturn = np.clip(np.abs(wrap_angle(qc_star - q[:, 2])) / ATTITUDE_READY, 0.0, 1.0)
        bend_err = np.where(reach_cap, np.abs(j_cap[:, 1]) - BEND_NOMINAL, 0.0) * (r_ee < NEAR_RADIUS)
        rho_goal = STATION_RADIUS + RETREAT * misturn + K_BEND * np.clip(bend_err, -0.5, 0.5)
        v_r = np.clip(K_RADIAL * (rho_goal - rho), -BASE_SPEED, BASE_SPEED)
        omega_max = BASE_SPEED / rho
        omega_f = np.clip(spin, -omega_max, omega_max)
        slip = spin - omega_f

        def phase_time(ek):
            closing = omega_max - np.sign(ek) * spin
            ok = (closing > 1e-6) & (np.sign(ek) * slip <= 0)
            reverse = np.abs(np.sign(ek) * omega_max - beta_rate) / OMEGA_ACCEL
            return np.where(ok, np.abs(ek) / np.maximum(closing, 1e-6) + 0.5 * reverse, np.inf)

        best_t = np.full(n, np.inf)
        e_sel = np.zeros(n)
        for edge in (w_lo + ENTRY_MARGIN, w_hi - ENTRY_MARGIN):
            e0 = wrap_angle(edge - delta)
            for ek in (e0, e0 - 2 * math.pi * np.sign(e0)):
                tk = phase_time(ek)
                better = tk < best_t
                best_t = np.where(better, tk, best_t)
                e_sel = np.where(better, ek, e_sel)
        brake = np.minimum(np.sqrt(slip**2 + 2 * OMEGA_ACCEL * np.abs(e_sel)), np.abs(slip) + K_PHASE * np.abs(e_sel))
        omega_cmd = spin + np.sign(e_sel) * brake
        inner = (delta > w_lo + ENTRY_MARGIN) & (delta < w_hi - ENTRY_MARGIN)
        hold = omega_f
        omega_cmd = np.where(inner | (in_window & (np.abs(slip) > 1e-9)), hold, omega_cmd)
        v_t = np.clip(omega_cmd * rho, -BASE_SPEED, BASE_SPEED)
        v_cmd = _cap(v_r[:, None] * e_r + v_t[:, None] * e_t, BASE_SPEED)
        extent = np.full(n, P.PLATFORM_HALF_SIDE * math.sqrt(2.0))
        lo = q[:, :2] - extent[:, None] - TABLE_MARGIN
        hi = np.array([P.TABLE_X, P.TABLE_Y]) - q[:, :2] - extent[:, None] - TABLE_MARGIN
        v_cmd = np.clip(v_cmd, -K_TABLE * np.maximum(lo, 0), K_TABLE * np.maximum(hi, 0))
        a_ff = -(v_t**2 / rho)[:, None] * e_r
        gentle = np.where(in_funnel & reachable & GENTLE, FINAL_BASE_ACCEL, P.ACTION_BOUNDS[0])[:, None]
        a_base = a_ff + np.clip(K_BASE_VEL * (v_cmd - v_c), -gentle, gentle)
        action = np.clip(np.concatenate([a_base, a_arm], 1), -P.ACTION_BOUNDS, P.ACTION_BOUNDS)
        if WRIST_SCALE:
            action = wrist_feasible(q, qd, action)
        self.debug = dict(delta=delta, in_window=in_window, in_funnel=in_funnel, s=s_cur, x=x_l, ephi=e_phi, s_goal=s_goal, qc_star=qc_star, near=near, elbow=elbow)
        return np.clip(action, -P.ACTION_BOUNDS, P.ACTION_BOUNDS)
