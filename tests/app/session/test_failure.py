"""Why an episode failed (app.session.failure), one test per failure kind, each from a real run:
a pymunk TwinWorld stepped by hand through the control step (app.session.control), pushed as the
session pushes it, no thread; the line is checked against the run's own figures."""

from __future__ import annotations

import html
import math
import re

import httpx
import numpy as np
import pytest
from support.sessions import TEST_SESSION, finish_an_episode

from app.server import PlaygroundServer
from app.session.control import ControlStep
from app.session.episodes import EpisodeHistory, Phase
from app.session.guidance import Guidance
from app.session.starts import Starts
from app.viewer.panel.episodes import history_markdown
from app.viewer.panel.gui import episode_notice
from app.viewer.presentation import hud_html
from sim import params as P
from sim.twin import TwinWorld

CHASER_MASS = float(P.BODY_MASSES.sum())
"""Base and arm together [kg]."""


def fly(
    policy: str,
    start,
    *,
    push_at: float | None = None,
    impulse=(0.0, 0.0),
    target_spin=None,
    realism: str = "ideal",
    commands: tuple[tuple[float, tuple], ...] = (),
) -> ControlStep:
    """``policy`` from ``start`` to the episode's end in the twin under ``realism``; at ``push_at``
    [s] the chaser's base is given ``impulse`` [N s] and the perturbation logged, as the session's
    impulse does; with ``manual``, each (time [s], desired accelerations (6,)) of ``commands`` is
    held from that time on, as a person's keys are."""
    world = TwinWorld(realism=realism)
    control = ControlStep(world, Guidance(policy), EpisodeHistory(3), lambda event: None)
    control.begin_episode(Starts().begin(world, start, None, target_spin, policy))
    per_step = world.config.substeps_per_step
    pending = list(commands)
    while control.episode.phase is Phase.RUNNING:
        if push_at is not None and world.time >= push_at:
            world.apply_impulse("chaser", np.array(impulse))
            control.perturbed("impulse", body="chaser", impulse=list(impulse))
            push_at = None
        while pending and world.time >= pending[0][0]:
            control.guidance.manual.set_command(pending.pop(0)[1])
        control.advance(per_step)
    return control


def fields(**changes) -> dict:
    start = dict(x_c=1.2, y_c=1.2, q_c=0.0, q1=0.0, q2=0.0, q3=0.0, x_t=2.3, y_t=1.2, q_t=0.0, qd_t=0.0)
    return {**start, **changes}


def test_a_collision_says_what_touched_what_where_and_how_fast():
    impulse = (0.6, 0.0)
    control = fly("zero", fields(), push_at=0.4, impulse=impulse)
    summary = control.episode.summary
    assert summary["outcome"] == "collided"
    why = summary["why"]
    found = re.fullmatch(
        r"Collision: (the [a-z'\- ]+) touched (the [a-z'\- ]+) at \((\d\.\d\d), (\d\.\d\d)\)\xa0m, (\d+)\xa0cm from the "
        r"docking port, closing at (\d+)\xa0mm/s\.",
        why,
    )
    assert found, why
    assert found[1] in ("the chaser's base", "the end-effector", "the elbow")
    speed = 1000 * impulse[0] / CHASER_MASS  # the pushed chaser drifts at this into a target at rest
    assert int(found[6]) == pytest.approx(speed, rel=0.35), (why, speed)
    x, y = float(found[3]), float(found[4])
    assert 1.2 < x < 2.3 and abs(y - 1.2) < 0.3, "between the two platforms"


def test_leaving_the_table_names_the_body_the_edge_and_the_push_before():
    control = fly("zero", fields(x_c=0.3), push_at=1.0, impulse=(-0.8, 0.0))
    summary = control.episode.summary
    assert summary["outcome"] == "off_table"
    why = summary["why"]
    assert why.startswith("Off the table: the chaser left over the table's left edge at ("), why
    push = control.episode.perturbation_log[0]["time"]
    after = summary["duration"] - push
    assert f"{after:.1f}\xa0s after the impulse on the chaser at t = {push:.1f}\xa0s" in why
    assert f"at t = {summary['duration']:.1f}\xa0s" in why


def test_a_timeout_gives_the_closest_approach_and_what_held_it_back():
    spin = 1.5 * P.TARGET_SPIN_TRAINING_RANGE
    control = fly("zero", "ic1", target_spin=spin)
    summary, records = control.episode.summary, control.episode.records
    assert summary["outcome"] == "timeout"
    why = summary["why"]
    closest = min(records, key=lambda r: r["docking_distance"])
    assert why.startswith(
        f"Timed out after {summary['duration']:.0f}\xa0s: closest approach "
        f"{100 * closest['docking_distance']:.1f}\xa0cm at t = {closest['time']:.1f}\xa0s"
    ), why
    assert f"the target spun at {math.degrees(spin):+.1f}\xa0°/s, beyond the" in why
    assert "the `zero` policy never thrusts" in why
    assert "plume" not in why and "friction" not in why, "the ideal twin has neither"
    assert "touched" not in why, "the arm never reached the target"


def test_a_timeout_under_plumes_names_their_impulse_on_the_target():
    """A base fired away from the target for 1 s (its jets' exhaust toward the target), then
    braked, then left to coast: the plumes of the first burst push the target."""
    away, brake = P.ACTION_BOUNDS[0], -P.ACTION_BOUNDS[0]
    commands = ((0.0, (-away, 0, 0, 0, 0, 0)), (1.0, (-brake, 0, 0, 0, 0, 0)), (2.0, (0, 0, 0, 0, 0, 0)))
    control = fly("manual", fields(), realism="plume", commands=commands)
    summary = control.episode.summary
    assert summary["outcome"] == "timeout", summary
    impulse = control.world.lab_readout()["linear_impulse"]["plume"]
    plume = 1000 * float(np.hypot(*impulse))
    assert plume > 1.0, "the burst's plumes reached the target"
    assert f"the thruster plumes pushed the target with {plume:.1f}\xa0mN·s" in summary["why"], summary["why"]
    assert "friction" not in summary["why"] and "beyond the" not in summary["why"]


def test_a_timeout_under_joint_friction_names_the_arms_tracking_error():
    """The shoulder commanded gently for the whole episode: the joints' Coulomb friction holds it
    back, and the line gives by how much, from the recorded rates."""
    gentle = 0.2 * P.ACTION_BOUNDS[3]
    commands = ((0.0, (0, 0, 0, gentle, -gentle, gentle)),)
    control = fly("manual", fields(), realism="joint_friction", commands=commands)
    summary, records = control.episode.summary, control.episode.records
    assert summary["outcome"] == "timeout", summary
    rates = np.array([[r[k] for k in ("qd1", "qd2", "qd3")] for r in records])  # [rad/s]
    desired = np.array([[r[k] for k in ("a_1", "a_2", "a_3")] for r in records])[1:]  # [rad/s^2]
    share = np.mean(np.abs(np.diff(rates, axis=0) / P.CONTROL_DT - desired)) / np.mean(np.abs(desired))
    assert share > 0.25, "friction held the joints well short of their command"
    assert f"the arm's joints missed their commanded accelerations by {100 * share:.0f} %" in summary["why"]
    assert "plume" not in summary["why"]


def test_a_timeout_after_the_arm_touched_the_target_says_so_and_how_fast_it_drifts():
    """The arm held out level beside a spinning target: its corners strike link 3 and the pushed
    target drifts; the line counts the touches from the twin's contact log and gives the drift."""
    start = fields(x_c=1.6, y_c=1.05, q1=-1.45, x_t=2.48, qd_t=math.radians(10.0))
    control = fly("zero", start)
    summary, telemetry = control.episode.summary, control.world.telemetry()
    assert summary["outcome"] == "timeout", summary
    touches = [
        c for c in telemetry["contacts"] if c["event"] == "begin" and set(c["bodies"]) & {"link1", "link2", "link3"}
    ]
    drift = float(np.hypot(*telemetry["state"]["target_velocity"][:2]))
    assert len(touches) >= 2 and drift > 0.002, (touches, drift)
    assert all("target" in c["bodies"] for c in touches)
    assert (
        f"the arm's links touched the target {len(touches)} times, and it was drifting at {100 * drift:.1f}\xa0cm/s "
        "at the end" in summary["why"]
    ), summary["why"]


def test_the_line_reaches_the_api_the_notice_the_overlay_and_the_episode_list():
    with PlaygroundServer(**TEST_SESSION) as server, httpx.Client(base_url=server.url, timeout=30) as api:
        summary = finish_an_episode(api)  # pushed off the table's left edge through the API
        listed = api.get("/api/episodes").json()
    why = summary["why"]
    assert summary["outcome"] == "off_table" and why.startswith("Off the table: the chaser left over the table's left")
    assert "after the impulse on the chaser at t = " in why
    assert [e["why"] for e in listed if e["id"] == summary["id"]] == [why]
    assert why in episode_notice(summary)[1]
    assert f"- {summary['id']}: {why}" in history_markdown([summary])
    snap = {**server.session.snapshot(), "outcome": "off_table"}
    assert f"<div data-hud='why'>{html.escape(why)}</div>" in hud_html(snap, "off the table", why)
