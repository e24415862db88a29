"""What a lesson measures in its runs, and the sentences it builds from those figures.

:func:`measure` turns one run's records into figures (SI units); the sentences below say what
those figures show, so every claim a reveal or an explanation makes about a run is computed from
that run: which way the chaser's angular momentum came out against the target's (about the
combined centre of mass: they add or they oppose), what sets the joined pair's spin
(ω = h_total / I_total, and how many times the target's own inertia I_total is), and what each
body's figure includes (its spin and its motion about the combined centre of mass). Degrees
only in the text.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.session.telemetry import (
    ACTION_NAMES,
    CHASER_COORDINATES,
    CHASER_RATES,
    EFFORT_NAMES,
    TARGET_POSE,
    TARGET_RATES,
)
from sim import params as P
from sim.controller import thruster_impulse
from sim.momentum import angular_momentum

APPROACH_WINDOW = 2.0
"""Simulated time before the capture (or the end) over which the approach rates are averaged [s]."""
NO_MOMENTUM = 1e-6
"""A body's angular momentum smaller than this [N m s] counts as none (it has no sign)."""
SIGN_SURVEY = {
    "episodes": 200,
    "captures": 192,
    "opposite": 81,
    "smaller": 29,
    "inertia_ratio": (12.1, 31.5),
    "seed": 0,
}
"""How the shipped policy's chaser arrives, over seeded Table 3 starts in the analytic model
(``bench/momentum_signs.py``): captures, captures where its h had the opposite sign to the
target's, captures where |h_total| ended below the target's own |h|."""


@dataclass(frozen=True)
class Figure:
    """A figure a lesson judges its runs by, for the spread over worlds (:mod:`app.lessons.spread`):
    ``name`` as a person reads it, ``value(ms)`` from the runs' :func:`measure` dicts (SI; None
    where the runs gave none, said by ``missing``), ``text(value)`` for a person."""

    name: str
    value: Callable[[list[dict]], float | None]
    text: Callable[[float], str]
    missing: str = "no capture"


def measure(data: dict, push_time: float | None = None) -> dict:
    """The figures of one run (``data``: :class:`app.session.telemetry.EpisodeTelemetry`), SI units:

    ``policy``, ``outcome``, ``duration`` [s], ``capture_time`` [s] or None, ``target_spin`` as
    flown at the run's first guidance step [rad/s] (a spin changed at the set-up counts), ``predicted_spin`` (h/I at the capture) and ``measured_spin``
    (mean spin after it) [rad/s] or None; just before the capture (or at the end): ``h_chaser``,
    ``h_target``, ``h_total`` [N m s] about the combined centre of mass, ``target_own_h``
    (the target's spin alone, I_target ω_target) [N m s] and ``inertia`` [kg m^2] (the joined
    pair's, about its centre of mass); ``chaser_rate`` and ``target_rate``: the base's and the
    target's mean rate over :data:`APPROACH_WINDOW` before it [rad/s]; ``push_time`` [s],
    ``distance_at_push`` and ``largest_distance_after_push`` [m] (None without a push);
    ``action_peak`` (6,) the largest |desired acceleration| of each action component and
    ``effort_peak`` (6,) the largest |force| [N] / |torque| [N m] the controller applied, before
    the capture; ``fuel``: the thruster impulse to the episode's end (the capture) [N s], as
    ``capturelab evaluate`` reports it (:func:`sim.controller.thruster_impulse`); ``rest_time`` [s] and
    ``detumble_fuel`` [N s] of a post-capture detumble (None without one).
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
    after_push = [] if push_time is None else [r for r in records if r["time"] >= push_time]
    return {
        "policy": summary["policy"],
        "outcome": summary["outcome"],
        "duration": summary["duration"],
        "capture_time": summary["capture_time"],
        "target_spin": float(records[0]["qd_t"]),
        "predicted_spin": summary["post_capture_rate_predicted"],
        "measured_spin": summary["post_capture_rate_measured"],
        "h_chaser": float(h["chaser"][0]),
        "h_target": float(h["target"][0]),
        "h_total": float(h["total"][0]),
        "target_own_h": P.TARGET_INERTIA * float(last["qd_t"]),
        "inertia": float(h["inertia_total"][0]),
        "chaser_rate": float(np.mean([r["qd_c"] for r in window])),
        "target_rate": float(np.mean([r["qd_t"] for r in window])),
        "push_time": push_time,
        "distance_at_push": after_push[0]["docking_distance"] if after_push else None,
        "largest_distance_after_push": max(r["docking_distance"] for r in after_push) if after_push else None,
        "action_peak": [max(abs(r[k]) for r in before) for k in ACTION_NAMES],
        "effort_peak": [max(abs(r[k]) for r in before) for k in EFFORT_NAMES],
        "fuel": None if summary["fuel"] is None else float(thruster_impulse(**_impulses(summary["fuel"]))),
        "rest_time": summary.get("rest_time"),
        "detumble_fuel": summary.get("detumble_fuel"),
    }


def _impulses(fuel: dict) -> dict:
    return {"force_impulse": fuel["force"], "base_torque_impulse": fuel["base_torque"]}


# ----------------------------------------------------------------------------------------
# words and numbers
def spin(m: dict) -> float | None:
    """The post-capture spin of a run: measured if it was, else predicted (None without a capture)."""
    return m["measured_spin"] if m["measured_spin"] is not None else m["predicted_spin"]


def deg_s(rate: float | None) -> str:
    """A rate [rad/s] as a person reads it (the number and its unit never split)."""
    return "—" if rate is None or not math.isfinite(rate) else f"{math.degrees(rate):+.2f}\u00a0°/s"


def seconds(t: float | None) -> str:
    return "—" if t is None else f"{t:.1f}\u00a0s"


def impulse(x: float | None) -> str:
    """A thruster impulse [N s] as a person reads it."""
    return "—" if x is None else f"{x:.3f}\u00a0N·s"


def nms(h: float) -> str:
    """An angular momentum [N m s] as a person reads it."""
    return f"{h:+.4f}\u00a0N·m·s"


OUTCOME_WORDS = {
    "captured": "captured the target",
    "collided": "collided",
    "off_table": "left the table",
    "timeout": f"ran out of time ({P.MAX_EPISODE_STEPS * P.CONTROL_DT:g}\u00a0s)",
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
# what the run's angular momentum shows
def momentum_way(m: dict) -> str:
    """How the chaser's h came out against the target's: ``add`` (the same sign), ``oppose``
    (opposite signs) or ``none`` (one of them carried none)."""
    c, t = m["h_chaser"], m["h_target"]
    if abs(c) < NO_MOMENTUM or abs(t) < NO_MOMENTUM:
        return "none"
    return "add" if c * t > 0 else "oppose"


def way_sentence(m: dict) -> str:
    """Which way the chaser's angular momentum came out against the target's, with the figures."""
    c, t, h = m["h_chaser"], m["h_target"], m["h_total"]
    head = f"Just before the capture, about the combined centre of mass, the chaser had **{nms(c)}**"
    way = momentum_way(m)
    if way == "none":
        return f"{head} and the target **{nms(t)}**: one of them carried almost none, so the total is h = {nms(h)}."
    if way == "add":
        return (
            f"{head}, the same sign as the target's **{nms(t)}**: **they add**, to h = {nms(h)} "
            f"({abs(h) / abs(t):.1f} times the target's)."
        )
    if abs(h) < abs(t):
        return (
            f"{head}, against the target's **{nms(t)}**: **they oppose**, and the chaser cancelled "
            f"{100 * (1 - abs(h) / abs(t)):.0f} % of the target's, leaving h = {nms(h)}."
        )
    return (
        f"{head}, against the target's **{nms(t)}**: **they oppose**, but the chaser's is the larger, so the "
        f"total h = {nms(h)} turns the chaser's way and is {abs(h) / abs(t):.1f} times the target's."
    )


def spin_sentence(m: dict) -> str:
    """What sets the joined pair's spin: ω = h_total / I_total, and the inertia ratio."""
    h, inertia, t = m["h_total"], m["inertia"], m["h_target"]
    return (
        f"What sets the spin: ω = h_total / I_total = {h:+.4f} / {inertia:.3f} kg·m² = **{deg_s(h / inertia)}**. "
        f"The joined pair's moment of inertia about its centre of mass is **{inertia / P.TARGET_INERTIA:.0f} times** "
        f"the target's own ({P.TARGET_INERTIA:.4f}\u00a0kg·m²), so even the target's h alone would spin the "
        f"pair at only h_target / I_total = {deg_s(t / inertia)}."
    )


def bars_sentence(m: dict) -> str:
    """What each body's figure (a bar of the overlay, a line of the plot) includes."""
    own, t = m["target_own_h"], m["h_target"]
    return (
        "Each body's figure (its bar in the presentation overlay, its line in the **Angular momentum** plot) is "
        "its angular momentum about the combined centre of mass: its own spin I ω plus its motion about that "
        f"point, m (r × v). The target's {nms(t)} is its spin I_target ω_target = {nms(own)} and {nms(t - own)} "
        "from its motion about the centre of mass."
    )


def capture_lines(m: dict) -> str:
    """The way and the spin of a captured run (empty without a capture)."""
    if m["outcome"] != "captured":
        return ""
    return f"\n\n{way_sentence(m)} {spin_sentence(m)}"


def survey_sentence() -> str:
    """How the shipped policy's chaser arrives over many starts (:data:`SIGN_SURVEY`)."""
    s = SIGN_SURVEY
    return (
        f"Over {s['episodes']} seeded random starts in the analytic model the shipped policy captured "
        f"{s['captures']} times; its chaser's h had the opposite sign to the target's in {s['opposite']} of them "
        f"({100 * s['opposite'] / s['captures']:.0f} %), and left the pair less than the target's own h in "
        f"{s['smaller']} (`bench/momentum_signs.py`)."
    )
