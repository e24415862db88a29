"""Every physical and task constant of the capture problem, in SI units (m, kg, s, rad).

This module is the single source of truth: the analytic model, the pymunk twin, the
training code and the playground all read their numbers from here.

Sources
-------
* Paper: Hovell & Ulrich, JGCD, Tables 1-4 and Eq. 5.
* The authors' original code (the repository the paper cites), for the values the paper
  leaves out or rounds; ``docs/model.md`` lists every constant and where it comes from.

Where the paper and the original code disagree, :class:`TaskVariant` exposes a named
choice. The default, ``"code"``, follows the original code because it is what the
authors actually trained and flew (and the paper's docking-angle formula, read literally
with the code's angle conventions, penalises the correct docking orientation most).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEG = math.pi / 180.0
"""One degree in radians."""

# --------------------------------------------------------------------------------------
# Table 1: chaser base, arm links, target (paper Table 1; code values to full precision)
# --------------------------------------------------------------------------------------
PLATFORM_SIDE = 0.3
"""Side of the chaser and target squares [m] (the code reuses one constant)."""
PLATFORM_HALF_SIDE = PLATFORM_SIDE / 2.0

CHASER_MASS = 11.211
"""Chaser base mass m0 [kg]."""
CHASER_INERTIA = 0.202150
"""Chaser base moment of inertia about its centre of mass I0 [kg m^2]."""
SHOULDER_ANGLE = 74.3106 * DEG
"""Polar angle phi of the shoulder in the chaser body frame, from body +x [rad]."""
SHOULDER_DISTANCE = 0.2515
"""Distance b0 from the chaser centre of mass to the shoulder [m]."""

LINK_A = np.array([0.196822, 0.198152, 0.062097])
"""a_i: proximal joint to link centre of mass, links 1..3 [m]."""
LINK_B = np.array([0.107678, 0.106348, 0.025153])
"""b_i: link centre of mass to distal end, links 1..3 [m]."""
LINK_LENGTH = LINK_A + LINK_B
"""L_i = a_i + b_i [m]."""
LINK_MASS = np.array([0.3450, 0.3350, 0.1110])
"""m_i, links 1..3 [kg]."""
LINK_INERTIA = np.array([0.003704, 0.003506, 0.000106])
"""I_i about each link's centre of mass, links 1..3 [kg m^2]."""

TARGET_MASS = 12.0390
"""Target mass m_t [kg]."""
TARGET_INERTIA = 0.225692
"""Target moment of inertia I_t [kg m^2]."""

DOCKING_PORT = np.array([0.0743, 0.2288])
"""Docking port (cone apex) in the target body frame [m]; polar 72.01 deg, 0.2406 m."""
DOCKING_CONE_CORNERS = np.array([[0.1251, 0.2720562], [0.0235, 0.2720562]])
"""The two cone-mouth corners in the target body frame [m] (the cone opens toward +y)."""
FORBIDDEN_POLYGON = np.array(
    [
        [PLATFORM_HALF_SIDE, PLATFORM_HALF_SIDE],
        DOCKING_CONE_CORNERS[0],
        DOCKING_PORT,
        DOCKING_CONE_CORNERS[1],
        [-PLATFORM_HALF_SIDE, PLATFORM_HALF_SIDE],
    ]
)
"""Region behind the cone walls the end-effector may not enter, target body frame [m], shape (5, 2)."""

CHASER_ARM_MASS = CHASER_MASS + float(LINK_MASS.sum())
"""Chaser base plus arm [kg] (12.002)."""
BODY_MASSES = np.concatenate([[CHASER_MASS], LINK_MASS])
"""Masses of the chaser's four bodies (base, link 1, link 2, link 3) [kg], shape (4,)."""
BODY_INERTIAS = np.concatenate([[CHASER_INERTIA], LINK_INERTIA])
"""Inertias of the chaser's four bodies about their centres of mass [kg m^2], shape (4,)."""

# --------------------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------------------
TABLE_X = 3.5
"""Table extent along x [m]: x in [0, 3.5]."""
TABLE_Y = 2.4
"""Table extent along y [m]: y in [0, 2.4]."""

# --------------------------------------------------------------------------------------
# Table 2: guidance timing, action bounds and limits
# --------------------------------------------------------------------------------------
CONTROL_DT = 0.2
"""Guidance period: the policy acts at 5 Hz [s]."""
MAX_EPISODE_STEPS = 300
"""Episode length in guidance steps (60 s)."""

ACTION_BOUNDS = np.array([0.02, 0.02, 0.05, 0.1, 0.1, 0.1])
"""Symmetric bounds of the desired accelerations [x'', y'' (m/s^2), qc'', q1'', q2'', q3'' (rad/s^2)]."""
VELOCITY_LIMITS = np.array([0.1, 0.1, 15 * DEG, 30 * DEG, 30 * DEG, 30 * DEG])
"""Velocity gate of the controller [m/s, m/s, rad/s x4] (paper Table 2)."""
JOINT_LIMIT = math.pi / 2
"""Arm joint position limit |q_i| <= pi/2 [rad] (paper Table 2)."""
TRACKING_LIMIT_MARGIN = math.radians(5.0)
"""The controller's tracking feedback drops its correction on a joint within this of its limit [rad]
(sim.controller.TrackingController)."""
TRACKING_SMOOTHING = 0.3
"""beta of the tracking feedback's low-pass: the joints' acceleration shortfall s is averaged as
s_f <- s_f + beta (s - s_f) before it is integrated (sim.controller.TrackingController; docs/realism.md)."""
COULOMB_SMOOTHING_SPEED = 0.03
"""v_s of the analytic model's joint Coulomb friction c tanh(qd / v_s) [rad/s] (sim.randomisation):
small against the joints' 0.52 rad/s limit, large enough for RK4 at 0.1 s sub-steps."""
EFFORT_LIMITS = np.array([0.5, 0.5, 0.064, 0.02, 0.02, 0.0002])
"""Per-axis saturation of the controller output [Fx, Fy (N), tau_c, tau_1, tau_2, tau_3 (N m)].
From the original code (not in the paper); tau_3's 0.0002 N m makes wrist tracking poor, as flown."""

# --------------------------------------------------------------------------------------
# Eq. 5: reward weights and radii
# --------------------------------------------------------------------------------------
DOCKING_RADIUS = 0.04
"""Capture when the end-effector is strictly within this distance of the docking port [m]."""
MIDWAY_RADIUS = 0.1
"""Mid-way bonus radius about the docking port [m]."""
CAPTURE_REWARD = 100.0
MIDWAY_REWARD = 25.0
DOCKING_ANGLE_WEIGHT = 50.0
"""Weight of the docking-angle term [reward]."""
EE_VELOCITY_WEIGHT = 50.0
"""Weight of |v_e - v_port| [reward per m/s]."""
MOMENTUM_WEIGHT = 25.0
"""Weight of |h_cmt| [reward per N m s] (code: 50 / 2)."""
ARM_LIMIT_PENALTY = 5.0
OFF_TABLE_PENALTY = 100.0
COLLISION_PENALTY = 0.0
"""Collisions end the episode with zero reward in both paper and code."""
MAX_BASE_TURNS = 6 * math.pi
"""Code variant: the episode also ends as 'off table' when the raw |q_c| exceeds this [rad]."""
RETURN_MAX = CAPTURE_REWARD + MIDWAY_REWARD
"""Theoretical maximum return (125)."""

# --------------------------------------------------------------------------------------
# Observation normalisation (original code's bounds, 16 kept values)
# --------------------------------------------------------------------------------------
OBSERVATION_NAMES = (
    "x_c",
    "y_c",
    "q_c",
    "xd_c",
    "yd_c",
    "qd_c",
    "q1",
    "q2",
    "q3",
    "qd1",
    "qd2",
    "qd3",
    "qd_t",
    "x_t-x_c",
    "y_t-y_c",
    "q_t-q_c",
)
"""Order of the 16 observed values (the original code's interleaved order)."""
OBSERVATION_MEAN = np.array([TABLE_X / 2, TABLE_Y / 2, math.pi, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, math.pi])
OBSERVATION_HALF_RANGE = np.array(
    [
        TABLE_X / 2,
        TABLE_Y / 2,
        math.pi,
        0.1,
        0.1,
        15 * DEG,
        JOINT_LIMIT,
        JOINT_LIMIT,
        JOINT_LIMIT,
        30 * DEG,
        30 * DEG,
        30 * DEG,
        15 * DEG,
        TABLE_X,
        TABLE_Y,
        math.pi,
    ]
)
"""Normalised observation = (raw - mean) / half_range; angles are wrapped to [0, 2 pi) first."""

# --------------------------------------------------------------------------------------
# Table 3: initial-condition ranges (uniform: nominal +/- half range)
# --------------------------------------------------------------------------------------
RESET_HALF_RANGE = {
    "x_c": 0.05,
    "y_c": 0.05,
    "q_c": math.pi,
    "q1": math.pi / 2,
    "q2": math.pi / 2,
    "q3": math.pi / 2,
    "x_t": 0.05,
    "y_t": 0.05,
    "q_t": math.pi,
    "qd_t": 10 * DEG,
}
"""Half ranges of the uniform reset draw [m, rad, rad/s]; the same in paper and code."""
TARGET_SPIN_TRAINING_RANGE = 10 * DEG
"""Training range of the target spin rate: |qd_t| <= 10 deg/s [rad/s]."""

# Table 4: the laboratory experiments' initial conditions (angles in degrees in the paper).
TABLE4_INITIAL_CONDITIONS = {
    "ic1": dict(
        x_c=1.2, y_c=1.2, q_c=0 * DEG, q1=0 * DEG, q2=0 * DEG, q3=0 * DEG, x_t=2.3, y_t=1.2, q_t=125 * DEG, qd_t=5 * DEG
    ),
    "ic2": dict(
        x_c=1.2,
        y_c=0.6,
        q_c=180 * DEG,
        q1=60 * DEG,
        q2=-45 * DEG,
        q3=80 * DEG,
        x_t=2.3,
        y_t=1.2,
        q_t=40 * DEG,
        qd_t=10 * DEG,
    ),
    "ic3": dict(
        x_c=0.5,
        y_c=1.6,
        q_c=45 * DEG,
        q1=90 * DEG,
        q2=90 * DEG,
        q3=0 * DEG,
        x_t=2.3,
        y_t=1.2,
        q_t=-100 * DEG,
        qd_t=-5 * DEG,
    ),
}
"""Paper Table 4 initial conditions [m, rad, rad/s]; the chaser starts at rest."""
TABLE4_POST_CAPTURE_RATE_DEG_S = {"ic1": -1.5, "ic2": 0.5, "ic3": 1.0}
"""Paper Fig. 6: measured mean post-capture rates on the hardware [deg/s] (for comparison only)."""

# The laboratory perturbation experiments (paper Sec. V): what the playground's two buttons and
# ``capturelab evaluate --experiments`` apply.
PERTURBATION_TIME = 8.0
"""When the experiments perturb an IC 2 run [s after the reset]."""
PUSH_DELTA_V = np.array([0.0, -0.05])
"""Experiment 1: velocity change given to the chaser base by a push [m/s] (half its speed limit, along -y)."""
TARGET_TURN = 60 * DEG
"""Experiment 2: the target's spin is stopped and its attitude turned by this angle [rad]."""


# --------------------------------------------------------------------------------------
# After capture: the combined body at rest, and the fuel a guidance spends
# --------------------------------------------------------------------------------------
REST_ANGULAR_RATE = 0.1 * DEG
"""The combined body is at rest when its spin is below this [rad/s] ..."""
REST_LINEAR_SPEED = 1e-3
"""... and its centre of mass moves slower than this [m/s]."""
DETUMBLE_DURATION = 20.0
"""How long a post-capture (detumble) guidance may take to bring the combined body to rest [s]."""
THRUSTER_LEVER_ARM = PLATFORM_HALF_SIDE
"""Lever arm of the base's attitude thrusters [m]: a base torque tau costs the thrust |tau| / r.
Fuel is counted as the thruster impulse: integral of (|F| + |tau_c| / r) dt [N s]; the joint
motors are electric and cost no fuel."""


# --------------------------------------------------------------------------------------
# The laboratory's actuators (the lab imperfections of sim.realism; docs/realism.md)
# --------------------------------------------------------------------------------------
THRUSTERS_PER_PLATFORM = 8
"""Miniature air thrusters on each platform (paper, Experiments)."""
MINIMUM_IMPULSE_BIT = 1.76e-3
"""Smallest impulse one thruster delivers [N s] (paper, Experiments)."""
THRUSTER_FORCE = 0.25
"""Thrust of one open thruster at full supply pressure [N]. Not published: two thrusters push along
each body axis, so this gives the 0.5 N per axis of :data:`EFFORT_LIMITS`, which the original code
names an experimental limit."""
THRUSTER_MODULATION_PERIOD = 0.1
"""Pulse-width modulation period of the thrusters [s] (a modelling choice: two periods per guidance step)."""
PLUME_HALF_ANGLE = 12 * DEG
"""Half angle of a thruster's plume cone [rad] (the spreading of a free turbulent air jet, about 0.2 m/m)."""
PLATFORM_HEIGHT = 0.3
"""Height of the target's side faces that a plume meets [m] (not published; taken equal to the side)."""


@dataclass(frozen=True)
class TaskVariant:
    """A named reading of the task where paper and original code differ.

    Attributes
    ----------
    name: the variant's name.
    docking_angle: ``"code"`` uses 50|sin(e/2)| with e the wrapped error to the ideal
        orientation (zero when docked correctly); ``"paper"`` uses Eq. 5 literally,
        50|sin(q_c + sum(q) - q_t - pi/2)|.
    ee_rate_weight: weight of the end-effector angular-rate mismatch (code 25, paper 50).
    arm_limit: ``"per_joint"`` (code: -5 for each joint clamped this step) or ``"any"``
        (paper: -5 if any joint is at its limit).
    off_table: ``"square"`` (code: the whole chaser square must stay on the table, and
        |q_c| > 6 pi also ends the episode) or ``"com"`` (paper: the chaser's centre).
    nominal_x_c, nominal_x_t: centres of the reset draw along x [m] (code 3.5/3 and 7/3,
        paper 1.2 and 2.3); y is 1.2 m in both.
    """

    name: str
    docking_angle: str
    ee_rate_weight: float
    arm_limit: str
    off_table: str
    nominal_x_c: float
    nominal_x_t: float
    nominal_y: float = TABLE_Y / 2


TASK_VARIANTS = {
    "code": TaskVariant("code", "code", 25.0, "per_joint", "square", TABLE_X / 3, 2 * TABLE_X / 3),
    "paper": TaskVariant("paper", "paper", 50.0, "any", "com", 1.2, 2.3),
}
"""The named variants. ``"code"`` is the default: it is what the authors trained and flew."""
DEFAULT_VARIANT = "code"


def get_variant(variant: str | TaskVariant) -> TaskVariant:
    """Resolve a variant name (or pass a :class:`TaskVariant` through).

    Raises ``ValueError`` naming the bad value for an unknown name.
    """
    if isinstance(variant, TaskVariant):
        return variant
    try:
        return TASK_VARIANTS[variant]
    except (KeyError, TypeError):
        raise ValueError(f"unknown task variant {variant!r}; expected one of {sorted(TASK_VARIANTS)}") from None
