"""What a class on a projector sees, in real Chromium: presentation mode (the scene fills the
window, large text, the heads-up overlay), the table fitted to the canvas the panel and the
overlay leave free with notifications off it, 150 % browser zoom, ``capturelab serve
--present``, grabbing near a body, the camera lock, keeping settings on Reset, a held result
after capture, releasing a capture, plain-language notices. Every check reads the physics
back from Python."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from support.browser import drag_mouse, fresh_start, node_screen_point, open_landing, wait_for_still_camera
from support.presentation import boxes, free_area, layout, overlap, pixels_per_metre, table_box
from support.serve_process import ServeProcess, free_port
from support.waiting import wait_until

from app.session.live import LiveSession
from app.viewer.panel.gui import RELEASE_NOTICE, episode_notice, plain_language
from app.viewer.presentation import MIN_TEXT_PX
from app.viewer.scene.bodies import GRAB_MARGIN, IMPULSE_FADE_S
from sim import params as P
from sim.geometry import wrap_angle

pytestmark = pytest.mark.browser

CANVAS_SHARE = 0.85
"""Least share of the window's width the scene's canvas covers in presentation mode."""
CODE_WORDS = re.compile(r"[A-Za-z_]\w*\(\)|\b[a-z][a-z0-9]*(?:_[a-z0-9]+)+\b")
"""Call syntax or a snake_case name: code words a notification must not contain."""
JS_HUD_SHOWS_TIME = "() => /t = \\d/.test(document.querySelector('.capturelab-hud')?.innerText ?? '')"
"""The presentation overlay exists and reads a time (null-safe: it is built a frame after the click)."""


@pytest.fixture()
def live(shared_playground):
    """The module's shared playground and tab, back at its defaults, not presenting; ``(server, page)``."""
    server, page = shared_playground
    for client in server.viewer.server.get_clients().values():
        server.viewer.presentation.leave(client)
    fresh_start(server, page)
    return server, page


def the_client(server):
    (client,) = server.viewer.server.get_clients().values()
    return client


def hud_numbers(text: str) -> dict[str, float]:
    """The overlay's bars and spins as numbers (N m s, deg/s)."""
    values = {}
    for name in ("chaser", "target", "total"):
        values[name] = float(re.search(rf"{name}\s*([+-]\d+\.\d+)", text).group(1))
    values["predicted"] = float(re.search(r"Spin if captured now: ([+-]\d+\.\d+)", text).group(1))
    values["time"] = float(re.search(r"t = (\d+\.\d)\s+s", text).group(1))  # a no-break space before its unit
    return values


def notification_texts(page) -> list[str]:
    return page.locator(".mantine-Notification-root").all_inner_texts()


def assert_table_fits_the_free_area(page) -> list:
    """The whole table lies, centred, in the part of the canvas the panel and the overlay leave
    free, and no notification covers it; returns the notifications' boxes."""
    table, (left, top, right, bottom) = table_box(page), free_area(page)
    assert left - 1 <= table[0] and table[2] <= right + 1 and top - 1 <= table[1] and table[3] <= bottom + 1, table
    assert abs((table[0] + table[2]) / 2 - (left + right) / 2) < 0.03 * (right - left), (table, left, right)
    assert abs((table[1] + table[3]) / 2 - (top + bottom) / 2) < 0.03 * (bottom - top), (table, top, bottom)
    cards = boxes(page)["notifications"]
    assert all(overlap(card, table) == 0 for card in cards), (cards, table)
    return cards


def show_a_notice(server, page):
    """A notification in the shared tab, once it is on screen."""
    notice = the_client(server).add_notification("Notice", "A notification of a few words.", auto_close_seconds=30.0)
    shown = "() => document.body.innerText.includes('A notification of a few words.')"
    assert wait_until(lambda: page.evaluate(shown), timeout=20.0)
    time.sleep(0.5)  # the card slides in
    return notice


@pytest.mark.parametrize("viewport", [(1280, 800), (1920, 1080)], ids=["1280x800", "1920x1080"])
def test_presentation_mode_fills_the_window_with_large_text_and_a_live_overlay(live, viewport, out_dir):
    server, page = live
    session = server.session
    page.set_viewport_size({"width": viewport[0], "height": viewport[1]})
    notice = show_a_notice(server, page)
    wait_for_still_camera(page)
    assert assert_table_fits_the_free_area(page)  # the ordinary layout: the canvas beside the docked panel
    page.screenshot(path=str(out_dir / f"ordinary_{viewport[0]}x{viewport[1]}.png"))
    allowed = server.viewer.guard.allowed
    page.get_by_role("button", name="Presentation mode", exact=True).click()
    page.wait_for_selector(".capturelab-hud", timeout=30_000)
    page.wait_for_function(JS_HUD_SHOWS_TIME)
    time.sleep(1.0)  # the panel minimises and the canvas widens; the camera refits
    wait_for_still_camera(page)
    assert assert_table_fits_the_free_area(page)  # right of the overlay, notifications at its foot
    added = server.viewer.guard.allowed - allowed  # the overlay's controls and "Leave presentation mode"
    assert len(added) == len(OVERLAY_DROPDOWNS) + len(OVERLAY_BUTTONS) + 1
    seen = layout(page)
    assert seen["canvas_width"] >= CANVAS_SHARE * seen["window_width"], seen["canvas_width"]
    small = [(text, px) for text, px, _ in seen["texts"] if px < MIN_TEXT_PX]
    assert small == []
    # the overlay shows the world's angular momenta and predicted spin, and follows the world
    first = hud_numbers(seen["hud"])
    h = session.snapshot()["angular_momentum"]
    assert first["target"] == pytest.approx(h["target"], abs=2e-3)
    assert first["total"] == pytest.approx(h["total"], abs=2e-3)
    page.screenshot(path=str(out_dir / f"presentation_{viewport[0]}x{viewport[1]}.png"))
    session.set_target_spin(math.radians(-15.0))
    assert wait_until(lambda: hud_numbers(layout(page)["hud"])["target"] < -0.01, timeout=10.0)
    later = hud_numbers(layout(page)["hud"])
    assert later["time"] > first["time"]
    predicted = math.degrees(session.snapshot()["post_capture_rate_predicted"])
    assert later["predicted"] == pytest.approx(predicted, abs=0.5)
    assert later["predicted"] < first["predicted"]
    # the panel's text is large too, once the strip is opened
    the_client(server).gui.main_panel.expand()
    page.get_by_role("button", name="Presentation mode", exact=True).wait_for(timeout=10_000)
    time.sleep(0.5)
    small = [(text, px) for text, px, _ in layout(page)["texts"] if px < MIN_TEXT_PX]
    assert small == []
    page.get_by_role("button", name="Presentation mode", exact=True).click()  # leave
    page.wait_for_selector(".capturelab-hud", state="detached", timeout=10_000)
    notice.remove()
    # the guard forgot the removed overlay's button
    assert not added & server.viewer.guard.allowed and server.viewer.guard.allowed == allowed


def test_a_press_15_px_off_a_moving_platform_grabs_it_and_the_camera_stays_on_top(live):
    server, page = live
    session = server.session
    page.set_viewport_size({"width": 1280, "height": 800})
    session.set_target_spin(math.radians(10.0))  # the target turns under the pointer
    wait_for_still_camera(page)
    scale = pixels_per_metre(page)
    assert 15.0 / scale < GRAB_MARGIN
    start = node_screen_point(page, "/target/body", (P.PLATFORM_HALF_SIDE + 15.0 / scale, 0.0))  # 15 px off a side
    grabbed = []
    page.mouse.move(*start)
    page.mouse.down()
    for i in range(1, 11):
        page.mouse.move(start[0] - 4 * i, start[1])
        grabbed.append(session.snapshot()["grabbed"])
        time.sleep(0.05)
    assert wait_until(lambda: session.snapshot()["grabbed"] == "target", timeout=3.0) or "target" in grabbed
    page.mouse.up()
    assert wait_until(lambda: session.snapshot()["grabbed"] is None)
    # a drag on empty table does not orbit the camera ...
    camera = page.evaluate("() => window.__viserMutable.camera.position.toArray()")
    corner = node_screen_point(page, "/chaser/body", (-0.3, -0.9))
    drag_mouse(page, corner, (corner[0] + 150, corner[1] - 120))
    wait_for_still_camera(page)
    after = page.evaluate("() => window.__viserMutable.camera.position.toArray()")
    np.testing.assert_allclose(after, camera, atol=0.02)
    # ... unless this tab turned orbiting on
    page.get_by_role("button", name="Orbit the camera").click()
    time.sleep(0.5)
    corner = node_screen_point(page, "/chaser/body", (-0.3, -0.9))
    drag_mouse(page, corner, (corner[0] + 150, corner[1] - 120))
    orbited = page.evaluate("() => window.__viserMutable.camera.position.toArray()")
    assert np.linalg.norm(np.subtract(orbited, camera)) > 0.1
    page.get_by_role("button", name="Orbit the camera").click()
    wait_for_still_camera(page)
    back = page.evaluate("() => window.__viserMutable.camera.position.toArray()")
    np.testing.assert_allclose(back, camera, atol=0.02)


def test_a_push_leaves_an_arrow_that_fades(live):
    _server, page = live
    visible = "() => Boolean(window.__viserMutable.nodeRefFromName['/impulse']?.visible)"
    assert not page.evaluate(visible)
    page.get_by_role("button", name="Push chaser off course").click()
    assert wait_until(lambda: page.evaluate(visible), timeout=10.0)
    assert wait_until(lambda: not page.evaluate(visible), timeout=IMPULSE_FADE_S + 5.0)


def test_keep_my_settings_starts_the_next_episode_at_the_sliders_spin(live):
    server, page = live
    session = server.session
    box = (
        page.get_by_text("Spin (°/s)", exact=True)
        .locator("xpath=ancestor::div[contains(@class,'Flex-root')][1]")
        .locator("input:not([type='hidden'])")
        .first
    )
    box.fill("8")
    box.press("Enter")
    assert wait_until(lambda: abs(session.generalised_state()[3][2] - math.radians(8.0)) < 1e-9)
    page.get_by_text("Keep my settings on Reset").click()
    episode = session.snapshot()["episode_id"]
    page.get_by_role("button", name="Reset").click()
    assert wait_until(lambda: session.snapshot()["episode_id"] == episode + 1)
    assert session.generalised_state()[3][2] == pytest.approx(math.radians(8.0), abs=1e-9)
    before = session.snapshot()  # one snapshot per sample: the angle and the time of the same step
    time.sleep(0.5)
    after = session.snapshot()
    turned = wrap_angle(after["target"]["angle"] - before["target"]["angle"])
    assert turned / (after["time"] - before["time"]) == pytest.approx(math.radians(8.0), rel=0.02)
    page.get_by_text("Keep my settings on Reset").click()  # off again: Reset restores the start's spin
    page.get_by_role("button", name="Reset").click()
    assert wait_until(lambda: session.snapshot()["episode_id"] == episode + 2)
    assert session.generalised_state()[3][2] == pytest.approx(P.TABLE4_INITIAL_CONDITIONS["ic1"]["qd_t"])


def test_a_capture_is_held_on_screen_and_release_says_what_happens(live):
    server, page = live
    session = server.session
    session.set_policy("d4pg")
    session.set_speed(10.0)
    session.reset("ic2")
    episode = session.snapshot()["episode_id"]
    assert wait_until(lambda: session.snapshot()["phase"] == "finished", timeout=60.0)
    snap = session.snapshot()
    assert snap["outcome"] == "captured" and snap["post_capture_rate_measured"] is not None
    held_for = 30.0 / snap["speed"]  # 30 s at the chosen speed, longer than the auto-restart delay
    time.sleep(max(held_for, 4.0))
    later = session.snapshot()
    assert later["episode_id"] == episode and later["status"] == "captured"
    assert later["post_capture_rate_measured"] == snap["post_capture_rate_measured"]
    assert len(session.records()) > 0
    page.get_by_text(re.compile(r"t = \d+\.\d s · captured")).first.wait_for(timeout=10_000)
    measured = f"{math.degrees(later['post_capture_rate_measured']):+.2f} °/s"
    page.get_by_role("tab", name="Readouts").click()
    page.get_by_text(measured).first.wait_for(timeout=10_000)
    page.get_by_role("tab", name="Control").click()
    page.get_by_role("button", name="Release capture").click()
    assert wait_until(lambda: session.snapshot()["status"] == "released")
    assert not session.frame().captured
    page.get_by_text(RELEASE_NOTICE[0]).first.wait_for(timeout=10_000)
    page.get_by_text(re.compile("released: two free bodies")).first.wait_for(timeout=10_000)
    # pressing it again is refused in plain words
    page.get_by_role("button", name="Release capture").click()
    page.get_by_text("Not applied").first.wait_for(timeout=10_000)
    texts = notification_texts(page)
    assert texts and all(not CODE_WORDS.search(t) for t in texts), texts


def test_every_notification_text_is_free_of_code_words():
    session = LiveSession("zero", initial_condition="ic1", auto_restart=False)
    refusals = []
    for action in (session.release_capture, lambda: session.drag_to((1.0, 1.0))):
        with pytest.raises(ValueError) as caught:
            action()
        refusals.append(plain_language(str(caught.value)))
    assert refusals[0] == "The target is not captured"
    with pytest.raises(ValueError) as caught:
        raise ValueError("set_target_spin(): the target is captured; release_capture() first")
    refusals.append(plain_language(str(caught.value)))
    assert refusals[-1] == "The target is captured; “Release capture” first"
    summary = {
        "id": 3,
        "outcome": "captured",
        "duration": 11.4,
        "episode_return": 95.0,
        "post_capture_rate_predicted": 0.01,
        "detail": None,
    }
    notices = [episode_notice(summary)[1], episode_notice(dict(summary, outcome="collided", detail="arm_hit"))[1]]
    for text in [*refusals, *notices, *RELEASE_NOTICE]:
        assert not CODE_WORDS.search(text), text


def test_the_landing_page_presents_and_its_side_column_and_links_stay_out_of_the_way(shared_playground, open_page):
    server, _ = shared_playground
    page, frame = open_landing(open_page, f"{server.url}/", viewport={"width": 1280, "height": 800})
    links = page.locator("aside a[href]")
    assert links.count() >= 2  # the model card link has no address for a policy without a card
    assert all(links.nth(i).get_attribute("target") == "_blank" for i in range(links.count()))
    page.click("#side-toggle")
    assert "collapsed" in page.get_attribute("#side", "class")
    page.click("#side-toggle")
    assert "collapsed" not in page.get_attribute("#side", "class")
    page.click("#present")
    frame.wait_for_selector(".capturelab-hud", timeout=20_000)
    assert "collapsed" in page.get_attribute("#side", "class")
    time.sleep(1.0)
    wait_for_still_camera(frame)
    assert layout(frame)["canvas_width"] >= CANVAS_SHARE * 1280
    outer = page.evaluate(
        "() => [...document.querySelectorAll('header *')].filter(e => e.getBoundingClientRect().width > 0)"
        ".map(e => parseFloat(getComputedStyle(e).fontSize))"
    )
    assert min(outer) >= MIN_TEXT_PX
    page.click("#present")
    frame.wait_for_selector(".capturelab-hud", state="detached", timeout=20_000)
    assert "present" not in (page.get_attribute("body", "class") or "")


def test_at_150_percent_zoom_the_panel_stays_off_the_table(shared_playground, open_page, out_dir):
    """A 1280 x 800 window zoomed to 150 % (853 x 533 CSS px, 1.5 device px each)."""
    server, _ = shared_playground
    page, frame = open_landing(open_page, f"{server.url}/", viewport={"width": 853, "height": 533}, zoom=1.5)
    assert "collapsed" in page.get_attribute("#side", "class")  # a narrow window folds the side column
    time.sleep(0.5)
    wait_for_still_camera(frame)
    page.screenshot(path=str(out_dir / "zoom150_1280x800.png"))
    table, canvas = table_box(frame), boxes(frame)["canvas"]
    assert canvas[0] - 1 <= table[0] and table[2] <= canvas[2] + 1 and canvas[1] - 1 <= table[1]
    assert table[3] <= canvas[3] + 1
    controls = frame.evaluate(
        "() => [...document.querySelectorAll('button, input')].map(e => e.getBoundingClientRect())"
        ".filter(r => r.width > 0 && r.height > 0).map(r => [r.left, r.top, r.right, r.bottom])"
    )
    assert len(controls) > 5
    covering = [box for box in [*controls, *boxes(frame)["notifications"]] if overlap(box, table) > 0]
    assert covering == []


def test_serve_present_opens_a_fresh_tab_in_presentation_mode(open_page):
    with ServeProcess("--port", str(free_port()), "--policy", "zero", "--present") as serve:
        url = serve.wait_for_url()
        page, frame = open_landing(open_page, url, viewport={"width": 1280, "height": 800})
        frame.wait_for_selector(".capturelab-hud", timeout=20_000)
        assert "present" in page.get_attribute("body", "class")
        assert "collapsed" in page.get_attribute("#side", "class")
        frame.wait_for_function(JS_HUD_SHOWS_TIME)
        time.sleep(1.0)
        wait_for_still_camera(frame)
        assert layout(frame)["canvas_width"] >= CANVAS_SHARE * 1280
        assert_table_fits_the_free_area(frame)
        assert serve.stop() == 0, serve.stderr


OVERLAY_DROPDOWNS = ("Start", "Policy")
OVERLAY_BUTTONS = ("Run again", "Pause", "Reset", "Push chaser off course", "Stop target spin")
"""The overlay's shared controls (Run again shows once an episode is over)."""
JS_OVERLAY_FITS = """() => {
  const paper = document.querySelector('.capturelab-hud').closest('.mantine-Paper-root');
  const cut = [];
  for (const el of paper.querySelectorAll('.mantine-Button-label, .capturelab-hud div')) {
    const r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) continue;
    const right = Math.max(...[...el.querySelectorAll('*'), el].map((e) => e.getBoundingClientRect().right));
    if (el.scrollWidth > el.clientWidth + 1 || right > paper.getBoundingClientRect().right + 1)
      cut.push(el.textContent.trim().slice(0, 40));
  }
  return cut;
}"""


@pytest.mark.parametrize("viewport", [(1280, 800), (1920, 1080)], ids=["1280x800", "1920x1080"])
def test_the_overlay_fits_names_the_condition_and_its_controls_steer(live, viewport):
    server, page = live
    session = server.session
    page.set_default_timeout(90_000)  # software WebGL on a busy machine answers clicks slowly
    page.set_viewport_size({"width": viewport[0], "height": viewport[1]})
    page.get_by_role("button", name="Presentation mode", exact=True).click()
    page.wait_for_function(JS_HUD_SHOWS_TIME)
    overlay = page.locator(".mantine-Paper-root", has=page.locator(".capturelab-hud"))
    for name in OVERLAY_BUTTONS[1:]:
        overlay.get_by_role("button", name=name, exact=True).wait_for(timeout=20_000)
    for name in OVERLAY_DROPDOWNS:
        overlay.get_by_role("combobox", name=name).wait_for(timeout=20_000)
    hud = layout(page)["hud"]
    assert f"Lab condition: {session.realism.name}" in hud
    assert not re.search(r"\d [°smN]", hud), f"a number and its unit may part: {hud!r}"
    assert page.evaluate(JS_OVERLAY_FITS) == [], "every overlay text fits its box"
    notice = show_a_notice(server, page)
    wait_for_still_camera(page)
    seen, table = boxes(page), table_box(page)
    assert seen["notifications"] and all(
        overlap(card, seen["overlay"]) == 0 and overlap(card, table) == 0 for card in seen["notifications"]
    ), (seen, table)
    still = session.snapshot()["chaser"]  # the zero policy keeps it where it is
    overlay.get_by_role("button", name="Push chaser off course", exact=True).click()
    pushed = lambda: abs(session.snapshot()["chaser"]["vy"] - still["vy"]) > 0.5 * abs(P.PUSH_DELTA_V[1])  # noqa: E731
    assert wait_until(pushed, timeout=10.0), "the overlay's push reached the world"
    overlay.get_by_role("button", name="Pause", exact=True).click()
    assert wait_until(lambda: session.snapshot()["paused"], timeout=10.0)
    overlay.get_by_role("button", name="Resume", exact=True).click()
    assert wait_until(lambda: not session.snapshot()["paused"], timeout=10.0)
    notice.remove()
    overlay.get_by_role("button", name="Leave presentation mode").click()
    page.wait_for_selector(".capturelab-hud", state="detached", timeout=30_000)
