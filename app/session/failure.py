"""Why an episode failed, in one line, from the run itself: the twin's state and contacts at the
end, the episode's records, the perturbations it was given and the lab condition it flew.

* **collision**: what touched what (the task's collision predicate, :class:`sim.task.Collision`),
  where (the contact point, or the arm point the predicate tested) and the closing speed there
  (the relative velocity of the two bodies' material points at that point, in the last record
  before the contact began: after it, the contact itself has stopped them);
* **off the table**: which body and over which edge (the task's test is on the chaser: its whole
  square on the table, its base turned at most :data:`sim.params.MAX_BASE_TURNS`), and the last
  push, drag, move or plume impulse before it;
* **timeout**: the closest approach of the end-effector to the docking port, and what held it
  back: a target spin beyond the trained range, the plumes' impulse on the target, the arm's links
  touching the target (a free body, which they push) with the speed it drifts at, the arm's tracking
  error under joint friction, or a guidance that does not fly.

:func:`why_it_failed` gives the line (None for a capture). Plain data in, so it can be checked
on a twin flown by hand, without threads.
"""

from __future__ import annotations

import math

import numpy as np

from app.session.telemetry import ACTION_NAMES, CHASER_COORDINATES, CHASER_RATES
from sim import params as P
from sim.kinematics import POINT_LEVERS, arm_points, point_velocity
from sim.task import Collision
from sim.twin.measures import arm_touches

TOUCHES = {
    Collision.END_EFFECTOR_IN_TARGET: ("the end-effector", "link3", "the target's body"),
    Collision.END_EFFECTOR_IN_CONE_WALL: ("the end-effector", "link3", "the docking cone's wall"),
    Collision.CHASER_HITS_TARGET: ("the chaser's base", "chaser", "the target"),
    Collision.ELBOW_IN_TARGET: ("the elbow", "link1", "the target"),
}
"""Per collision predicate: the chaser's part, its pymunk body, and what it met."""
POINT_OF = {"link3": "end_effector", "link1": "elbow", "chaser": "shoulder"}
"""The arm point standing for a part when the twin logged no contact."""
PERTURBATION_WORDS = {
    "push_chaser": "the push (Push chaser off course)",
    "impulse": "the impulse on the {body}",
    "grab": "the drag on the {body}",
    "set_pose": "the move of the {assembly}",
    "stop_target": "Stop target spin",
    "release_capture": "the release",
}
PLUME_NOTICED = 1e-3
"""A plume impulse on the target above this [N s] counts as a cause."""
DRIFT_NOTICED = 0.002
"""A target drifting faster than this at the end [m/s] after an arm link touched it counts as a cause
(in the minute of an episode it moves three docking radii)."""
TRACKING_NOTICED = 0.25
"""A mean joint tracking error above this share of the mean joint command counts as a cause."""
IDLE_POLICIES = {"zero": "the `zero` policy never thrusts", "random": "the `random` policy flies at random"}


def _spin_velocity(centre, velocity, rate: float, point: np.ndarray) -> np.ndarray:
    """Velocity (2,) [m/s] of a rigid body's material point at ``point`` (its centre, velocity and rate)."""
    r = point - np.asarray(centre, dtype=float)
    return np.asarray(velocity, dtype=float) + rate * np.array([-r[1], r[0]])


def _closing_speed(record: dict, part: str, point: np.ndarray) -> float:
    """|relative velocity| [m/s] at ``point`` of the chaser's ``part`` and the target, in ``record``'s state."""
    q = np.array([[record[k] for k in CHASER_COORDINATES]])
    qd = np.array([[record[k] for k in CHASER_RATES]])
    if part == "chaser":
        mine = _spin_velocity((record["x_c"], record["y_c"]), (record["xd_c"], record["yd_c"]), record["qd_c"], point)
    else:
        mine = point_velocity(q, qd, POINT_LEVERS["end_effector" if part == "link3" else "elbow"])[0]
    target = _spin_velocity((record["x_t"], record["y_t"]), (record["xd_t"], record["yd_t"]), record["qd_t"], point)
    return float(np.linalg.norm(mine - target))


def _contact(telemetry: dict, part: str) -> tuple[float, np.ndarray] | None:
    """When and where the last contact between the chaser's ``part`` and the target began, if the twin logged one."""
    for event in reversed(telemetry.get("contacts", [])):
        if event["event"] == "begin" and set(event["bodies"]) == {part, "target"} and event["point"]:
            return event["time"], np.asarray(event["point"])
    return None


def _collision(info: dict, telemetry: dict, records: list[dict]) -> str:
    code = Collision(info["collision"])
    if code not in TOUCHES:
        return "Collision."
    part, body, met = TOUCHES[code]
    state = telemetry["state"]
    contact = _contact(telemetry, body)
    if contact is None:
        began, point = state["time"], np.asarray(arm_points(np.array([state["q"]]))[POINT_OF[body]][0])
    else:
        began, point = contact
    before = [r for r in records if r["time"] <= began] or records[:1]  # the approach, not the contact's aftermath
    closing = f", closing at {1000 * _closing_speed(before[-1], body, point):.0f}\u00a0mm/s" if before else ""
    to_port = np.linalg.norm(point - np.asarray(state["docking_port"]))
    return (
        f"Collision: {part} touched {met} at ({point[0]:.2f}, {point[1]:.2f})\u00a0m, "
        f"{100 * to_port:.0f}\u00a0cm from the docking port{closing}."
    )


def _last_cause(perturbations: list[dict], telemetry: dict, end: float) -> str:
    """The last push, drag or move before ``end`` [s], and the plumes' impulse on the target."""
    causes = []
    if perturbations:
        last = perturbations[-1]
        words = PERTURBATION_WORDS.get(last["kind"], last["kind"]).format(**{"body": "", "assembly": "", **last})
        causes.append(f"{end - last['time']:.1f}\u00a0s after {words} at t = {last['time']:.1f}\u00a0s")
    plume = _plume_impulse(telemetry)
    if plume > PLUME_NOTICED:
        causes.append(f"with the thruster plumes' impulse of {1000 * plume:.1f}\u00a0mN·s on the target")
    return ", ".join(causes) if causes else "with no push, drag or plume: the guidance flew it there"


def _plume_impulse(telemetry: dict) -> float:
    impulse = (telemetry.get("lab") or {}).get("linear_impulse", {}).get("plume")
    return 0.0 if impulse is None else float(np.hypot(*impulse))


def _off_table(telemetry: dict, perturbations: list[dict], end: float) -> str:
    q = telemetry["state"]["q"]
    if abs(q[2]) > P.MAX_BASE_TURNS:
        what = f"the chaser's base turned more than {P.MAX_BASE_TURNS / (2 * math.pi):.0f} times"
    else:
        x, y = q[0], q[1]
        margins = {"left": x, "right": P.TABLE_X - x, "bottom": y, "top": P.TABLE_Y - y}
        edge = min(margins, key=margins.get)
        what = f"the chaser left over the table's {edge} edge at ({x:.2f}, {y:.2f})\u00a0m"
    return f"Off the table: {what} at t = {end:.1f}\u00a0s, {_last_cause(perturbations, telemetry, end)}."


def _tracking_share(records: list[dict]) -> float:
    """Mean |achieved - desired| joint acceleration over the mean |desired| (from the records' rates)."""
    if len(records) < 3:
        return 0.0
    rates = np.array([[r[k] for k in CHASER_RATES[3:]] for r in records])
    desired = np.array([[r[k] for k in ACTION_NAMES[3:]] for r in records])[1:]
    achieved = np.diff(rates, axis=0) / P.CONTROL_DT
    asked = float(np.mean(np.abs(desired)))
    return 0.0 if asked == 0.0 else float(np.mean(np.abs(achieved - desired))) / asked


def _timeout(summary: dict, telemetry: dict, records: list[dict]) -> str:
    closest = min(records, key=lambda r: r["docking_distance"]) if records else None
    head = f"Timed out after {summary['duration']:.0f}\u00a0s"
    if closest is not None:
        head += (
            f": closest approach {100 * closest['docking_distance']:.1f}\u00a0cm at t = {closest['time']:.1f}\u00a0s "
            f"(capture within {100 * P.DOCKING_RADIUS:g}\u00a0cm)"
        )
    realism = (telemetry.get("lab") or {}).get("realism", {})
    causes = []
    spin = telemetry["state"]["target_velocity"][2]
    if abs(spin) > P.TARGET_SPIN_TRAINING_RANGE:
        causes.append(
            f"the target spun at {math.degrees(spin):+.1f}\u00a0°/s, beyond the "
            f"±{math.degrees(P.TARGET_SPIN_TRAINING_RANGE):.0f}\u00a0°/s trained on"
        )
    plume = _plume_impulse(telemetry)
    if realism.get("plume_efficiency", 0.0) > 0 and plume > PLUME_NOTICED:
        causes.append(f"the thruster plumes pushed the target with {1000 * plume:.1f}\u00a0mN·s")
    touches = arm_touches(telemetry["contacts"])
    drift = float(np.hypot(*telemetry["state"]["target_velocity"][:2]))
    if touches and drift > DRIFT_NOTICED:
        times = "once" if touches == 1 else f"{touches} times"
        causes.append(
            f"the arm's links touched the target {times}, and it was drifting at {100 * drift:.1f}\u00a0cm/s at the end"
        )
    friction = realism.get("joint_coulomb_friction", (0.0,)) or (0.0,)
    share = _tracking_share(records)
    if any(f > 0 for f in np.ravel(friction)) and share > TRACKING_NOTICED:
        causes.append(
            f"under joint friction the arm's joints missed their commanded accelerations by {100 * share:.0f} % "
            "on average"
        )
    if summary["policy"] in IDLE_POLICIES:
        causes.append(IDLE_POLICIES[summary["policy"]])
    held = (
        "; ".join(causes)
        if causes
        else "no spin beyond training, plume, touch or friction: the guidance did not close in"
    )
    return f"{head}; held back by: {held}."


def why_it_failed(
    summary: dict, info: dict, telemetry: dict, records: list[dict], perturbations: list[dict]
) -> str | None:
    """One line saying why the episode of ``summary`` (its outcome filled) failed, from the twin's
    ``info`` and ``telemetry`` at its end, its ``records`` and its ``perturbations`` (each
    {kind, time [s], ...} as the session queued them); None for a capture."""
    outcome = summary["outcome"]
    if outcome == "collided":
        return _collision(info, telemetry, records)
    if outcome == "off_table":
        return _off_table(telemetry, perturbations, summary["duration"])
    if outcome == "timeout":
        return _timeout(summary, telemetry, records)
    return None
