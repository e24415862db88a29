"""The landing page in Chromium, in classroom mode: a lesson that starts brings a watching tab to the
Learn tab without the lesson controls it cannot press, and the side column's "Now" box shows the
replayed instant while the viewer replays an episode, then the live world again."""

from __future__ import annotations

import re

import httpx
import pytest
from support.browser import VIEWPORT, open_landing
from support.sessions import TEST_SESSION, finish_an_episode
from support.viewer_client import gui_update, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.viewer.scrubber import CURRENT

TOKEN = "landing-page-token"
GOOD = {"Authorization": f"Bearer {TOKEN}"}
CLICK_TIMEOUT_MS = 90_000
"""Software WebGL on a busy machine answers slowly."""


@pytest.mark.browser
def test_a_lesson_opens_the_learn_tab_and_the_now_box_follows_a_replay(open_page):
    with (
        PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server,
        httpx.Client(base_url=server.url, headers=GOOD, timeout=30) as api,
    ):
        page, frame = open_landing(open_page, f"{server.url}/", VIEWPORT, timeout_ms=CLICK_TIMEOUT_MS)
        assert wait_until(lambda: page.locator("#access").inner_text() == "watching (read-only)", timeout=20)
        learn = frame.get_by_role("tab", name="Learn")
        assert learn.get_attribute("aria-selected") != "true", "the panel opens on the Control tab"

        assert api.post("/api/lessons/start", json={"lesson": "push"}).status_code == 200
        assert wait_until(lambda: learn.get_attribute("aria-selected") == "true", timeout=30), "it follows the lesson"
        assert wait_until(lambda: frame.get_by_text("Step 1 of 5", exact=False).count() > 0, timeout=20)
        for name in ("Start lesson", "Ask the question", "End lesson"):
            button = frame.get_by_role("button", name=name, exact=True, include_hidden=True)
            assert wait_until(lambda b=button: b.count() == 1 and b.is_hidden(), timeout=20), name
        lesson = frame.get_by_role("combobox", name="Lesson", include_hidden=True)
        assert wait_until(lambda: lesson.count() == 1 and lesson.is_hidden(), timeout=20), "the lesson dropdown"
        assert frame.get_by_role("button", name="Answer key for scripts").is_visible(), "what acts for this tab stays"
        assert api.post("/api/lessons/stop").status_code == 200

        summary = finish_an_episode(api)
        panel = server.viewer.gui.episodes.replay
        with viewer(server, TOKEN) as instructor:  # the instructor's tab replays it
            instructor.send(gui_update(panel.source, value=CURRENT))
            assert wait_until(lambda: panel.source.value == CURRENT, timeout=10)
            instructor.send(gui_update(panel.enter, value=True))
            assert wait_until(lambda: panel.scrubber.active, timeout=10)
            instructor.send(gui_update(panel.time, value=2.0))
            shown = lambda: page.locator("#r-time").inner_text()  # noqa: E731
            assert wait_until(lambda: shown().startswith("2.0 s of "), timeout=20), shown()
            assert re.fullmatch(rf"2\.0 s of {summary['duration']:.1f} s \(replay\)", shown()), shown()
            assert page.locator("#r-status").inner_text() == "replay: approaching"
            assert page.locator("#r-episode").inner_text() == f"#{summary['id']} (replay)"
            instructor.send(gui_update(panel.leave, value=True))
            assert wait_until(lambda: "replay" not in page.locator("#r-episode").inner_text(), timeout=20)
        assert page.locator("#r-time").inner_text() == f"{server.session.snapshot()['time']:.1f} s"
        assert page.locator("#r-status").inner_text() == "off table", "the live world's own result again"
