"""LiveSession (app.session.live) on the real pymunk twin: the real-time loop, the guidance cadence,
pause/step, bad input, events, episode history and auto-restart, and concurrent callers."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from pydantic import TypeAdapter
from support.waiting import wait_until

from app.session.limits import SPEED_RANGE, TARGET_SPIN_LIMIT
from app.session.live import LiveSession
from app.session.telemetry import RECORD_KEYS, EpisodeSummary, Snapshot, StepRecord
from app.viewer.panel.learn import learn_markdown
from sim import params as P


def world_is_finite(session: LiveSession) -> bool:
    return all(np.isfinite(a).all() for a in session.generalised_state())


@pytest.fixture()
def session():
    s = LiveSession("zero", initial_condition="ic1", auto_restart=False)
    yield s
    s.stop()


def test_loop_keeps_real_time_and_acts_on_guidance_boundaries(session):
    records = []
    session.subscribe(lambda e: records.append(e["record"]) if e["type"] == "step" else None)
    session.set_speed(4.0)
    session.start()
    t_wall = time.monotonic()
    assert wait_until(lambda: session.snapshot()["time"] >= 4.0, timeout=15.0)
    elapsed = time.monotonic() - t_wall
    assert elapsed == pytest.approx(1.0, rel=0.5)  # 4 simulated seconds at 4x
    times = np.array([r["time"] for r in records])
    np.testing.assert_allclose(np.diff(times), P.CONTROL_DT, atol=1e-9)
    assert session.snapshot()["realtime_factor"] > 0.8


def test_pause_holds_the_world_and_step_advances_exactly_one_guidance_step(session):
    session.start()
    assert wait_until(lambda: session.snapshot()["time"] > 0.3)
    session.pause()
    t0 = session.snapshot()["time"]
    time.sleep(0.3)
    assert session.snapshot()["time"] == t0
    record = session.step_once()
    t1 = session.snapshot()["time"]
    assert record["time"] == pytest.approx(t1)
    assert 0 < t1 - t0 <= P.CONTROL_DT + 1e-9
    assert session.step_once()["time"] == pytest.approx(t1 + P.CONTROL_DT)
    session.resume()
    assert wait_until(lambda: session.snapshot()["time"] > t1 + 0.5)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s: s.set_speed(float("nan")), "speed"),
        (lambda s: s.set_speed(SPEED_RANGE[1] * 2), "speed"),
        (lambda s: s.set_speed("fast"), "speed"),
        (lambda s: s.set_target_spin(float("inf")), "target spin"),
        (lambda s: s.set_target_spin(TARGET_SPIN_LIMIT * 1.01), "target spin"),
        (lambda s: s.reset("ic7"), "ic7"),
        (lambda s: s.reset("random", seed=-1), "seed"),
        (lambda s: s.reset({"x_c": 1.0}), "missing"),
        (lambda s: s.reset({**P.TABLE4_INITIAL_CONDITIONS["ic1"], "q1": 2.0}), "q1"),
        (lambda s: s.set_policy("no-such-policy"), "no-such-policy"),
        (lambda s: s.set_paused("yes"), "paused"),
        (lambda s: s.grab("antenna", (1.0, 1.0)), "antenna"),
        (lambda s: s.grab("chaser", (float("nan"), 1.0)), "grab point"),
        (lambda s: s.grab("chaser", (3.0, 2.0)), "grab point"),
        (lambda s: s.drag_to((1.0, 1.0)), "nothing is grabbed"),
        (lambda s: s.set_pose("chaser", 3.49, 1.2, 0.0), "table"),
        (lambda s: s.set_pose("chaser", 2.3, 1.2, 0.0), "overlap"),
        (lambda s: s.set_pose("moon", 1.0, 1.0, 0.0), "moon"),
        (lambda s: s.apply_impulse("chaser", (5.0, 0.0)), "impulse"),
        (lambda s: s.release_capture(), "not captured"),
    ],
)
def test_bad_input_is_refused_by_name_and_never_reaches_the_world(session, call, message):
    session.set_speed(10.0)
    session.start()
    before = session.snapshot()
    with pytest.raises(ValueError, match=message):
        call(session)
    assert world_is_finite(session)
    after = session.snapshot()
    assert (after["episode_id"], after["speed"], after["policy"]) == (before["episode_id"], 10.0, "zero")
    assert wait_until(lambda: session.snapshot()["time"] > after["time"] + 0.2)  # the loop still runs


def test_reset_choices_and_seeds(session):
    ic3 = P.TABLE4_INITIAL_CONDITIONS["ic3"]
    snap = session.reset("ic3")
    assert (snap["initial_condition"], snap["time"]) == ("ic3", 0.0)
    assert (snap["chaser"]["x"], snap["chaser"]["y"]) == pytest.approx((ic3["x_c"], ic3["y_c"]))
    assert snap["target_spin"] == pytest.approx(ic3["qd_t"])
    a = session.reset("random", seed=7)
    b = session.reset("random", seed=7)
    c = session.reset("random")
    assert a["chaser"] == b["chaser"] and a["seed"] == 7
    assert c["seed"] is not None and c["chaser"] != a["chaser"]
    assert session.reset()["initial_condition"] == "random"  # the choice persists
    assert session.snapshot()["episode_id"] == 6  # the first episode plus five resets


def test_timeout_is_recorded_in_history_and_auto_restart_starts_the_next_episode():
    s = LiveSession("zero", initial_condition="ic2", auto_restart=True, restart_delay_s=0.2, history_limit=2)
    events = []
    s.subscribe(events.append)
    try:
        s.pause()
        last = [s.step_once() for _ in range(P.MAX_EPISODE_STEPS)][-1]
        assert last["status"] == "timeout"
        with pytest.raises(ValueError, match="over"):
            s.step_once()
        (episode,) = s.episodes()
        assert episode["outcome"] == "timeout" and episode["steps"] == P.MAX_EPISODE_STEPS
        assert episode["duration"] == pytest.approx(P.MAX_EPISODE_STEPS * P.CONTROL_DT)
        assert len(s.episode(episode["id"])["records"]) == P.MAX_EPISODE_STEPS
        assert [e["episode"]["outcome"] for e in events if e["type"] == "episode_end"] == ["timeout"]
        with pytest.raises(KeyError):
            s.episode(99)
        s.start()
        time.sleep(0.5)
        assert s.snapshot()["episode_id"] == 1  # no restart while paused: a person may be looking at it
        s.resume()
        assert wait_until(lambda: s.snapshot()["episode_id"] == 2, timeout=5.0)
        assert s.snapshot()["phase"] == "running"
    finally:
        s.stop()


def test_paper_perturbations_change_the_world(session):
    session.reset("ic2")
    session.pause()
    for _ in range(3):
        session.step_once()
    vy = session.snapshot()["chaser"]["vy"]
    session.push_chaser()
    assert session.snapshot()["chaser"]["vy"] == pytest.approx(vy - 0.05, abs=0.01)
    turn_before = session.snapshot()["target"]["angle"]
    session.stop_target_spin()
    snap = session.snapshot()
    assert snap["target_spin"] == 0.0
    assert abs(abs(snap["target"]["angle"] - turn_before) - math.radians(60)) < 1e-6
    assert session.step_once()["perturbations"] == 2


def test_a_drag_pulls_with_a_bounded_force_and_the_policy_keeps_acting():
    s = LiveSession("random", initial_condition="ic1", auto_restart=False)
    try:
        s.pause()
        x0 = s.snapshot()["chaser"]["x"]
        s.grab("chaser", (x0, 1.2))
        s.drag_to((x0 + 0.5, 1.2))
        records = [s.step_once() for _ in range(5)]  # 1 s
        assert all(r["grabbed"] == "chaser" for r in records)
        assert any(abs(r["a_x"]) > 0 for r in records)
        dx = records[-1]["x_c"] - x0
        # a force of at most drag_force_limit on the 12 kg chaser (plus a little thrust) for 1 s
        assert 0.05 < dx < 0.5 * (s.drag_force_limit / P.CHASER_ARM_MASS + 0.1) * 1.0**2
        assert s.frame().drag is not None
        assert s.release_grab() and s.frame().drag is None
    finally:
        s.stop()


def test_concurrent_callers_never_tear_the_world():
    s = LiveSession("random", initial_condition="ic1", speed=10.0, auto_restart=True, restart_delay_s=0.1)
    errors, stop = [], threading.Event()

    def hammer(seed):
        rng = np.random.default_rng(seed)
        while not stop.is_set():
            try:
                k = rng.integers(6)
                if k == 0:
                    s.set_target_spin(rng.uniform(-0.5, 0.5))
                elif k == 1:
                    s.set_speed(rng.choice([0.25, 1.0, 10.0, 99.0, float("nan")]))
                elif k == 2:
                    c = s.snapshot()["chaser"]
                    s.grab("chaser", (c["x"], c["y"]))
                    s.drag_to((c["x"] + rng.uniform(-0.2, 0.2), c["y"] + rng.uniform(-0.2, 0.2)))
                elif k == 3:
                    s.release_grab()
                elif k == 4:
                    s.set_pose("target", 2.3, 1.2, rng.uniform(-3, 3))
                else:
                    s.frame(), s.records(), s.episodes()
            except ValueError:
                pass
            except Exception as exc:  # anything else is a bug
                errors.append(exc)

    s.start()
    threads = [threading.Thread(target=hammer, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    time.sleep(2.0)
    stop.set()
    for t in threads:
        t.join()
    try:
        assert errors == []
        assert world_is_finite(s)
        t0 = s.snapshot()["time"]
        assert wait_until(lambda: s.snapshot()["time"] != t0)
        assert s.running
    finally:
        s.stop()


def test_listener_errors_do_not_stop_the_loop(session):
    def broken(event):
        raise RuntimeError("listener bug")

    session.subscribe(broken)
    got = []
    unsubscribe = session.subscribe(got.append)
    session.start()
    assert wait_until(lambda: len(got) >= 3)
    unsubscribe()
    n = len(got)
    time.sleep(0.5)
    assert len(got) == n and session.running


def test_snapshot_records_and_summaries_have_exactly_the_declared_keys(session):
    """The formats are declared once (app.session.telemetry); what the session builds must match them."""
    session.pause()
    record = session.step_once()
    assert list(record) == list(RECORD_KEYS) == list(StepRecord.__annotations__)
    assert set(session.snapshot()) == set(Snapshot.__annotations__)
    TypeAdapter(Snapshot).validate_python(session.snapshot(), strict=True)
    TypeAdapter(StepRecord).validate_python(record, strict=True)
    session.set_pose("chaser", 0.3, 1.2, 0.0)
    session.apply_impulse("chaser", (-1.0, 0.0))
    while session.snapshot()["outcome"] is None:
        session.step_once()
    (summary,) = session.episodes()
    assert set(summary) == set(EpisodeSummary.__annotations__)
    TypeAdapter(EpisodeSummary).validate_python(summary, strict=True)


def test_panel_text_is_built_from_the_constants():
    text = learn_markdown()
    assert "${" not in text and f"within {100 * P.DOCKING_RADIUS:g} cm" in text
    assert f"±{math.degrees(P.JOINT_LIMIT):.0f}°" in text
