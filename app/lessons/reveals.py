"""What each lesson judges, reveals and explains from its runs' figures
(:func:`app.lessons.measures.measure`, one dict per run): ``judge(ms)`` gives the index of the
choice the runs bore out, ``reveal(ms)`` and ``explain(ms)`` the Markdown of those steps. A claim
that is not about the run is a property of the model, with its equation. Degrees only in the text.
"""

from __future__ import annotations

import math

import numpy as np

from app.lessons.measures import (
    APPROACH_WINDOW,
    OUTCOME_WORDS,
    Figure,
    bars_sentence,
    capture_lines,
    deg_s,
    impulse,
    momentum_way,
    nearest,
    outcome_line,
    seconds,
    spin,
    spin_sentence,
    survey_sentence,
    way_sentence,
)
from app.session.limits import TARGET_SPIN_LIMIT
from app.session.manual import AXES, UNITS
from sim import params as P

BEYOND_TRAINING_SPIN = 1.8 * P.TARGET_SPIN_TRAINING_RANGE
"""Target spin of the beyond-the-training-range lesson [rad/s] (within the playground's limit)."""
assert BEYOND_TRAINING_SPIN <= TARGET_SPIN_LIMIT
SAME_SPIN = math.radians(0.5)
"""Two post-capture spins closer than this count as about the same [rad/s]."""
STILL_FRACTION = 0.25
"""A base turning slower than this fraction of the target's rate counts as not turning."""
SAME_NUMBERS = 1e-3
"""Relative tolerance within which the network's outputs count as the controller's commands."""


IC2_SPIN = P.TABLE4_INITIAL_CONDITIONS["ic2"]["qd_t"]
GUIDANCE_HZ = 1 / P.CONTROL_DT
TRAINING_DEG = math.degrees(P.TARGET_SPIN_TRAINING_RANGE)
PUSH_CM_S = 100 * float(np.linalg.norm(P.PUSH_DELTA_V))
EFFORT_UNITS = ("N", "N", "N·m", "N·m", "N·m", "N·m")
CONSERVATION = (
    "Nothing outside pushes on the two spacecraft at the instant of capture (the pin's force is internal), so "
    "their total angular momentum **h** about the combined centre of mass is the same just before and just "
    "after. Afterwards it belongs to one rigid body with moment of inertia **I_total**, which therefore spins "
    "at **ω = h_total / I_total** (paper Eq. 6)."
)
"""The model's law behind every capture."""


def _no_capture(m: dict) -> str:
    return f"This time the chaser {OUTCOME_WORDS.get(m['outcome'])} at t = {seconds(m['duration'])}: no capture to measure."


# ---------------------------------------------------------------------------------------- 1. momentum
def _momentum_candidates(m: dict) -> list[float | None]:
    return [m["target_spin"], m["target_spin"] / 2, m["h_total"] / m["inertia"], 0.0]


def momentum_judge(ms: list[dict]) -> int:
    """The choice nearest the spin after the capture."""
    return nearest(spin(ms[0]), _momentum_candidates(ms[0]))


MOMENTUM_FIGURES = (Figure("spin of the joined pair after the capture", lambda ms: spin(ms[0]), deg_s),)
"""What the momentum lesson judges by: the spin after the capture (measured, else h/I)."""


def momentum_reveal(ms: list[dict]) -> str:
    m = ms[0]
    if m["outcome"] != "captured":
        return _no_capture(m)
    return (
        f"{outcome_line(m)}.\n\n- {way_sentence(m)}\n- {spin_sentence(m)}\n"
        f"- Measured after the capture: **{deg_s(m['measured_spin'])}** (the target spun at "
        f"{deg_s(m['target_spin'])} at the start).\n- {bars_sentence(m)}\n\n"
        "See the **Angular rate** plot: the dashed h/I line and the target's rate meet at the capture."
    )


def momentum_explain(ms: list[dict]) -> str:
    m = ms[0]
    run = ""
    if m["outcome"] == "captured":
        way = {"add": "added to", "oppose": "opposed", "none": "left alone"}[momentum_way(m)]
        run = (
            f" In this run the chaser's angular momentum {way} the target's; the pair spins slowly mainly because "
            f"I_total is {m['inertia'] / P.TARGET_INERTIA:.0f} times the target's own inertia."
        )
    return (
        f"{CONSERVATION} The readout *Post-capture spin if captured now* shows h / I at every instant. The "
        f"policy was rewarded for a small spin after capture (a penalty on |h_total / I_total| paid at the "
        f"capture).{run} {survey_sentence()}"
    )


# ---------------------------------------------------------------------------------------- 2. pre-rotation
def pre_rotation_judge(ms: list[dict]) -> int:
    m = ms[0]
    chaser, target = m["chaser_rate"], m["target_rate"]
    if abs(chaser) < STILL_FRACTION * abs(target):
        return 0
    if chaser * target < 0:
        return 2
    return 3 if abs(chaser) > 2 * abs(target) else 1


PRE_ROTATION_FIGURES = (
    Figure(f"the base's mean rate over the last {APPROACH_WINDOW:g}\u00a0s", lambda ms: ms[0]["chaser_rate"], deg_s),
    Figure("the target's mean rate over the same time", lambda ms: ms[0]["target_rate"], deg_s),
)
"""What the pre-rotation lesson judges by: the base's rate against the target's before the capture."""


def pre_rotation_reveal(ms: list[dict]) -> str:
    m = ms[0]
    return (
        f"{outcome_line(m)}.\n\n"
        f"Over the last {APPROACH_WINDOW:g}\u00a0s before it reached the port:\n\n"
        f"- the chaser base turned at **{deg_s(m['chaser_rate'])}** on average,\n"
        f"- the target (and so its docking port) at **{deg_s(m['target_rate'])}**.\n\n"
        "Compare the blue and red lines of the **Angular rate** plot before the capture." + capture_lines(m)
    )


def pre_rotation_explain(ms: list[dict]) -> str:
    m = ms[0]
    run = ""
    if m["outcome"] == "captured":
        way = "adds to" if momentum_way(m) == "add" else "does not add to"
        run = (
            " The base's turn is only part of the chaser's angular momentum (its motion about the combined centre "
            f"of mass counts too); in this run the chaser's share {way} the target's. {way_sentence(m)}"
        )
    return (
        "The docking port turns with the target. To dock cleanly the end-effector must arrive at the port "
        "moving and turning with it: the reward penalised docking at a poor angle, arriving too fast, and "
        "turning at a different rate from the port. The arm alone cannot keep up with a turning port for "
        f"long (its joints stop at ±{math.degrees(P.JOINT_LIMIT):.0f}°), so the base itself takes up the "
        f"turn first, and the arm only has to reach the last few centimetres.{run}"
    )


# ---------------------------------------------------------------------------------------- 3. push
def push_judge(ms: list[dict]) -> int:
    return {"captured": 1, "timeout": 2}.get(ms[0]["outcome"], 0)


def push_reveal(ms: list[dict]) -> str:
    m = ms[0]
    if m["push_time"] is None:
        return f"{outcome_line(m)}, before the push was due." + capture_lines(m)
    return (
        f"The push came at t = {seconds(m['push_time'])}, when the end-effector was "
        f"**{m['distance_at_push']:.3f}\u00a0m** from the port; the largest distance after the push was "
        f"**{m['largest_distance_after_push']:.3f}\u00a0m**.\n\n"
        f"{outcome_line(m)}; spin of the joined pair **{deg_s(spin(m))}**.\n\n"
        "The **End-effector to docking port** plot shows the bump and the recovery." + capture_lines(m)
    )


def push_explain(ms: list[dict]) -> str:
    return (
        f"The network is not replaying a memorised path. {GUIDANCE_HZ:g} times a second it looks at where "
        "everything is now and decides again, so a push simply becomes a new starting point. It was "
        "trained from random starts (the paper's Table 3 ranges), so an unplanned one is like those."
    )


# ---------------------------------------------------------------------------------------- 4. beyond training
def beyond_judge(ms: list[dict]) -> int:
    m = ms[0]
    if m["outcome"] != "captured":
        return 1
    return 0 if abs(spin(m)) <= STILL_FRACTION * abs(m["target_spin"]) else 2


def _spin_share(ms: list[dict]) -> float | None:
    m = ms[0]
    return abs(spin(m) / m["target_spin"]) if m["outcome"] == "captured" and m["target_spin"] else None


BEYOND_FIGURES = (Figure("the joined pair's spin over the target's spin before", _spin_share, lambda x: f"{x:.2f}"),)
"""What the beyond-the-training-range lesson judges by (besides the outcome): how much spin is left."""


def beyond_reveal(ms: list[dict]) -> str:
    m = ms[0]
    return (
        f"The target spun at **{deg_s(m['target_spin'])}**, beyond the ±{TRAINING_DEG:.0f}\u00a0°/s it was "
        f"trained on.\n\n{outcome_line(m)}."
        + (
            f" The joined pair spins at **{deg_s(spin(m))}**, {abs(spin(m) / m['target_spin']):.2f} of the "
            "target's spin before."
            if m["outcome"] == "captured"
            else ""
        )
        + capture_lines(m)
    )


def beyond_explain(ms: list[dict]) -> str:
    return (
        "A learned policy is only tested where it was trained. Outside that range it may still work, work "
        "less well, or fail, and nothing in the network warns you which. Here the port moves "
        f"{math.degrees(BEYOND_TRAINING_SPIN) / TRAINING_DEG:.1f} times faster than anything it saw in "
        "training. Try other spins with the **Spin** slider: its marks show the training range."
    )


# ---------------------------------------------------------------------------------------- 5. guidance vs control
def guidance_judge(ms: list[dict]) -> int:
    """What the recorded numbers show the network sent: nothing (all zero), the forces and torques
    themselves (equal to the controller's commands), else desired accelerations for the controller."""
    m = ms[0]
    action, effort = np.array(m["action_peak"]), np.array(m["effort_peak"])
    if not action.any():
        return 3
    if np.allclose(action, effort, rtol=SAME_NUMBERS, atol=0.0):
        return 0
    return 1


def _command_difference(ms: list[dict]) -> float | None:
    """The largest |command - output| / |command| over the six components (None when the network sent nothing)."""
    action, effort = np.array(ms[0]["action_peak"]), np.array(ms[0]["effort_peak"])
    if not action.any():
        return None
    gaps = [abs(a - u) / abs(u) if u else (0.0 if a == 0 else math.inf) for a, u in zip(action, effort, strict=True)]
    return float(max(gaps))


GUIDANCE_FIGURES = (
    Figure(
        "the largest |command − output| / |command| over the six components (0 would mean the network sent the "
        "forces and torques themselves)",
        _command_difference,
        lambda x: f"{x:.3g}",
        "no network output",
    ),
)
"""What the guidance-versus-control lesson judges by: how far the outputs are from the commands."""


def guidance_reveal(ms: list[dict]) -> str:
    m = ms[0]
    rows = "\n".join(
        f"| {name} | {a:.4f}\u00a0{au} (bound {bound:g}) | {u:.3f}\u00a0{uu} |"
        for name, a, au, bound, u, uu in zip(
            AXES, m["action_peak"], UNITS, P.ACTION_BOUNDS, m["effort_peak"], EFFORT_UNITS, strict=True
        )
    )
    action, effort = m["action_peak"][0], m["effort_peak"][0]
    ratio = f" On x the controller's force was {effort / action:.1f} times the desired acceleration." if action else ""
    return (
        f"{outcome_line(m)}. Before it, at each of its {GUIDANCE_HZ:g} Hz steps, the network gave "
        f"{len(P.ACTION_BOUNDS)} numbers. Their largest sizes in this run, and the largest force or torque "
        "the controller used to produce them:\n\n"
        "| component | network output (desired acceleration) | controller command |\n|---|---|---|\n"
        f"{rows}\n\n{ratio.strip()}\n\nFuel used (thruster impulse): {impulse(m['fuel'])}." + capture_lines(m)
    )


def guidance_explain(ms: list[dict]) -> str:
    return (
        f"The network is the **guidance**: it outputs {len(P.ACTION_BOUNDS)} desired accelerations (base x "
        "and y in m/s², the base's turn and each joint in rad/s²), each within a bound. A conventional "
        "**controller** then works out the thruster forces and joint torques that produce them, from a "
        "model of the arm's dynamics (u = M(q) a + C(q, q̇) q̇). Splitting the job this way let the authors "
        "train in a simple simulator and fly on real hardware: the controller absorbs the differences in "
        "masses and motors."
    )


# ---------------------------------------------------------------------------------------- 6. learned vs classical
def _capture_spin(m: dict) -> float | None:
    """The pair's spin at the capture, h_total / I_total, before anything acts on it (None without one)."""
    return m["predicted_spin"] if m["outcome"] == "captured" else None


def capture_spin_figure(index: int, policy: str) -> Figure:
    """The size of run ``index``'s spin at the capture (h/I, before anything acts on the pair)."""

    def value(ms: list[dict]) -> float | None:
        rate = _capture_spin(ms[index])
        return None if rate is None else abs(rate)

    return Figure(
        f"`{policy}`'s spin at the capture (h/I), its size", value, lambda x: f"{math.degrees(x):.2f}\u00a0°/s"
    )


def compare_judge(ms: list[dict]) -> int:
    learned, classical = (_capture_spin(m) for m in ms)
    if learned is None and classical is None:
        return 2
    if learned is None or classical is None:
        return 0 if classical is None else 1
    if abs(abs(learned) - abs(classical)) < SAME_SPIN:
        return 2
    return 0 if abs(learned) < abs(classical) else 1


def _after_capture(m: dict) -> str:
    if m["outcome"] != "captured":
        return "—"
    if m["detumble_fuel"] is None:
        return f"no thruster acts; it keeps {deg_s(spin(m))}"
    if m["rest_time"] is None:
        return f"detumble fired {impulse(m['detumble_fuel'])}, not at rest within {P.DETUMBLE_DURATION:g}\u00a0s"
    return f"detumble: at rest {seconds(m['rest_time'])} after, {impulse(m['detumble_fuel'])}"


def compare_reveal(ms: list[dict]) -> str:
    rows = "\n".join(
        f"| `{m['policy']}` | {OUTCOME_WORDS.get(m['outcome'], m['outcome'])} | {seconds(m['capture_time'])} "
        f"| {deg_s(_capture_spin(m))} | {impulse(m['fuel'])} | {_after_capture(m)} |"
        for m in ms
    )
    ways = "".join(f"\n\n`{m['policy']}`: {way_sentence(m)}" for m in ms if m["outcome"] == "captured")
    return (
        "| policy | outcome | capture at | spin at capture (h/I) | thrust to capture | after the capture |\n"
        f"|---|---|---|---|---|---|\n{rows}\n\nBoth started from the same Table 4 IC 3.{ways}\n\nThe "
        "**Episodes** tab lists both runs; replay either with the scrubber."
    )


def compare_explain(ms: list[dict]) -> str:
    return (
        "The classical baseline is hand-written geometry: it stands off on a circle round the target, "
        "waits for the spinning port to come within the arm's reach and matches the port's motion as it "
        "reaches in. It does not aim at the total angular momentum h, so whatever h is left at the "
        f"capture becomes the pair's spin, ω = h / I. As the playground flies it, it then fires its thrusters "
        f"to stop the pair (a detumble of at most {P.DETUMBLE_DURATION:g}\u00a0s): that is why the question "
        "compares the spin at the capture, before any thruster acts. The learned policy has no such phase; "
        "it was rewarded for a small spin at the capture, and its pair keeps that spin."
    )
