"""Shared fixtures: a real playground server and real Debian Chromium driven by Playwright.

Browser fixtures (reusable by every browser test):

* ``chromium``: one headless Chromium for the whole session (skips when it is not installed);
* ``open_page(url, viewport=...)``: a fresh tab on ``url`` whose requests are logged in
  ``page.requests`` (every URL, websockets included), waiting until viser has connected;
* ``playground``: a started :class:`app.serve.PlaygroundServer` on a free loopback port
  (zero policy, Table 4 IC 1, no auto-restart); ``playground_page``: a tab on it;
* ``shared_playground``: the same, ``(server, page)``, shared by a module (see :func:`fresh_start`);
* ``out_dir``: ``out/`` at the repository root (gitignored), for pictures a person looks at.

Helpers: :func:`wait_until`, :func:`wait_for_still_camera`, :func:`node_screen_point`, :func:`drag_mouse`.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Flags from shared/reference/viser-notes.md: no sandbox in containers, software WebGL, no
background traffic (so the no-external-request check sees only the page's own requests)."""
VIEWPORT = {"width": 1100, "height": 720}
REPO_ROOT = Path(__file__).resolve().parents[1]


def wait_until(predicate: Callable[[], object], timeout: float = 10.0, interval: float = 0.05):
    """Poll ``predicate`` until it returns something truthy (returned) or ``timeout`` [s] passes (None)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            return None
        time.sleep(interval)


JS_NODE_SCREEN_POINT = """([name, offset]) => {
  const m = window.__viserMutable, node = m?.nodeRefFromName?.[name];
  if (!node || !m.camera) return null;
  const v = new m.camera.position.constructor(offset[0], offset[1], 0);
  node.localToWorld(v);          // the node's frame -> three.js world (viser turns +z up into +y up)
  m.camera.updateMatrixWorld();  // the camera's matrices are refreshed lazily by its controls
  v.project(m.camera);
  const r = m.canvas.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
}"""


def node_screen_point(page, name: str, offset=(0.0, 0.0)) -> tuple[float, float] | None:
    """Page coordinates [px] of a point given in scene node ``name``'s frame [m] (default its origin), or None."""
    return page.evaluate(JS_NODE_SCREEN_POINT, [name, list(offset)])


JS_CAMERA_POSITION = """() => {
  const c = window.__viserMutable?.camera;
  return c ? [c.position.x, c.position.y, c.position.z] : null;
}"""


def wait_for_still_camera(page, timeout: float = 30.0) -> None:
    """Wait until the camera has stopped moving (the server fits the top view to the canvas once
    the browser reports its size, and the camera glides there)."""
    previous = None

    def still():
        nonlocal previous
        now = page.evaluate(JS_CAMERA_POSITION)
        settled = (
            now is not None
            and previous is not None
            and max(abs(a - b) for a, b in zip(now, previous, strict=False)) < 1e-4
        )
        previous = now
        return settled

    time.sleep(0.3)
    wait_until(still, timeout=timeout, interval=0.3)


def drag_mouse(page, start, end, steps: int = 20, pause: float = 0.03, modifier: str | None = None) -> None:
    """Press at ``start``, move to ``end`` [px] in ``steps``, release (optionally holding a key)."""
    if modifier:
        page.keyboard.down(modifier)
    page.mouse.move(*start)
    page.mouse.down()
    for i in range(1, steps + 1):
        f = i / steps
        page.mouse.move(start[0] + f * (end[0] - start[0]), start[1] + f * (end[1] - start[1]))
        time.sleep(pause)
    page.mouse.up()
    if modifier:
        page.keyboard.up(modifier)


@pytest.fixture(scope="session")
def chromium():
    """A headless Debian Chromium shared by the session's browser tests."""
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed (make test installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def _page_opener(chromium, contexts: list):
    def open_(url: str, viewport: dict = VIEWPORT, ready_node: str | None = "/chaser/body"):
        context = chromium.new_context(viewport=viewport)
        contexts.append(context)
        page = context.new_page()
        page.requests = []
        page.on("request", lambda request: page.requests.append(request.url))
        page.on("websocket", lambda ws: page.requests.append(ws.url))
        page.goto(url)
        page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=60_000)
        if ready_node:
            page.wait_for_function(f"() => window.__viserMutable?.nodeRefFromName?.['{ready_node}']", timeout=60_000)
        wait_for_still_camera(page)
        return page

    return open_


@pytest.fixture()
def open_page(chromium):
    """Factory: ``open_page(url, viewport=VIEWPORT, ready_node="/chaser/body")`` -> a connected page.

    ``page.requests`` lists every URL the page asked for (HTTP and websocket)."""
    contexts: list = []
    yield _page_opener(chromium, contexts)
    for context in contexts:
        context.close()


@pytest.fixture(scope="module")
def shared_playground(chromium):
    """``(server, page)``: one playground (zero policy, Table 4 IC 1, no auto-restart) and one tab on it,
    shared by a module's tests (opening a tab costs seconds under software WebGL). Tests that use it
    should start from :func:`fresh_start`."""
    from app.serve import PlaygroundServer

    server = PlaygroundServer(port=0, policy="zero", initial_condition="ic1", auto_restart=False)
    contexts: list = []
    try:
        page = _page_opener(chromium, contexts)(server.url)
        yield server, page
    finally:
        for context in contexts:
            context.close()
        server.stop()


def fresh_start(server, page) -> None:
    """Put a shared playground back to its defaults: running at 1x, zero policy, a new IC 1 episode,
    the Control tab showing."""
    session = server.session
    session.set_policy("zero")
    session.set_speed(1.0)
    session.set_auto_restart(False)
    session.reset("ic1")
    session.resume()
    page.get_by_role("tab", name="Control").click()
    policy = page.get_by_role("combobox", name="Policy")
    wait_until(lambda: policy.input_value() == "zero", timeout=15.0)  # the panel caught up with the session


@pytest.fixture()
def playground(request):
    """A started playground on a free loopback port; options via ``@pytest.mark.playground(**kw)``."""
    from app.serve import PlaygroundServer

    marker = request.node.get_closest_marker("playground")
    options = dict(policy="zero", initial_condition="ic1", auto_restart=False)
    options.update(marker.kwargs if marker else {})
    server = PlaygroundServer(port=0, **options)
    yield server
    server.stop()


@pytest.fixture()
def playground_page(playground, open_page):
    return open_page(playground.url)


@pytest.fixture()
def out_dir() -> Path:
    """``out/`` at the repository root (gitignored): pictures for a person to look at."""
    path = REPO_ROOT / "out"
    path.mkdir(exist_ok=True)
    return path
