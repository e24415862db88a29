"""Every lesson's reveal and explanation say what its runs measured: which way the chaser's angular
momentum came out against the target's (about the combined centre of mass), the joined pair's
spin h_total / I_total with its inertia ratio, and the verdict each lesson judges from the figures.

The runs are built as records of real states (the chaser's base turning with the target, or
against it) and measured by :func:`app.lessons.measures.measure`, whose momenta come from the
model (:func:`sim.momentum.angular_momentum`); no server, no browser."""

from __future__ import annotations

import math

import pytest

from app.lessons.content import LESSONS
from app.lessons.measures import SIGN_SURVEY, deg_s, measure, momentum_way, nms
from app.session.telemetry import (
    ACTION_NAMES,
    CHASER_COORDINATES,
    CHASER_RATES,
    EFFORT_NAMES,
    TARGET_POSE,
    TARGET_RATES,
)
from sim import params as P

BY_KEY = {lesson.key: lesson for lesson in LESSONS}
START = P.TABLE4_INITIAL_CONDITIONS["ic2"]


def record(t: float, base_rate: float, target_rate: float, status: str, action, effort) -> dict:
    """One control step's record at the IC 2 pose, the base turning at ``base_rate`` [rad/s]."""
    q = [START[k] for k in ("x_c", "y_c", "q_c", "q1", "q2", "q3")]
    r = dict(zip(CHASER_COORDINATES, q, strict=True))
    r.update(zip(CHASER_RATES, (0.0, 0.0, base_rate, 0.0, 0.0, 0.0), strict=True))
    r.update(zip(TARGET_POSE, (START["x_t"], START["y_t"], START["q_t"]), strict=True))
    r.update(zip(TARGET_RATES, (0.0, 0.0, target_rate), strict=True))
    r.update(zip(ACTION_NAMES, action, strict=True))
    r.update(zip(EFFORT_NAMES, effort, strict=True))
    r.update(time=t, status=status, docking_distance=0.5, fuel_force=0.0, fuel_torque=0.0)
    return r


def run(
    base_rate: float,
    *,
    policy: str = "d4pg",
    outcome: str = "captured",
    action=(0.01, -0.02, 0.003, 0.01, 0.02, -0.01),
    effort=(0.12, -0.25, 0.004, 0.003, 0.002, -0.001),
    detumble: tuple[float | None, float] | None = None,
) -> dict:
    """A run's telemetry: 30 steps approaching with the base at ``base_rate``, then the capture
    (``detumble``: its rest time [s] or None, and its fuel [N s])."""
    target_rate = START["qd_t"]
    records = [record(0.2 * k, base_rate, target_rate, "approaching", action, effort) for k in range(30)]
    if outcome == "captured":
        records.append(record(6.0, 0.01, 0.01, "captured", (0.0,) * 6, (0.0,) * 6))
    summary = {
        "id": 7,
        "policy": policy,
        "outcome": outcome,
        "duration": 6.0,
        "capture_time": 6.0 if outcome == "captured" else None,
        "initial_fields": dict(START),
        "post_capture_rate_predicted": 0.01 if outcome == "captured" else None,
        "post_capture_rate_measured": 0.011 if outcome == "captured" and detumble is None else None,
        "fuel": {"force": 1.5, "base_torque": 0.03, "joint_torque": 0.2},
        "rest_time": None if detumble is None else detumble[0],
        "detumble_fuel": None if detumble is None else detumble[1],
    }
    return {"episode": summary, "records": records}


ADDS = measure(run(+0.3))
OPPOSES = measure(run(-0.02))
OVERSHOOTS = measure(run(-0.6))


def test_the_constructed_runs_come_out_each_way():
    for m, way in ((ADDS, "add"), (OPPOSES, "oppose"), (OVERSHOOTS, "oppose")):
        assert momentum_way(m) == way, (m["h_chaser"], m["h_target"])
    assert abs(OPPOSES["h_total"]) < abs(OPPOSES["h_target"]) < abs(OVERSHOOTS["h_total"])
    assert ADDS["target_own_h"] == pytest.approx(P.TARGET_INERTIA * START["qd_t"])


@pytest.mark.parametrize("lesson", LESSONS, ids=[x.key for x in LESSONS])
def test_each_reveal_says_which_way_the_chasers_momentum_came_out(lesson):
    for m, words in ((ADDS, "they add"), (OPPOSES, "they oppose"), (OVERSHOOTS, "the chaser's is the larger")):
        text = lesson.reveal([m] * len(lesson.runs))
        assert words in text, text
        assert nms(m["h_chaser"]) in text and nms(m["h_target"]) in text and nms(m["h_total"]) in text
        other = "they oppose" if words == "they add" else "they add"
        assert other not in text


def test_the_momentum_reveal_gives_what_sets_the_spin_and_what_the_bars_include():
    lesson = BY_KEY["momentum"]
    text = lesson.reveal([OPPOSES])
    ratio = OPPOSES["inertia"] / P.TARGET_INERTIA
    assert f"{ratio:.0f} times" in text and deg_s(OPPOSES["h_total"] / OPPOSES["inertia"]) in text
    assert deg_s(OPPOSES["h_target"] / OPPOSES["inertia"]) in text, "the spin the target's h alone would give"
    assert f"I_target ω_target = {nms(OPPOSES['target_own_h'])}" in text
    cancelled = 100 * (1 - abs(OPPOSES["h_total"]) / abs(OPPOSES["h_target"]))
    assert f"cancelled {cancelled:.0f} %" in text
    assert "added to" in lesson.explain([ADDS]) and "opposed" in lesson.explain([OPPOSES])
    for explain in (lesson.explain([ADDS]), lesson.explain([OPPOSES])):
        assert "close to zero" not in explain and f"{SIGN_SURVEY['opposite']} of them" in explain


def test_the_pre_rotation_explanation_follows_the_runs_sign():
    lesson = BY_KEY["pre_rotation"]
    assert "cancels" not in lesson.explain([ADDS]) and "adds to the target's" in lesson.explain([ADDS])
    assert "does not add to" in lesson.explain([OPPOSES])
    assert lesson.judge([ADDS]) == 1 and lesson.judge([OPPOSES]) == 0 and lesson.judge([OVERSHOOTS]) == 2


def test_guidance_versus_control_is_judged_from_the_recorded_numbers():
    lesson = BY_KEY["guidance_control"]
    assert lesson.judge([ADDS]) == 1, "outputs unlike the controller's forces: desired accelerations"
    same = (0.05, 0.1, 0.002, 0.01, 0.01, 0.01)
    assert lesson.judge([measure(run(0.3, action=same, effort=same))]) == 0
    assert lesson.judge([measure(run(0.3, action=(0.0,) * 6))]) == 3
    text = lesson.reveal([ADDS])
    assert f"{0.12 / 0.01:.1f} times the desired acceleration" in text
    fuel = 1.5 + 0.03 / P.THRUSTER_LEVER_ARM
    assert f"Fuel used (thruster impulse): {fuel:.3f}\u00a0N·s" in text


def test_learned_versus_classical_compares_the_spin_at_capture_and_says_what_the_detumble_did():
    lesson = BY_KEY["learned_classical"]
    learned = measure(run(0.3))
    classical = measure(run(-0.02, policy="classical", detumble=(3.2, 0.41)))
    text = lesson.reveal([learned, classical])
    assert "at rest 3.2\u00a0s after, 0.410\u00a0N·s" in text and "no thruster acts" in text
    assert "nothing flies after the capture" not in lesson.explain([learned, classical])
    assert "before any thruster acts" in lesson.question
    slow, fast = dict(learned, predicted_spin=0.001), dict(classical, predicted_spin=-0.05)
    assert lesson.judge([slow, fast]) == 0 and lesson.judge([dict(learned, predicted_spin=0.05), classical]) == 1
    assert lesson.judge([learned, classical]) == 2, "the same h/I at capture"
    failed = measure(run(0.3, outcome="timeout"))
    assert lesson.judge([failed, classical]) == 1


def test_beyond_training_and_push_are_judged_from_the_outcome():
    beyond, push = BY_KEY["beyond_training"], BY_KEY["push"]
    assert beyond.judge([measure(run(0.3, outcome="timeout"))]) == 1
    assert beyond.judge([ADDS]) == 0, "0.011 rad/s after a 10 deg/s target"
    spinning = dict(ADDS, measured_spin=0.5 * START["qd_t"])
    assert beyond.judge([spinning]) == 2
    assert push.judge([ADDS]) == 1 and push.judge([measure(run(0.3, outcome="collided"))]) == 0
    assert math.isfinite(ADDS["inertia"]) and ADDS["inertia"] > P.TARGET_INERTIA


def test_the_target_spin_is_the_one_flown_not_the_resets():
    """A spin changed at the set-up (the reset drew IC 2's, the run flew another) is what the reveal quotes."""
    data = run(+0.3)
    flown = -0.5 * START["qd_t"]
    for r in data["records"]:
        if r["status"] != "captured":
            r["qd_t"] = flown
    assert data["episode"]["initial_fields"]["qd_t"] == START["qd_t"] != flown
    assert measure(data)["target_spin"] == flown
    reveal = BY_KEY["momentum"].reveal([measure(data)])
    assert f"{deg_s(flown)} at the start" in reveal and f"{deg_s(START['qd_t'])} at the start" not in reveal
