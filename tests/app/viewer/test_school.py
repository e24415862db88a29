"""The panel's School tab on a real server (viser, the relay, a viewer client speaking viser's
protocol, no browser): it lists every rung of the flight school with the ladder's own text, a
rung's button starts that rung exactly as the API does, the tab shows this world's best manual
score per rung and the class leaderboard per rung; a watching tab's press and a malformed one
are dropped."""

from __future__ import annotations

import httpx
import pytest
from support.sessions import TEST_SESSION, fresh_episode
from support.viewer_client import gui_update, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.ladder import RUNGS, rung
from app.session.limits import EASY_START_FIELDS, MAX_STEPS_PER_REQUEST

TOKEN = "school-test-token"


@pytest.fixture(scope="module")
def live():
    with PlaygroundServer(ServerOptions(worlds_per_client=4), **TEST_SESSION) as server:
        yield server


def fly_off_the_table(api, base: str, name: str) -> dict:
    """Fly rung ``name`` by hand with one push along -x until the episode ends; its last state."""
    assert api.post(f"{base}/policy", json={"name": "manual"}).status_code == 200
    assert api.post(f"{base}/ladder", json={"rung": name}).status_code == 200
    api.post(f"{base}/pause")
    push = {"kind": "impulse", "body": "chaser", "impulse_x": -1.0, "impulse_y": 0.0}
    assert api.post(f"{base}/perturb", json=push).status_code == 200
    for _ in range(10):
        state = api.post(f"{base}/step", json={"steps": MAX_STEPS_PER_REQUEST}).json()["state"]
        if state["outcome"] is not None:
            return state
    raise AssertionError("the episode did not end")


def test_the_school_tab_lists_every_rung_and_its_buttons_start_them(live):
    school, session = live.viewer.gui.school, live.session
    fresh_episode(session)
    assert list(school.buttons) == [r.name for r in RUNGS]
    assert [line.content for line in school.lines.values()] == [r.teaches for r in RUNGS], "the ladder's own text"
    with viewer(live) as ws:
        before = session.snapshot()["episode_id"]
        ws.send(gui_update(school.buttons["far"], value=True))
        assert wait_until(lambda: session.snapshot()["episode_id"] > before, timeout=10)
        snap = session.snapshot()
        assert snap["chaser"]["x"] == pytest.approx(EASY_START_FIELDS["x_c"] - 0.5, abs=1e-6), "the far rung's start"
        assert rung("far").start["x_c"] == pytest.approx(snap["chaser"]["x"], abs=1e-6)
        before = snap["episode_id"]
        ws.send(gui_update(school.buttons["ic3"], value=True))
        assert wait_until(lambda: session.snapshot()["initial_condition"] == "ic3", timeout=10)
        assert session.snapshot()["episode_id"] == before + 1
        dropped = live.guard.dropped_messages
        ws.send(gui_update(school.buttons["ic2"], value="yes"))  # not a press: the button's rule refuses it
        assert wait_until(lambda: live.guard.dropped_messages > dropped, timeout=10)
        assert session.snapshot()["initial_condition"] == "ic3"


def test_the_school_tab_shows_this_worlds_best_and_the_class_leaderboard(live):
    school = live.viewer.gui.school
    with httpx.Client(base_url=live.url, timeout=30.0) as api:
        base = f"/api/worlds/{api.post('/api/worlds').json()['id']}"
        api.post(f"{base}/manual/pilot", json={"name": "Ada"})
        theirs = fly_off_the_table(api, base, "far")
        number = api.get("/api/worlds").json()["worlds"][0]["number"]
        ours = fly_off_the_table(api, "/api", "slow-spin")  # the class world's own run
        api.post("/api/policy", json={"name": "zero"})
    shows = f"Class: 1. Ada (world {number}) {theirs['episode_return']:+.1f}."
    assert wait_until(lambda: shows in school.scores["far"].content, timeout=10), school.scores["far"].content
    assert "This world's best: none yet." in school.scores["far"].content, "the class world flew none there"
    best = f"This world's best: **{ours['episode_return']:+.1f}** (off the table, episode {ours['episode_id']})."
    assert wait_until(lambda: best in school.scores["slow-spin"].content, timeout=10)
    assert "Class: nobody yet." in school.scores["slow-spin"].content, "no private world flew it"


def test_a_watching_tab_cannot_start_a_rung():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as classroom:
        school, session = classroom.viewer.gui.school, classroom.session
        before = session.snapshot()["episode_id"]
        with viewer(classroom) as ws:  # no token: it watches
            dropped = classroom.guard.dropped_messages
            ws.send(gui_update(school.buttons["easy"], value=True))
            assert wait_until(lambda: classroom.guard.dropped_messages > dropped, timeout=10)
        assert session.snapshot()["episode_id"] == before
