"""The control step (app.session.control) and the pacing clock (app.session.pacing) on their own:
a real pymunk TwinWorld stepped by hand, no thread, no lock, no wall time."""

from __future__ import annotations

import numpy as np
import pytest

from app.session.control import ControlStep
from app.session.episodes import EpisodeHistory, Phase
from app.session.guidance import Guidance
from app.session.pacing import MAX_FRAME_WALL, PacingClock
from app.session.runs import ACT
from app.session.starts import Starts
from sim import params as P
from sim.twin import TwinWorld


def control_step(policy: str, start: str) -> tuple[ControlStep, list[dict]]:
    world, events = TwinWorld(), []
    control = ControlStep(world, Guidance(policy), EpisodeHistory(3), events.append)
    control.begin_episode(Starts().begin(world, start, None, None, policy))
    return control, events


def test_whole_guidance_steps_observe_act_advance_record_and_queue_one_event_each():
    control, events = control_step("classical", "ic1")
    per_step = control.world.config.substeps_per_step
    assert control.advance(3 * per_step) == pytest.approx(3 * P.CONTROL_DT)
    records = control.episode.records
    assert [r["step"] for r in records] == [1, 2, 3]
    np.testing.assert_allclose([r["time"] for r in records], [0.2, 0.4, 0.6], atol=1e-9)
    assert [e["type"] for e in events] == ["step"] * 3 and [e["record"] for e in events] == records
    steps = control.episode.run.steps
    assert len(steps) == 3 and all(s.kind == ACT for s in steps)
    np.testing.assert_array_equal(steps[-1].values, control.action)  # what the twin was handed is recorded
    assert np.any(control.action != 0)  # the classical guidance commands something from IC 1
    assert control.tracking is not None


def test_a_slice_inside_a_guidance_step_begins_it_once_and_records_it_at_its_end():
    control, events = control_step("zero", "ic1")
    per_step = control.world.config.substeps_per_step
    control.advance(1)
    assert control.substeps_left == per_step - 1 and len(control.episode.run.steps) == 1 and not events
    control.advance(per_step - 2)
    assert control.substeps_left == 1 and not events
    control.finish_step()
    assert control.substeps_left == 0 and len(events) == 1
    assert events[0]["record"]["time"] == pytest.approx(P.CONTROL_DT)


def test_a_capture_is_judged_kept_and_announced_then_the_detumble_flies():
    control, events = control_step("classical", "easy")
    per_step = control.world.config.substeps_per_step
    while control.episode.phase is Phase.RUNNING:
        control.advance(per_step)
    summary = control.episode.summary
    assert summary["outcome"] == "captured" and summary["capture_time"] == pytest.approx(control.world.time, abs=0.2)
    assert control.history.get(control.episode.id) is control.episode
    ends = [e for e in events if e["type"] == "episode_end"]
    assert len(ends) == 1 and ends[0]["episode"]["id"] == control.episode.id
    assert control.episode.phase is Phase.DETUMBLING  # the classical guidance has a post-capture phase
    control.advance(per_step)  # from the still target of the easy start the combined body is already at rest
    assert control.episode.phase is Phase.POST_CAPTURE and control.detumble_state()["rest_time"] == 0.0
    assert control.episode.run.steps[-1].kind == ACT and not np.any(control.action)  # no more guidance


def test_the_pacing_clock_pays_whole_substeps_and_carries_the_fraction():
    clock = PacingClock(0.125, speed=1.5)
    owed = [clock.owed(0.0625) for _ in range(8)]  # 0.75 sub-steps each (exact in binary)
    assert owed == [0, 1, 1, 1, 0, 1, 1, 1]
    assert clock.owed(10.0) == int(MAX_FRAME_WALL * 1.5 / 0.125)  # a stall is not caught up
    clock.measure(0.02, 0.015)  # half the requested 0.03 s
    assert clock.realtime_factor == pytest.approx(0.5)
    clock.restart()
    clock.measure(0.02, 0.03)
    assert clock.realtime_factor == pytest.approx(1.0)
    with pytest.raises(ValueError, match="speed 99.0 is outside"):
        clock.set_speed(99)
