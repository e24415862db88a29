"""The class board page in real Chromium: it shows every private world's live picture and name
with the instructor's token, a click spotlights a world (the class world's view follows it) and
a second click releases it, and without the token it says so."""

from __future__ import annotations

import math

import httpx
import pytest
from support.browser import new_context
from support.sessions import TEST_SESSION
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions

TOKEN = "board-browser-token"


@pytest.mark.browser
def test_the_board_shows_every_world_and_a_click_spotlights_it(chromium):
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        ids = [httpx.post(f"{server.url}/api/worlds", timeout=30).json()["id"] for _ in range(2)]
        context = new_context(chromium, viewport={"width": 900, "height": 600})
        try:
            page = context.new_page()
            page.set_default_timeout(60_000)
            page.goto(f"{server.url}/class")
            page.wait_for_function("() => document.getElementById('board-status').textContent.includes('token')")
            page.goto(f"{server.url}/class?token={TOKEN}")
            page.wait_for_function("() => document.querySelectorAll('.world img[src^=\"blob:\"]').length === 2")
            assert TOKEN not in page.url  # kept for the tab, out of the address bar
            names = page.locator(".world .name").all_inner_texts()
            assert names == ["1. student 1", "2. student 2"]
            page.locator(".world").nth(1).click()
            assert wait_until(lambda: server.worlds.spotlight == ids[1], timeout=10)
            page.wait_for_function("() => document.querySelectorAll('.world.spotlit').length === 1")
            assert server.viewer.follow() is not None
            page.locator(".world").nth(1).click()
            assert wait_until(lambda: server.worlds.spotlight is None, timeout=10)
        finally:
            context.close()


@pytest.mark.browser
def test_show_results_plots_each_worlds_measured_spin_against_the_predicted_and_its_capture_time(chromium):
    with (
        PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server,
        httpx.Client(base_url=server.url, timeout=30) as api,
    ):
        ids = [api.post("/api/worlds").json()["id"] for _ in range(3)]
        for world in ids[:2]:  # two captures with the learned policy; the third world finishes nothing
            for path, body in (
                ("/policy", {"name": "d4pg"}),
                ("/speed", {"factor": 10}),
                ("/reset", {"preset": "easy"}),
            ):
                assert api.post(f"/api/worlds/{world}{path}", json=body).status_code == 200
        captured = lambda w: [e for e in api.get(f"/api/worlds/{w}/episodes").json() if e["outcome"] == "captured"]  # noqa: E731
        assert wait_until(lambda: all(captured(w) for w in ids[:2]), timeout=60)
        context = new_context(chromium, viewport={"width": 1100, "height": 800})
        try:
            page = context.new_page()
            page.set_default_timeout(60_000)
            page.goto(f"{server.url}/class?token={TOKEN}")
            page.get_by_role("button", name="Show results").click()
            page.wait_for_function("() => document.querySelectorAll('#spin-plot circle').length === 2")
            rows = api.get("/api/class/collect", headers={"Authorization": f"Bearer {TOKEN}"}).json()["rows"]
            assert len(rows) == 2 and page.locator("#results tbody tr").count() == 2
            for row in rows:
                dot = page.locator(f"#spin-plot circle[data-world='{row['world']}']")
                assert float(dot.get_attribute("data-predicted")) == pytest.approx(
                    math.degrees(row["post_capture_rate_predicted"]), abs=1e-3
                )
                measured = float(dot.get_attribute("data-measured"))
                assert measured == pytest.approx(math.degrees(row["post_capture_rate_measured"]), abs=0.05)
                when = page.locator(f"#time-plot circle[data-world='{row['world']}']")
                assert float(when.get_attribute("data-time")) == pytest.approx(row["capture_time"], abs=0.01)
        finally:
            context.close()
