"""Predict-then-check lessons: what each one sets up, asks, runs, measures and explains.

A :class:`Lesson` is a short sequence (:data:`STEPS`): set the world up (a start, a target spin,
a policy; paused), ask a prediction as a multiple-choice question, run one or more episodes
(:class:`Run`), reveal what was measured in those runs, explain. The reveal is built from the
run's own records (:func:`measure`): the numbers a class sees are the ones its run produced,
and the choice the run bore out is judged from them (``Lesson.judge``), not written down in
advance. Every number in the text comes from :mod:`sim.params`; degrees only in the text.

The state machine that steps through a lesson is :class:`app.lessons.runner.LessonRunner`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.session.limits import TARGET_SPIN_LIMIT
from app.session.manual import AXES, UNITS
from app.session.telemetry import (
    ACTION_NAMES,
    CHASER_COORDINATES,
    CHASER_RATES,
    EFFORT_NAMES,
    TARGET_POSE,
    TARGET_RATES,
)
from sim import params as P
from sim.momentum import angular_momentum

STEPS = ("set_up", "predict", "run", "reveal", "explain")
"""The steps of every lesson, in order."""
STEP_TITLES = {
    "set_up": "Set-up",
    "predict": "Predict",
    "run": "Run",
    "reveal": "Reveal",
    "explain": "Explain",
}
LETTERS = "ABCD"
"""How a choice is named to a person (at most four choices)."""
APPROACH_WINDOW = 2.0
"""Simulated time before the capture (or the end) over which the approach rates are averaged [s]."""
COAST_S = 3.0
"""Simulated time a captured pair is watched before a lesson's run counts as done [s] (the
measured spin is the mean over it)."""
BEYOND_TRAINING_SPIN = 1.8 * P.TARGET_SPIN_TRAINING_RANGE
"""Target spin of the beyond-the-training-range lesson [rad/s] (within the playground's limit)."""
assert BEYOND_TRAINING_SPIN <= TARGET_SPIN_LIMIT
SAME_SPIN = math.radians(0.5)
"""Two post-capture spins closer than this count as about the same [rad/s]."""
STILL_FRACTION = 0.25
"""A base turning slower than this fraction of the target's rate counts as not turning."""


@dataclass(frozen=True)
class Run:
    """One episode of a lesson: ``policy`` (a catalogue name) from ``start`` (a name of
    :data:`app.session.limits.INITIAL_CONDITIONS`), the target at ``target_spin`` [rad/s] (None: the
    start's own), the chaser pushed by :data:`sim.params.PUSH_DELTA_V` once the episode reaches
    ``push_at`` [s] (None: no push)."""

    policy: str
    start: str
    target_spin: float | None = None
    push_at: float | None = None


@dataclass(frozen=True)
class Lesson:
    """One lesson (see the module docstring). ``judge(measures)`` gives the index of the choice
    the runs bore out and ``reveal(measures)`` the reveal's Markdown, both from one
    :func:`measure` dict per run; ``speed`` is the simulation speed it runs at [sim s per wall s]."""

    key: str
    title: str
    set_up: str
    question: str
    choices: tuple[str, ...]
    runs: tuple[Run, ...]
    judge: Callable[[list[dict]], int]
    reveal: Callable[[list[dict]], str]
    explain: str
    speed: float = 1.0

    def __post_init__(self):
        if not 2 <= len(self.choices) <= len(LETTERS):
            raise ValueError(f"lesson {self.key}: {len(self.choices)} choices; 2 to {len(LETTERS)} allowed")


# ----------------------------------------------------------------------------------------
# measuring a run
def measure(data: dict, push_time: float | None = None) -> dict:
    """The figures of one run (``data``: :class:`app.session.telemetry.EpisodeTelemetry`), SI units:

    ``policy``, ``outcome``, ``duration`` [s], ``capture_time`` [s] or None, ``target_spin`` at
    the reset [rad/s], ``predicted_spin`` (h/I just before the capture) and ``measured_spin``
    (mean spin after it) [rad/s] or None, ``h_total`` [N m s] and ``inertia`` [kg m^2] just
    before the capture (or at the end), ``chaser_rate`` and ``target_rate``: the base's and the
    target's mean rate over :data:`APPROACH_WINDOW` before it [rad/s], ``push_time`` [s],
    ``distance_at_push`` and ``largest_distance_after_push`` [m] (None without a push),
    ``action_peak`` (6,) the largest |desired acceleration| of each action component and
    ``effort_peak`` (6,) the largest |force| [N] / |torque| [N m] the controller applied, before
    the capture; ``fuel_force`` [N s] and ``fuel_torque`` [N m s] at the end.
    """
    summary, records = data["episode"], data["records"]
    if not records:
        raise ValueError(f"episode {summary['id']} has no control step to measure")
    before = [r for r in records if r["status"] != "captured"] or records[:1]
    last = before[-1]
    state = [np.array([[last[k] for k in keys]], dtype=float) for keys in (CHASER_COORDINATES, CHASER_RATES)]
    target = [np.array([[last[k] for k in keys]], dtype=float) for keys in (TARGET_POSE, TARGET_RATES)]
    h = angular_momentum(state[0], state[1], target[0], target[1])
    window = [r for r in before if r["time"] >= last["time"] - APPROACH_WINDOW]
    fields = summary.get("initial_fields")
    after_push = [] if push_time is None else [r for r in records if r["time"] >= push_time]
    return {
        "policy": summary["policy"],
        "outcome": summary["outcome"],
        "duration": summary["duration"],
        "capture_time": summary["capture_time"],
        "target_spin": fields["qd_t"] if fields else records[0]["qd_t"],
        "predicted_spin": summary["post_capture_rate_predicted"],
        "measured_spin": summary["post_capture_rate_measured"],
        "h_total": float(h["total"][0]),
        "inertia": float(h["inertia_total"][0]),
        "chaser_rate": float(np.mean([r["qd_c"] for r in window])),
        "target_rate": float(np.mean([r["qd_t"] for r in window])),
        "push_time": push_time,
        "distance_at_push": after_push[0]["docking_distance"] if after_push else None,
        "largest_distance_after_push": max(r["docking_distance"] for r in after_push) if after_push else None,
        "action_peak": [max(abs(r[k]) for r in before) for k in ACTION_NAMES],
        "effort_peak": [max(abs(r[k]) for r in before) for k in EFFORT_NAMES],
        "fuel_force": records[-1]["fuel_force"],
        "fuel_torque": records[-1]["fuel_torque"],
    }


def spin(m: dict) -> float | None:
    """The post-capture spin of a run: measured if it was, else predicted (None without a capture)."""
    return m["measured_spin"] if m["measured_spin"] is not None else m["predicted_spin"]


def deg_s(rate: float | None) -> str:
    """A rate [rad/s] as a person reads it."""
    return "—" if rate is None or not math.isfinite(rate) else f"{math.degrees(rate):+.2f} °/s"


def seconds(t: float | None) -> str:
    return "—" if t is None else f"{t:.1f} s"


OUTCOME_WORDS = {
    "captured": "captured the target",
    "collided": "collided",
    "off_table": "left the table",
    "timeout": f"ran out of time ({P.MAX_EPISODE_STEPS * P.CONTROL_DT:g} s)",
    None: "did not finish",
}


def outcome_line(m: dict) -> str:
    """How a run ended, with its time."""
    when = m["capture_time"] if m["outcome"] == "captured" else m["duration"]
    return f"`{m['policy']}` {OUTCOME_WORDS.get(m['outcome'], m['outcome'])} at t = {seconds(when)}"


def nearest(value: float | None, candidates: list[float | None]) -> int:
    """Index of the candidate closest to ``value`` (None candidates never win)."""
    if value is None:
        return len(candidates) - 1
    distances = [math.inf if c is None else abs(value - c) for c in candidates]
    return int(np.argmin(distances))


# ----------------------------------------------------------------------------------------
# the lessons
IC2_SPIN = P.TABLE4_INITIAL_CONDITIONS["ic2"]["qd_t"]
GUIDANCE_HZ = 1 / P.CONTROL_DT
TRAINING_DEG = math.degrees(P.TARGET_SPIN_TRAINING_RANGE)
PUSH_CM_S = 100 * float(np.linalg.norm(P.PUSH_DELTA_V))
EFFORT_UNITS = ("N", "N", "N·m", "N·m", "N·m", "N·m")


def _momentum_candidates(m: dict) -> list[float | None]:
    return [m["target_spin"], m["target_spin"] / 2, m["predicted_spin"], 0.0]


def _momentum_reveal(ms: list[dict]) -> str:
    m = ms[0]
    if m["outcome"] != "captured":
        return f"This time the chaser {OUTCOME_WORDS.get(m['outcome'])} at t = {seconds(m['duration'])}: no capture to measure."
    return (
        f"{outcome_line(m)}.\n\n"
        f"- Just before the capture the total angular momentum was **h = {m['h_total']:+.4f} N·m·s** and the "
        f"joined pair's moment of inertia about its centre of mass **I = {m['inertia']:.3f} kg·m²**.\n"
        f"- So the prediction was **h / I = {deg_s(m['predicted_spin'])}**.\n"
        f"- Measured after the capture: **{deg_s(m['measured_spin'])}** (the target spun at "
        f"{deg_s(m['target_spin'])} at the start).\n\n"
        "See the **Angular rate** plot: the dashed h/I line and the target's rate meet at the capture."
    )


def _pre_rotation_judge(ms: list[dict]) -> int:
    m = ms[0]
    chaser, target = m["chaser_rate"], m["target_rate"]
    if abs(chaser) < STILL_FRACTION * abs(target):
        return 0
    if chaser * target < 0:
        return 2
    return 3 if abs(chaser) > 2 * abs(target) else 1


def _pre_rotation_reveal(ms: list[dict]) -> str:
    m = ms[0]
    return (
        f"{outcome_line(m)}.\n\n"
        f"Over the last {APPROACH_WINDOW:g} s before it reached the port:\n\n"
        f"- the chaser base turned at **{deg_s(m['chaser_rate'])}** on average,\n"
        f"- the target (and so its docking port) at **{deg_s(m['target_rate'])}**.\n\n"
        "Compare the blue and red lines of the **Angular rate** plot before the capture."
    )


def _push_judge(ms: list[dict]) -> int:
    return {"captured": 1, "timeout": 2}.get(ms[0]["outcome"], 0)


def _push_reveal(ms: list[dict]) -> str:
    m = ms[0]
    if m["push_time"] is None:
        return f"{outcome_line(m)}, before the push was due."
    return (
        f"The push came at t = {seconds(m['push_time'])}, when the end-effector was "
        f"**{m['distance_at_push']:.3f} m** from the port; the largest distance after the push was "
        f"**{m['largest_distance_after_push']:.3f} m**.\n\n"
        f"{outcome_line(m)}; spin of the joined pair **{deg_s(spin(m))}**.\n\n"
        "The **End-effector to docking port** plot shows the bump and the recovery."
    )


def _beyond_judge(ms: list[dict]) -> int:
    m = ms[0]
    if m["outcome"] != "captured":
        return 1
    return 0 if abs(spin(m)) <= STILL_FRACTION * abs(m["target_spin"]) else 2


def _beyond_reveal(ms: list[dict]) -> str:
    m = ms[0]
    return (
        f"The target spun at **{deg_s(m['target_spin'])}**, beyond the ±{TRAINING_DEG:.0f} °/s it was trained on.\n\n"
        f"{outcome_line(m)}."
        + (
            f" The joined pair spins at **{deg_s(spin(m))}** (predicted h/I {deg_s(m['predicted_spin'])})."
            if m["outcome"] == "captured"
            else ""
        )
    )


def _guidance_reveal(ms: list[dict]) -> str:
    m = ms[0]
    rows = "\n".join(
        f"| {name} | {a:.4f} {au} (bound {bound:g}) | {u:.3f} {uu} |"
        for name, a, au, bound, u, uu in zip(
            AXES, m["action_peak"], UNITS, P.ACTION_BOUNDS, m["effort_peak"], EFFORT_UNITS, strict=True
        )
    )
    return (
        f"{outcome_line(m)}. Before it, at each of its {GUIDANCE_HZ:g} Hz steps, the network gave "
        f"{len(P.ACTION_BOUNDS)} numbers. Their largest sizes in this run, and the largest force or torque "
        "the controller used to produce them:\n\n"
        "| component | network output (desired acceleration) | controller command |\n|---|---|---|\n"
        f"{rows}\n\n"
        f"Fuel used: thrust {m['fuel_force']:.3f} N·s, torques {m['fuel_torque']:.4f} N·m·s."
    )


def _compare_judge(ms: list[dict]) -> int:
    learned, classical = (spin(m) for m in ms)
    if learned is None and classical is None:
        return 2
    if learned is None or classical is None:
        return 0 if classical is None else 1
    if abs(abs(learned) - abs(classical)) < SAME_SPIN:
        return 2
    return 0 if abs(learned) < abs(classical) else 1


def _compare_reveal(ms: list[dict]) -> str:
    rows = "\n".join(
        f"| `{m['policy']}` | {OUTCOME_WORDS.get(m['outcome'], m['outcome'])} | {seconds(m['capture_time'])} "
        f"| {deg_s(spin(m))} | {m['fuel_force']:.3f} N·s |"
        for m in ms
    )
    return (
        "| policy | outcome | capture at | spin after capture | thrust used |\n|---|---|---|---|---|\n"
        f"{rows}\n\nBoth started from the same Table 4 IC 3. The **Episodes** tab lists both runs; replay "
        "either with the scrubber."
    )


LESSONS: tuple[Lesson, ...] = (
    Lesson(
        key="momentum",
        title="Angular momentum at capture",
        set_up=(
            f"The trained policy (`d4pg`) flies from **Table 4 IC 2**. The target spins at "
            f"**{math.degrees(IC2_SPIN):.0f} °/s**. The world is paused."
        ),
        question=(
            "When the pin locks, chaser and target become one rigid body. How fast will that body spin "
            "just after the capture?"
        ),
        choices=(
            f"As fast as the target did ({math.degrees(IC2_SPIN):.0f} °/s)",
            f"Half the target's spin ({math.degrees(IC2_SPIN) / 2:g} °/s)",
            "At h / I from just before the capture",
            "Exactly zero",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=lambda ms: nearest(spin(ms[0]), _momentum_candidates(ms[0])),
        reveal=_momentum_reveal,
        explain=(
            "Nothing outside pushes on the two spacecraft at the instant of capture, so their total angular "
            "momentum **h** (about the combined centre of mass, in N·m·s) is the same just before and just "
            "after. Afterwards it belongs to one rigid body with moment of inertia **I** (kg·m²), so that body "
            "spins at **ω = h / I**. The readout *Post-capture spin if captured now* shows h / I at every "
            "instant. The policy was rewarded for a small spin after capture, so it brings h close to zero "
            "before it docks."
        ),
    ),
    Lesson(
        key="pre_rotation",
        title="Why the chaser turns before it reaches out",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**; the target spins at **{math.degrees(IC2_SPIN):.0f} °/s**. Watch the "
            "chaser's base (blue) as the arm gets close. Paused."
        ),
        question="In the last seconds before the arm reaches the port, what does the chaser's base do?",
        choices=(
            "It holds still; only the arm moves",
            "It turns the same way as the target",
            "It turns against the target's spin",
            "It turns much faster than the target",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=_pre_rotation_judge,
        reveal=_pre_rotation_reveal,
        explain=(
            "The docking port turns with the target. To dock cleanly the end-effector must arrive at the port "
            "moving and turning with it: the reward penalised docking at a poor angle, arriving too fast, and "
            "turning at a different rate from the port. The arm alone cannot keep up with a turning port for "
            f"long (its joints stop at ±{math.degrees(P.JOINT_LIMIT):.0f}°), so the base itself takes up the "
            "turn first, and the arm only has to reach the last few centimetres. This also builds the chaser's "
            "share of angular momentum that cancels the target's at the capture."
        ),
    ),
    Lesson(
        key="push",
        title="Recovering from a push",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**. At t = {P.PERTURBATION_TIME:g} s the chaser is pushed: its base "
            f"gets a velocity change of **{PUSH_CM_S:g} cm/s** (the paper's first perturbation experiment). Paused."
        ),
        question=f"What happens after the push at t = {P.PERTURBATION_TIME:g} s?",
        choices=(
            "It cannot recover: it collides or leaves the table",
            "It recovers and still captures the target",
            "It drifts about until time runs out",
        ),
        runs=(Run("d4pg", "ic2", push_at=P.PERTURBATION_TIME),),
        judge=_push_judge,
        reveal=_push_reveal,
        explain=(
            f"The network is not replaying a memorised path. {GUIDANCE_HZ:g} times a second it looks at where "
            "everything is now and decides again, so a push simply becomes a new starting point. It was "
            "trained from thousands of random starts, which is why an unplanned one does not throw it."
        ),
    ),
    Lesson(
        key="beyond_training",
        title="Beyond the training range",
        set_up=(
            f"The policy was trained with target spins up to **±{TRAINING_DEG:.0f} °/s**. Now the target of "
            f"**Table 4 IC 2** spins at **{math.degrees(BEYOND_TRAINING_SPIN):.0f} °/s**; `d4pg` flies. Paused."
        ),
        question=f"The target spins at {math.degrees(BEYOND_TRAINING_SPIN):.0f} °/s. What happens?",
        choices=(
            "It captures, and the joined pair barely spins",
            "It fails: a collision, off the table or time out",
            "It captures, but the joined pair keeps spinning",
        ),
        runs=(Run("d4pg", "ic2", target_spin=BEYOND_TRAINING_SPIN),),
        judge=_beyond_judge,
        reveal=_beyond_reveal,
        explain=(
            "A learned policy is only tested where it was trained. Outside that range it may still work, work "
            "less well, or fail, and nothing in the network warns you which. Here the port moves "
            f"{math.degrees(BEYOND_TRAINING_SPIN) / TRAINING_DEG:.1f} times faster than anything it saw in "
            "training. Try other spins with the **Spin** slider: its marks show the training range."
        ),
    ),
    Lesson(
        key="guidance_control",
        title="Guidance versus control",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**. The network sees {len(P.OBSERVATION_NAMES)} numbers "
            f"{GUIDANCE_HZ:g} times a second. Paused."
        ),
        question=f"What does the neural network send out, {GUIDANCE_HZ:g} times a second?",
        choices=(
            "Thruster forces and joint torques",
            "Desired accelerations of the base and joints",
            "Where the arm's tip should go next",
            "Nothing: it only watches",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=lambda ms: 1,
        reveal=_guidance_reveal,
        explain=(
            f"The network is the **guidance**: it outputs {len(P.ACTION_BOUNDS)} desired accelerations (base x "
            "and y in m/s², the base's turn and each joint in rad/s²), each within a bound. A conventional "
            "**controller** then works out the thruster forces and joint torques that produce them, from a "
            "model of the arm's dynamics. Splitting the job this way let the authors train in a simple "
            "simulator and fly on real hardware: the controller absorbs the differences in masses and motors."
        ),
    ),
    Lesson(
        key="learned_classical",
        title="Learned versus classical guidance",
        set_up=(
            "Two runs from the same start, **Table 4 IC 3**: first the trained policy (`d4pg`), then the "
            "hand-written `classical` baseline. Paused."
        ),
        question="Which run leaves the joined pair spinning more slowly after the capture?",
        choices=("The learned policy", "The classical baseline", "About the same"),
        runs=(Run("d4pg", "ic3"), Run("classical", "ic3")),
        judge=_compare_judge,
        reveal=_compare_reveal,
        explain=(
            "The classical baseline is hand-written geometry: it stands off on a circle round the target, "
            "waits for the spinning port to come within the arm's reach and matches the port's motion as it "
            "reaches in. It does not aim at the total angular momentum h, so whatever h is left at the "
            "capture becomes the pair's spin, ω = h / I (it was written to stop the pair's spin afterwards; "
            "here nothing flies after the capture). The learned policy was rewarded for a small spin after "
            "capture and found how to cancel h on the way in."
        ),
        speed=2.0,
    ),
)
"""The lessons, in the order the Learn tab lists them."""
