"""Private worlds in real Chromium tabs: five tabs each press "My own world" and fly their own
world by keyboard at the same time (manual guidance through the landing page's keys); each world
moves only by its own tab's keys, the names are per world, the class world stays still, and a
reload returns the tab to the same world, its viewer connected again.

Under software WebGL on a shared 2-core machine one viewer frame takes about 40 s to load and
blocks its page meanwhile, so only the first tab loads its world's viewer; the others' frames
are not fetched (their keys and calls are the landing page's own, which is what is checked)."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from support.browser import new_context
from support.sessions import TEST_SESSION
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from sim import params as P

TABS = 5
SMALL = {"width": 900, "height": 560}
HELD = {"KeyL": (0, +1), "KeyJ": (0, -1), "KeyI": (1, +1), "KeyK": (1, -1), None: None}
"""The key each tab holds (the last holds none) and the base axis and sign it commands."""
CLASS_VIEWER = re.compile(r"^http://[^/]+/viser/$")
WORLD_VIEWER = re.compile(r"^http://[^/]+/worlds/")
"""Pages a tab does not load (patterns, so that no other request waits for the test's thread)."""
POST = """async ([path, body]) => (await fetch(window.capturelabWorld.api(path), {
    method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body)})).status"""


@pytest.fixture(scope="module")
def server():
    with PlaygroundServer(ServerOptions(max_worlds=TABS + 1, worlds_per_client=TABS + 1), **TEST_SESSION) as srv:
        yield srv


def own_world_tab(chromium, url: str, contexts: list, scene: bool):
    """A landing-page tab that pressed "My own world" (``scene``: it loads its world's viewer)."""
    context = new_context(chromium, viewport=SMALL)
    contexts.append(context)
    page = context.new_page()
    page.set_default_timeout(120_000)  # software WebGL on a shared machine
    page.route(CLASS_VIEWER, lambda route: route.abort())  # the class world's viewer: not what is tested here
    if not scene:
        page.route(WORLD_VIEWER, lambda route: route.abort())
    page.goto(url)
    page.click("#world-own")
    return page


@pytest.mark.browser
def test_five_tabs_each_fly_their_own_world_by_keyboard_and_a_reload_keeps_it(server, chromium):
    contexts: list = []
    try:
        tabs = [own_world_tab(chromium, f"{server.url}/", contexts, scene=i == 0) for i in range(TABS)]
        for page in tabs:
            page.wait_for_function("() => document.getElementById('viewer').src.includes('/worlds/')")
            page.wait_for_function("() => Object.keys(window.capturelabManual?.keys || {}).length > 0")
        ids = [page.evaluate("() => window.capturelabWorld.id") for page in tabs]
        worlds = [server.worlds.get(world_id) for world_id in ids]
        assert len(set(ids)) == TABS and len(server.worlds.worlds()) == TABS
        for i, page in enumerate(tabs):  # each tab flies by hand under its own pilot's name
            assert page.evaluate(POST, ["/policy", {"name": "manual"}]) == 200
            assert page.evaluate(POST, ["/speed", {"factor": 2.0}]) == 200
            assert page.evaluate(POST, ["/manual/pilot", {"name": f"Pilot {i}"}]) == 200
        scene = tabs[0].locator("#viewer").element_handle().content_frame()  # the one tab drawing its world
        scene.wait_for_function("() => window.__viserMutable?.nodeRefFromName?.['/chaser/body']")
        assert wait_until(lambda: worlds[0].attached == 1, timeout=30) and worlds[1].attached == 0
        for page in tabs:  # a fresh episode in each world (the first minute may be over by now)
            assert page.evaluate(POST, ["/reset", {"preset": "ic1"}]) == 200
        class_q = server.session.generalised_state()[0].copy()
        start = [w.session.generalised_state()[0].copy() for w in worlds]
        for page, key in zip(tabs, HELD, strict=True):
            if key:
                page.keyboard.down(key)

        def commanded(world, key) -> list[float]:
            held = [0.0] * 6
            if key:
                axis, sign = HELD[key]
                held[axis] = sign * P.ACTION_BOUNDS[axis]
            return held

        assert wait_until(
            lambda: all(w.session.manual.state()["held"] == commanded(w, k) for w, k in zip(worlds, HELD, strict=True)),
            timeout=20,
        )
        time.sleep(2.0)
        for page, key in zip(tabs, HELD, strict=True):
            if key:
                page.keyboard.up(key)
        for world, q0, key in zip(worlds, start, HELD, strict=True):
            moved = world.session.generalised_state()[0][:2] - q0[:2]
            if key is None:
                np.testing.assert_allclose(moved, 0.0, atol=1e-9)  # nobody pressed a key for this world
            else:
                axis, sign = HELD[key]
                assert sign * moved[axis] > 0.01 and abs(moved[1 - axis]) < 0.005, (key, moved)
        np.testing.assert_array_equal(server.session.generalised_state()[0], class_q)  # the class world never moved
        assert [w.session.manual.pilot for w in worlds] == [f"Pilot {i}" for i in range(TABS)]
        assert server.session.manual.pilot not in {f"Pilot {i}" for i in range(TABS)}

        first, world = tabs[0], worlds[0]
        src = first.evaluate("() => document.getElementById('viewer').src")
        first.reload()
        first.wait_for_function("() => document.getElementById('viewer').src.includes('/worlds/')")
        assert first.evaluate("() => document.getElementById('viewer').src") == src
        assert first.evaluate("() => window.capturelabWorld.id") == world.id
        assert first.locator("#access").inner_text() == "your own world: you steer it"
        assert wait_until(lambda: world.attached >= 1, timeout=120)  # its viewer is connected again
        assert server.worlds.get(world.id).session.manual.pilot == "Pilot 0"
    finally:
        for context in contexts:
            context.close()
