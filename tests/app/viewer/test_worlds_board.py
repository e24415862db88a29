"""The class board page in real Chromium: it shows every private world's live picture and name
with the instructor's token, a click spotlights a world (the class world's view follows it) and
a second click releases it, and without the token it says so."""

from __future__ import annotations

import httpx
import pytest
from support.sessions import TEST_SESSION
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions

TOKEN = "board-browser-token"


@pytest.mark.browser
def test_the_board_shows_every_world_and_a_click_spotlights_it(chromium):
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        ids = [httpx.post(f"{server.url}/api/worlds", timeout=30).json()["id"] for _ in range(2)]
        context = chromium.new_context(viewport={"width": 900, "height": 600})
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
