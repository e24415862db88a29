"""The world registry (app.session.worlds) with real live sessions: ids, caps, the reaper (an
unwatched world is paused, then freed, its episodes kept in the class results), and isolation
(a world whose policy fails, or whose loop is held up, does not slow the class world)."""

from __future__ import annotations

import threading
import time

import pytest
import torch
from support.sessions import NEAR_THE_EDGE, TEST_SESSION
from support.waiting import wait_until

from app.session.live import LiveSession
from app.session.loop import FRAME_PERIOD
from app.session.pacing import REALTIME_WINDOW
from app.session.schemas import ResetRequest
from app.session.worlds import UNWATCHED_PAUSE_S, WorldRefused, WorldRegistry
from policies.d4pg.networks import Actor


@pytest.fixture()
def class_world():
    session = LiveSession(**TEST_SESSION).start()
    yield session
    session.stop()


def registry_of(class_world, **kw) -> WorldRegistry:
    options = kw.pop("options", TEST_SESSION)
    return WorldRegistry(class_world, options, **kw)


def test_ids_are_long_random_and_the_caps_refuse_plainly(class_world):
    worlds = registry_of(class_world, max_worlds=3, per_client=2)
    try:
        a, b = worlds.create("10.0.0.1"), worlds.create("10.0.0.1")
        assert len(a.id) >= 22 and a.id != b.id and worlds.get(a.id) is a  # >= 128 bits, URL-safe
        with pytest.raises(WorldRefused, match="at most 2 each") as refused:
            worlds.create("10.0.0.1")
        assert refused.value.status == 429
        worlds.create("10.0.0.2")
        with pytest.raises(WorldRefused, match="the class is full: 3 private worlds") as refused:
            worlds.create("10.0.0.3")
        assert refused.value.status == 503
        for bad in (None, 3, a.id + "x", a.id[:-1]):
            with pytest.raises(KeyError):
                worlds.get(bad)
        assert (a.session.manual.pilot, b.session.manual.pilot) == ("student 1", "student 2")
    finally:
        worlds.stop()
    assert worlds.worlds() == [] and not a.session.running


def finish_an_episode(session: LiveSession) -> None:
    session.pause()
    session.reset(ResetRequest(initial_conditions=NEAR_THE_EDGE).initial_conditions.si_fields())
    session.apply_impulse("chaser", (-1.0, 0.0))
    while session.snapshot()["outcome"] is None:
        session.step_once()


def test_an_unwatched_world_is_paused_then_freed_its_episodes_kept_for_the_class(class_world):
    worlds = registry_of(class_world, idle_s=60.0)
    try:
        world = worlds.create("10.0.0.1")
        finish_an_episode(world.session)
        world.session.reset("ic1")
        world.session.resume()
        worlds.attach(world)
        t0 = time.monotonic()
        assert worlds.reap(t0 + 3600) == [] and not world.session.snapshot()["paused"]  # a tab watches it
        worlds.detach(world)
        worlds.reap(t0 + UNWATCHED_PAUSE_S + 1)
        assert world.session.snapshot()["paused"] and world.paused_by_reaper
        worlds.attach(world)  # the tab came back (a reload): it flies on
        assert not world.session.snapshot()["paused"]
        worlds.detach(world)
        left = world.last_call
        time.sleep(0.01)
        worlds.get(world.id, call=False)  # the instructor's board looks: that keeps no world
        assert world.last_call == left
        worlds.get(world.id)  # a call does
        assert world.last_call > left
        world.last_call = left
        assert worlds.reap(t0 + 30) == []
        assert worlds.reap(t0 + 61 + UNWATCHED_PAUSE_S) == [world] and worlds.worlds() == []
        assert not world.session.running
        (result,) = worlds.results
        assert result["outcome"] == "off_table" and result["pilot"] == "student 1" and result["world"] == 1
    finally:
        worlds.stop()


def nan_weights(path):
    state = Actor((16, 16)).state_dict()
    state["net.0.weight"][0, 0] = float("nan")
    torch.save(state, path)
    return str(path)


def test_a_failing_or_held_up_world_does_not_slow_the_class_world(class_world, tmp_path):
    worlds = registry_of(class_world, options=dict(TEST_SESSION, policy=nan_weights(tmp_path / "broken.pt")))
    slow = threading.Event()
    try:
        failing, held, slowed = worlds.create("a"), worlds.create("b"), worlds.create("c")
        slowed.session.subscribe(lambda event: time.sleep(0.3))  # its loop delivers events slowly
        assert wait_until(lambda: failing.session.snapshot()["policy"] == "zero", timeout=10)
        assert "'broken' failed" in failing.session.snapshot()["policy_notice"]

        def hold():
            with held.session.lock:  # that world stands still, its lock held
                slow.wait(6.0)

        holder = threading.Thread(target=hold)
        holder.start()
        # The real-time factor is measured over about the last second of the loop (REALTIME_WINDOW):
        # let that window turn over, so that it covers the hold alone, not the moments before it.
        time.sleep(REALTIME_WINDOW * FRAME_PERIOD * 1.2)
        factors = []
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:
            time.sleep(0.25)
            factors.append(class_world.snapshot()["realtime_factor"])
        slow.set()
        holder.join()
        assert min(factors) >= 0.98, factors
        assert slowed.session.snapshot()["realtime_factor"] < 0.98  # the slowed world really was slow
    finally:
        slow.set()
        worlds.stop()
