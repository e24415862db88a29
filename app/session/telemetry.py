"""What the live session reports, defined once: the snapshot, the per-step record, the episode
summary and the events, as typed dicts (SI units, radians).

The session builds these plain dicts; the web API declares them as its response schemas, the
telemetry stream sends the events as JSON, and a recorded CSV has one column per record key.
Degrees appear only where a person reads a value (the panel, the request bodies).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field
from pydantic.fields import FieldInfo
from typing_extensions import TypedDict


def unit(description: str, unit_: str = "") -> FieldInfo:
    """Field metadata: a description with its unit, as in the web API's schema."""
    return Field(description=f"{description} [{unit_}]" if unit_ else description)


# --------------------------------------------------------------------------------------
# the snapshot
class DetumbleState(TypedDict):
    """The post-capture guidance phase of a policy that declares one (classical)."""

    active: Annotated[bool, unit("the detumble law is flying now")]
    elapsed: Annotated[float, unit("time since the capture step", "s")]
    rest_time: Annotated[float | None, unit("capture to rest; None while detumbling or when not at rest in time", "s")]
    fuel: Annotated[float, unit("thruster impulse spent by the detumble", "N s")]


class GhostState(TypedDict):
    """The ghost run beside the live one ("Replay beside", :mod:`app.session.ghost`)."""

    episode_id: Annotated[int, unit("the finished episode whose start it flies from")]
    guidance: Annotated[str, unit("d4pg | classical | zero | recorded")]
    perturbations: Annotated[int, unit("live perturbations of the episode it flies from (the ghost repeats none)")]
    time: Annotated[float, unit("the ghost world's time (the live time)", "s")]
    status: Annotated[str, unit("approaching | mid_way | captured | collided | off_table | timeout")]
    detumbling: bool
    rest_time: Annotated[float | None, unit("capture to rest of its detumble, else None", "s")]
    fuel: Annotated[float, unit("thruster impulse spent", "N s")]
    docking_distance: Annotated[float, unit("end-effector to docking port", "m")]


class PlatformState(TypedDict):
    """Pose and velocity of one platform's base in the table frame."""

    x: Annotated[float, unit("centre x", "m")]
    y: Annotated[float, unit("centre y", "m")]
    angle: Annotated[float, unit("attitude", "rad")]
    vx: Annotated[float, unit("velocity x", "m/s")]
    vy: Annotated[float, unit("velocity y", "m/s")]
    omega: Annotated[float, unit("angular rate", "rad/s")]


class AngularMomenta(TypedDict):
    """Angular momentum about the combined centre of mass [N m s]."""

    chaser: float | None
    target: float | None
    total: float | None


class LinearMomenta(TypedDict):
    """Linear momentum (x, y) [kg m/s]."""

    chaser: list[float]
    target: list[float]
    total: list[float]


class Fuel(TypedDict):
    """Effort spent this episode: impulse of the thrust [N s] and of every torque [N m s], and the
    fuel as ``capturelab evaluate`` counts it (:func:`sim.controller.thruster_impulse`)."""

    force: float
    torque: float
    thruster_impulse: Annotated[float, unit("thrust impulse plus base torque impulse over the lever arm", "N s")]


class Snapshot(TypedDict):
    """Everything the readouts show at one instant (:meth:`app.session.live.LiveSession.snapshot`)."""

    time: Annotated[float, unit("simulated time since the reset", "s")]
    episode_id: int
    step: Annotated[int, unit("control steps this episode, post-capture included")]
    phase: Annotated[str, unit("running | detumbling | post_capture | finished")]
    status: Annotated[str, unit("approaching | mid_way | captured | released | collided | off_table | timeout")]
    outcome: Annotated[str | None, unit("how the episode ended; None while it runs")]
    paused: bool
    speed: Annotated[float, unit("simulated seconds per wall second")]
    realtime_factor: Annotated[float, unit("achieved / requested speed over about the last second")]
    policy: Annotated[str, unit("the policy flying (a name of GET /api/policies)")]
    policy_notice: Annotated[str, unit("why the policy is not the one asked for, else empty")]
    auto_restart: bool
    initial_condition: Annotated[str, unit("random | ic1 | ic2 | ic3 | custom")]
    seed: Annotated[int | None, unit("seed of a random start")]
    episode_return: Annotated[float, unit("reward so far (paper Eq. 5)")]
    return_terms: Annotated[dict[str, float], unit("episode_return term by term (sim.task.REWARD_TERMS)")]
    target_spin: Annotated[float, unit("target spin rate", "rad/s")]
    angular_momentum: AngularMomenta
    post_capture_rate_predicted: Annotated[float | None, unit("h_cmt / I_total: spin if captured now", "rad/s")]
    post_capture_rate_measured: Annotated[float | None, unit("spin of the captured pair, else None", "rad/s")]
    linear_momentum: LinearMomenta
    kinetic_energy: Annotated[float, unit("kinetic energy", "J")]
    fuel: Fuel
    joints: Annotated[list[float], unit("arm joint angles q1, q2, q3", "rad")]
    joint_limit: Annotated[float, unit("joint limit, either way", "rad")]
    docking_distance: Annotated[float, unit("end-effector to docking port", "m")]
    chaser: PlatformState
    target: PlatformState
    last_action: Annotated[list[float], unit("desired accelerations a_x, a_y, a_c, a_1, a_2, a_3", "m/s^2, rad/s^2")]
    grabbed: Annotated[str | None, unit("body pulled by a drag, else None")]
    contacts: Annotated[int, unit("contact events this episode")]
    detumble: DetumbleState | None
    ghost: GhostState | None


# --------------------------------------------------------------------------------------
# the per-step record
CHASER_COORDINATES = ("x_c", "y_c", "q_c", "q1", "q2", "q3")
CHASER_RATES = ("xd_c", "yd_c", "qd_c", "qd1", "qd2", "qd3")
TARGET_POSE = ("x_t", "y_t", "q_t")
TARGET_RATES = ("xd_t", "yd_t", "qd_t")
ACTION_NAMES = ("a_x", "a_y", "a_c", "a_1", "a_2", "a_3")
"""Record keys of the six desired accelerations [m/s^2, rad/s^2]."""
EFFORT_NAMES = ("u_x", "u_y", "u_c", "u_1", "u_2", "u_3")
"""Record keys of the held controller effort [N, N m]."""


def _planar(names: tuple[str, ...], what: str, linear: str, angular: str) -> dict:
    """Record fields of planar quantities: the first two along x and y [``linear``], the rest
    angles or about the z axis [``angular``]."""
    return {n: Annotated[float, unit(what, linear if i < 2 else angular)] for i, n in enumerate(names)}


StepRecord = TypedDict(
    "StepRecord",
    {
        "episode_id": int,
        "step": Annotated[int, unit("control step of the episode, from 1")],
        "time": Annotated[float, unit("simulated time at the end of the step", "s")],
        "phase": str,
        "status": str,
        **_planar(CHASER_COORDINATES, "chaser base position, attitude and joint angles", "m", "rad"),
        **_planar(CHASER_RATES, "chaser base velocity, angular rate and joint rates", "m/s", "rad/s"),
        **_planar(TARGET_POSE, "target position and attitude", "m", "rad"),
        **_planar(TARGET_RATES, "target velocity and spin rate", "m/s", "rad/s"),
        **_planar(ACTION_NAMES, "desired acceleration (the policy's action)", "m/s^2", "rad/s^2"),
        **_planar(EFFORT_NAMES, "controller effort held over the step", "N", "N m"),
        "reward": Annotated[float, unit("reward of this step (paper Eq. 5)")],
        "episode_return": float,
        "h_chaser": Annotated[float, unit("angular momentum about the combined centre of mass", "N m s")],
        "h_target": Annotated[float, unit("angular momentum about the combined centre of mass", "N m s")],
        "h_total": Annotated[float, unit("angular momentum about the combined centre of mass", "N m s")],
        "post_capture_rate": Annotated[float, unit("h_total / I_total now", "rad/s")],
        "measured_spin": Annotated[float | None, unit("spin of the captured pair, else None", "rad/s")],
        "p_x": Annotated[float, unit("total linear momentum x", "kg m/s")],
        "p_y": Annotated[float, unit("total linear momentum y", "kg m/s")],
        "kinetic_energy": Annotated[float, unit("kinetic energy", "J")],
        "docking_distance": Annotated[float, unit("end-effector to docking port", "m")],
        "fuel_force": Annotated[float, unit("thrust impulse so far", "N s")],
        "fuel_torque": Annotated[float, unit("torque impulse so far", "N m s")],
        "grabbed": Annotated[str | None, unit("body pulled by a drag, else None")],
        "perturbations": Annotated[int, unit("perturbations so far this episode")],
    },
)
StepRecord.__doc__ = "One 0.2 s control step, flat (one CSV column per key)."


def step_record(episode_id: int, step: int, phase: str, telemetry: dict, action, reward: float, perturbations: int):
    """A :class:`StepRecord` from the twin's ``telemetry()`` after a control step."""
    st = telemetry["state"]
    h, p = telemetry["angular_momentum"], telemetry["linear_momentum"]
    rates, fuel = telemetry["post_capture_rate"], telemetry["fuel"]
    record = {"episode_id": episode_id, "step": step, "time": st["time"], "phase": phase, "status": telemetry["status"]}
    for names, values in (
        (CHASER_COORDINATES, st["q"]),
        (CHASER_RATES, st["qd"]),
        (TARGET_POSE, st["target_pose"]),
        (TARGET_RATES, st["target_velocity"]),
        (ACTION_NAMES, action),
        (EFFORT_NAMES, telemetry["effort"]),
    ):
        record.update(zip(names, map(float, values), strict=True))
    record.update(
        reward=float(reward),
        episode_return=telemetry["episode"]["return"],
        h_chaser=h["chaser"],
        h_target=h["target"],
        h_total=h["total"],
        post_capture_rate=rates["predicted"],
        measured_spin=rates["measured"],
        p_x=p["total"][0],
        p_y=p["total"][1],
        kinetic_energy=telemetry["kinetic_energy"],
        docking_distance=telemetry["docking_distance"],
        fuel_force=fuel["force"],
        fuel_torque=fuel["base_torque"] + fuel["joint_torque"],
        grabbed=telemetry["grab"]["body"] if telemetry["grab"] else None,
        perturbations=perturbations,
    )
    return builtin(record)


RECORD_KEYS = tuple(StepRecord.__annotations__)
"""The record's keys in order: the columns of a telemetry CSV."""


# --------------------------------------------------------------------------------------
# episodes
class InitialFields(TypedDict):
    """An explicit start (:class:`sim.initial_conditions.InitialConditions` fields) [m, rad, rad/s]."""

    x_c: float
    y_c: float
    q_c: float
    q1: float
    q2: float
    q3: float
    x_t: float
    y_t: float
    q_t: float
    qd_t: float


class EpisodeFuel(TypedDict):
    """Effort spent: thrust impulse [N s], base and joint torque impulses [N m s]."""

    force: float
    base_torque: float
    joint_torque: float


class EpisodeSummary(TypedDict):
    """One episode's outcome and figures (finished unless ``outcome`` is None)."""

    id: int
    initial_condition: Annotated[str, unit("random | ic1 | ic2 | ic3 | custom")]
    seed: int | None
    initial_fields: InitialFields | None
    policy: str
    outcome: Annotated[str | None, unit("captured | collided | off_table | timeout; None while it runs")]
    detail: Annotated[str, unit("which contact ended a collision, else empty")]
    duration: Annotated[float, unit("simulated time at the end", "s")]
    steps: int
    episode_return: float
    return_terms: Annotated[dict[str, float] | None, unit("episode_return term by term (sim.task.REWARD_TERMS)")]
    fuel: EpisodeFuel | None
    capture_time: Annotated[float | None, unit("when the pin joint locked", "s")]
    post_capture_rate_predicted: Annotated[float | None, unit("h_cmt / I_total at capture", "rad/s")]
    post_capture_rate_measured: Annotated[float | None, unit("mean spin of the captured pair", "rad/s")]
    rest_time: Annotated[float | None, unit("capture to rest in a detumble phase; None: none, or not at rest", "s")]
    detumble_fuel: Annotated[float | None, unit("thruster impulse of the detumble phase", "N s")]
    perturbations: int
    why: Annotated[str | None, unit("why it failed, one line from the run (app.session.failure); None: captured")]


class EpisodeTelemetry(TypedDict):
    """A finished episode with every control step."""

    episode: EpisodeSummary
    records: list[StepRecord]


# --------------------------------------------------------------------------------------
# events (what listeners and the telemetry stream receive)
class StepEvent(TypedDict):
    type: Literal["step"]
    record: StepRecord


class EpisodeEndEvent(TypedDict):
    type: Literal["episode_end"]
    episode: EpisodeSummary


class ResetEvent(TypedDict):
    type: Literal["reset"]
    episode_id: int
    initial_condition: str
    seed: int | None


class SettingsEvent(TypedDict):
    """``changes``: the settings that changed (paused, speed, policy, auto_restart, target_spin [rad/s])."""

    type: Literal["settings"]
    changes: dict


class PerturbationEvent(TypedDict, total=False):
    """``kind``: push_chaser, stop_target, release_capture, grab, set_pose or impulse, with its details."""

    type: Literal["perturbation"]
    kind: str
    time: float


class ReplayEvent(TypedDict, total=False):
    """What the viewer shows while it replays a finished episode (the live world paused): the
    replayed ``episode_id``, the instant shown ``time`` [s] of ``duration`` [s] and its ``status``;
    ``active`` False once the viewer is back on the live world. Sent by the viewer, not the session."""

    type: Literal["replay"]
    active: bool
    episode_id: int
    time: float
    duration: float
    status: str


class LessonEvent(TypedDict):
    """The lesson in progress changed: its ``lesson`` key (None: none runs) and ``step``. Sent by the
    viewer's Learn tab, not the session."""

    type: Literal["lesson"]
    lesson: str | None
    step: str | None


Event = StepEvent | EpisodeEndEvent | ResetEvent | SettingsEvent | PerturbationEvent
ViewerEvent = ReplayEvent | LessonEvent
"""Events the viewer adds to the telemetry stream (what its tabs are shown)."""


# --------------------------------------------------------------------------------------
def builtin(value):
    """numpy scalars and arrays inside dicts, lists and tuples as plain Python."""
    if isinstance(value, dict):
        return {k: builtin(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [builtin(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def json_safe(value):
    """``value`` with non-finite floats replaced by None (strict JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
