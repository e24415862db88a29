"""Driving the playground in real Debian Chromium (Playwright): launching, opening a tab on
the scene, finding scene nodes on screen, dragging with the mouse."""

from __future__ import annotations

import shutil
import time

from .sessions import fresh_episode
from .waiting import wait_until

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
"""No sandbox (containers), software WebGL, no background traffic (so the no-external-request
check sees only the page's own requests)."""
VIEWPORT = {"width": 1100, "height": 720}
FRAME_RATE = 20
"""Animation frames per second a test page draws [1/s]. Headless Chromium draws WebGL in software,
and at its own rate (60/s) two tabs of the playground keep a core busy; capped like this a tab
costs about a third as much CPU (0.26 against 0.79 of a core on a 2-core x86 VM) and the suite
runs faster, while every frame still shows what the server last sent."""
JS_FRAME_CAP = f"""(() => {{
  const gap = 1000 / {FRAME_RATE};
  window.requestAnimationFrame = (callback) => window.setTimeout(() => callback(performance.now()), gap);
  window.cancelAnimationFrame = (id) => window.clearTimeout(id);
}})();"""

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

JS_CAMERA_POSITION = """() => {
  const c = window.__viserMutable?.camera;
  return c ? [c.position.x, c.position.y, c.position.z] : null;
}"""


def node_screen_point(page, name: str, offset=(0.0, 0.0)) -> tuple[float, float] | None:
    """Page coordinates [px] of a point given in scene node ``name``'s frame [m] (default its origin), or None."""
    return page.evaluate(JS_NODE_SCREEN_POINT, [name, list(offset)])


def wait_for_still_camera(page, timeout: float = 30.0) -> None:
    """Wait until the camera of the viewer in ``page`` (a page or a frame) has stopped moving (the
    server fits the top view to the canvas once the browser reports its size, and the camera
    glides there)."""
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


def new_context(browser, **options):
    """A fresh browser context (Playwright's ``new_context(**options)``) whose pages, frames
    included, draw at most :data:`FRAME_RATE` animation frames per second."""
    context = browser.new_context(**options)
    context.add_init_script(JS_FRAME_CAP)
    return context


def page_opener(browser, contexts: list):
    """``open(url, viewport=VIEWPORT, ready_node="/chaser/body", zoom=1.0)`` -> a connected page, in
    a fresh context appended to ``contexts`` (close them after). ``zoom``: device pixels per CSS
    pixel (a browser zoomed to 150 % on a ``viewport`` × 1.5 screen is ``zoom=1.5``).
    ``page.requests`` lists every URL the page asked for (HTTP and websocket)."""

    def open_(url: str, viewport: dict = VIEWPORT, ready_node: str | None = "/chaser/body", zoom: float = 1.0):
        context = new_context(browser, viewport=viewport, device_scale_factor=zoom)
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


def open_landing(open_page, url: str, viewport: dict = VIEWPORT, zoom: float = 1.0, timeout_ms: float = 90_000):
    """The landing page at ``url`` and its embedded viewer frame, once the scene is there (each wait
    up to ``timeout_ms``, which also becomes the page's default timeout)."""
    page = open_page(url, viewport=viewport, ready_node=None, zoom=zoom)
    page.set_default_timeout(timeout_ms)
    page.wait_for_function("() => document.getElementById('viewer').src.includes('/viser/')", timeout=timeout_ms)
    frame = page.locator("#viewer").element_handle().content_frame()
    frame.wait_for_function("() => window.__viserMutable?.nodeRefFromName?.['/chaser/body']", timeout=timeout_ms)
    wait_for_still_camera(frame)
    return page, frame


def fresh_start(server, page) -> None:
    """Put a shared playground back to its defaults: running at 1x, zero policy, a new IC 1 episode,
    the Control tab showing."""
    fresh_episode(server.session)
    page.get_by_role("tab", name="Control").click()
    policy = page.get_by_role("combobox", name="Policy")
    wait_until(lambda: policy.input_value() == "zero", timeout=15.0)  # the panel caught up with the session


def number_box(page, label: str):
    """The number input beside a viser slider or number field labelled ``label``."""
    return (
        page.get_by_text(label, exact=True)
        .locator("xpath=ancestor::div[contains(@class,'Flex-root')][1]")
        .locator("input:not([type='hidden'])")
        .first
    )


def shows(page, text: str) -> bool:
    """Some element of ``page`` (a page or a frame) shows ``text`` (a substring)."""
    return page.get_by_text(text, exact=False).count() > 0


def choose(page, label: str, option: str) -> None:
    """Pick ``option`` in the viser dropdown labelled ``label``."""
    page.get_by_role("combobox", name=label).click()
    page.get_by_role("option", name=option, exact=True).click()
