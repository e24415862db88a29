"""What the viewer adds to the telemetry stream and to a tab's panel (a real server, a real viser
viewer driven by websocket clients, no browser): the instant a replay shows and its end, a
lesson's start, the marker of a watching tab, and the overlay's start and policy controls."""

from __future__ import annotations

import json
import time

import httpx
import pytest
import websockets.sync.client
from support.sessions import TEST_SESSION, finish_an_episode, fresh_episode
from support.viewer_client import gui_update, received, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.viewer.panel.control import IC_LABELS
from app.viewer.panel.gui import WATCHING_CLASS
from app.viewer.scrubber import CURRENT

TOKEN = "viewer-events-token"
GOOD = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def classroom():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


def stream_events(server, kinds: set[str], seconds: float, act) -> list[dict]:
    """The stream's events of ``kinds`` while ``act()`` runs and ``seconds`` after it."""
    url = server.url.replace("http://", "ws://") + "/api/stream"
    found = []
    with websockets.sync.client.connect(url, open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "snapshot"
        act()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                event = json.loads(ws.recv(timeout=max(0.01, end - time.monotonic())))
            except TimeoutError:
                break
            if event["type"] in kinds:
                found.append(event)
    return found


def test_the_stream_follows_a_replay_to_the_instant_shown_and_back_to_live(classroom):
    panel = classroom.viewer.gui.episodes.replay
    with httpx.Client(base_url=classroom.url, headers=GOOD, timeout=30) as api, viewer(classroom, TOKEN) as tab:
        summary = finish_an_episode(api)

        def replay_then_leave():
            tab.send(gui_update(panel.source, value=CURRENT))
            assert wait_until(lambda: panel.source.value == CURRENT, timeout=10)
            tab.send(gui_update(panel.enter, value=True))
            assert wait_until(lambda: panel.scrubber.active, timeout=10)
            time.sleep(0.6)  # the panel refreshes five times a second
            tab.send(gui_update(panel.time, value=1.0))
            assert wait_until(lambda: panel.scrubber.time == 1.0, timeout=10)
            time.sleep(0.6)
            tab.send(gui_update(panel.leave, value=True))
            assert wait_until(lambda: not panel.scrubber.active, timeout=10)

        events = stream_events(classroom, {"replay"}, 1.0, replay_then_leave)
    shown = [e for e in events if e["active"]]
    assert shown and all(e["episode_id"] == summary["id"] for e in shown)
    assert shown[0]["time"] < 1.0 and shown[-1]["time"] == 1.0, "the first instant, then the one scrubbed to"
    assert all(e["duration"] == pytest.approx(summary["duration"], abs=0.21) for e in shown)
    assert events[-1] == {"type": "replay", "active": False}, "told once the viewer is back on the live world"
    assert len(events) == len({tuple(e.values()) for e in events}), "each instant told once"


def test_a_lesson_start_and_its_steps_reach_the_stream(classroom):
    runner = classroom.viewer.lessons
    runner.stop()
    with httpx.Client(base_url=classroom.url, headers=GOOD, timeout=30) as api:

        def start_ask_end():
            assert api.post("/api/lessons/start", json={"lesson": "push"}).status_code == 200
            time.sleep(0.6)
            assert api.post("/api/lessons/advance").status_code == 200
            time.sleep(0.6)
            assert api.post("/api/lessons/stop").status_code == 200

        events = stream_events(classroom, {"lesson"}, 1.0, start_ask_end)
    assert [(e["lesson"], e["step"]) for e in events] == [("push", "set_up"), ("push", "predict"), (None, None)]


def _markers(messages: list[dict]) -> list[str]:
    return [str(m.get("props", {}).get("content", "")) for m in messages if WATCHING_CLASS in str(m)]


def test_only_a_watching_tab_is_marked_with_the_lesson_controls_it_cannot_press(classroom):
    lesson = classroom.viewer.gui.learn.lessons
    with viewer(classroom) as watcher:
        (marker,) = _markers(received(watcher, 2.0))
    for label in (lesson.start.label, lesson.end.label, "Ask the question", "Reveal"):
        assert json.dumps(label) in marker.replace("&quot;", '"'), label
    assert "Answer key for scripts" not in marker, "a watching tab may still press what acts for itself"
    with viewer(classroom, TOKEN) as instructor:
        assert _markers(received(instructor, 2.0)) == [], "the instructor's tab shows every control"


def test_the_overlay_starts_an_episode_and_switches_the_policy(classroom):
    session, control = classroom.session, classroom.viewer.gui.control
    fresh_episode(session)  # running, at 1x, the zero policy
    with viewer(classroom, TOKEN) as tab, viewer(classroom) as watcher:
        assert wait_until(lambda: len(classroom.viewer.server.get_clients()) == 2, timeout=10)
        ids = set(classroom.viewer.server.get_clients())
        (teacher,) = [cid for cid in ids if classroom.guard.steers(cid)]
        (student,) = ids - {teacher}
        for ws in (tab, watcher):
            ws.send(gui_update(control.present, value=True))
        assert wait_until(lambda: control.overlay(teacher) and control.overlay(student), timeout=10)
        mine, theirs = control.overlay(teacher), control.overlay(student)
        snap = session.snapshot()
        start = "ic3" if snap["initial_condition"] == "ic2" else "ic2"  # another start than the one shown
        tab.send(gui_update(mine["start"], value=IC_LABELS[start]))
        assert wait_until(lambda: session.snapshot()["episode_id"] > snap["episode_id"], timeout=10), "it begins now"
        assert session.snapshot()["initial_condition"] == start
        assert wait_until(lambda: theirs["start"].value == IC_LABELS[start], timeout=10), "every overlay follows"
        tab.send(gui_update(mine["policy"], value="classical"))
        assert wait_until(lambda: session.snapshot()["policy"] == "classical", timeout=10)
        dropped = classroom.guard.dropped_messages
        tab.send(gui_update(mine["policy"], value="no-such-policy"))
        watcher.send(gui_update(theirs["policy"], value="zero"))  # a watching tab steers nothing
        assert wait_until(lambda: classroom.guard.dropped_messages >= dropped + 2, timeout=10)
        time.sleep(0.5)
        assert session.snapshot()["policy"] == "classical"
        with httpx.Client(base_url=classroom.url, headers=GOOD, timeout=30) as api:
            assert api.post("/api/policy", json={"name": "zero"}).status_code == 200
        assert wait_until(lambda: mine["policy"].value == "zero", timeout=10), "a change from the API shows"
        assert session.snapshot()["policy"] == "zero"
        before = session.time
        assert wait_until(lambda: session.time > before, timeout=10), "the world runs on"
