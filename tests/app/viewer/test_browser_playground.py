"""The playground in a real browser: a real viser server, the real pymunk twin and real Debian
Chromium driven by Playwright. Every check reads the physics back from Python."""

from __future__ import annotations

import math
import shutil
import time
from urllib.parse import urlsplit

import numpy as np
import pytest
from support.browser import choose, drag_mouse, fresh_start, node_screen_point, number_box
from support.waiting import wait_until

from sim import params as P

pytestmark = pytest.mark.browser

LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1"}


@pytest.fixture()
def live(shared_playground):
    """The module's shared playground and tab, back at its defaults; ``(server, page)``."""
    server, page = shared_playground
    fresh_start(server, page)
    return server, page


def world_pose(session, assembly: str) -> np.ndarray:
    q, _, target_pose, _ = session.generalised_state()
    return q[:3].copy() if assembly == "chaser" else target_pose.copy()


def test_page_loads_connects_and_stays_on_this_machine(live):
    _playground, playground_page = live
    page = playground_page
    assert "capturelab" in page.title() or page.get_by_text("capturelab").count() > 0
    assert page.get_by_role("tab", name="Learn").count() == 1
    assert page.get_by_text("Share").count() == 0  # viser's share button would open a tunnel
    time.sleep(1.0)
    outside = [
        u
        for u in page.requests
        if urlsplit(u).scheme not in ("blob", "data") and urlsplit(u).hostname not in LOCAL_HOSTS
    ]
    assert page.requests, "no request was logged at all"
    assert outside == []


def test_reset_button_restores_the_initial_condition(live):
    playground, playground_page = live
    session = playground.session
    session.set_pose("chaser", 0.6, 0.6, 1.0)
    episode = session.snapshot()["episode_id"]
    clicked = time.monotonic()
    playground_page.get_by_role("button", name="Reset").click()
    assert wait_until(lambda: session.snapshot()["episode_id"] == episode + 1)
    ic = P.TABLE4_INITIAL_CONDITIONS["ic1"]
    np.testing.assert_allclose(world_pose(session, "chaser"), [ic["x_c"], ic["y_c"], ic["q_c"]], atol=0.02)
    assert session.snapshot()["time"] <= time.monotonic() - clicked  # the clock restarted at the click (1x)


def test_pause_stops_the_physics_and_step_advances_one_guidance_step(live):
    playground, playground_page = live
    session = playground.session
    page = playground_page
    page.get_by_role("button", name="Pause").click()
    assert wait_until(lambda: session.snapshot()["paused"])
    t0 = session.snapshot()["time"]
    time.sleep(0.5)
    assert session.snapshot()["time"] == t0
    assert wait_until(lambda: page.get_by_role("button", name="Resume").count() == 1)
    steps = session.snapshot()["step"]
    page.get_by_role("button", name="Step 0.2 s").click()
    assert wait_until(lambda: session.snapshot()["step"] == steps + 1)
    t1 = session.snapshot()["time"]
    assert 0.0 < t1 - t0 <= P.CONTROL_DT + 1e-9
    assert math.isclose(t1 / P.CONTROL_DT, round(t1 / P.CONTROL_DT), abs_tol=1e-6)  # on a guidance boundary
    page.get_by_role("button", name="Resume").click()
    assert wait_until(lambda: session.snapshot()["time"] > t1 + 0.2)


def test_spin_slider_sets_the_target_spin_in_the_world(live):
    playground, playground_page = live
    session = playground.session
    box = number_box(playground_page, "Spin (°/s)")
    box.fill("-12")
    box.press("Enter")
    target_rate = math.radians(-12.0)
    assert wait_until(lambda: abs(session.generalised_state()[3][2] - target_rate) < 1e-9)
    a0, t0 = world_pose(session, "target")[2], session.snapshot()["time"]
    time.sleep(0.6)
    a1, t1 = world_pose(session, "target")[2], session.snapshot()["time"]
    assert (a1 - a0) / (t1 - t0) == pytest.approx(target_rate, rel=0.02)


def test_policy_dropdown_switches_the_guidance(live):
    playground, playground_page = live
    session = playground.session
    assert session.snapshot()["policy"] == "zero"
    time.sleep(0.5)
    assert all(np.allclose([r[k] for k in ("a_x", "a_y", "a_c")], 0.0) for r in session.records())
    choose(playground_page, "Policy", "random")
    assert wait_until(lambda: session.snapshot()["policy"] == "random")
    assert wait_until(lambda: any(abs(r["a_x"]) > 0 for r in session.records()), timeout=3.0)

    def chaser_speed():
        chaser = session.snapshot()["chaser"]
        return math.hypot(chaser["vx"], chaser["vy"])

    assert wait_until(lambda: chaser_speed() > 1e-4, timeout=3.0)


def test_dragging_the_chaser_pulls_it_while_the_policy_flies(live):
    playground, playground_page = live
    session = playground.session
    session.set_policy("random")
    page = playground_page
    start = node_screen_point(page, "/chaser/body")
    end = node_screen_point(page, "/chaser/body", offset=(0.35, -0.25))
    x0 = world_pose(session, "chaser")[:2]
    steps_before = session.snapshot()["step"]
    drag_mouse(page, start, end, steps=12, pause=0.05)
    moved = world_pose(session, "chaser")[:2] - x0
    assert moved[0] > 0.05 and moved[1] < -0.03, moved
    pulled = [r for r in session.records() if r["grabbed"] == "chaser"]
    assert pulled, "no guidance step ran while the chaser was held"
    assert any(abs(r["a_x"]) > 0 or abs(r["a_y"]) > 0 for r in pulled)  # the policy kept flying
    assert session.snapshot()["step"] > steps_before + 2
    assert wait_until(lambda: session.snapshot()["grabbed"] is None)


def test_shift_drag_moves_and_ctrl_drag_turns_a_platform_rigidly(live):
    playground, playground_page = live
    session = playground.session
    page = playground_page
    start = node_screen_point(page, "/chaser/body")
    drag_mouse(page, start, node_screen_point(page, "/chaser/body", offset=(-0.3, -0.3)), steps=10, modifier="Shift")
    assert wait_until(lambda: np.allclose(world_pose(session, "chaser"), [0.9, 0.9, 0.0], atol=0.03), timeout=20.0)
    assert session.snapshot()["chaser"]["vx"] == pytest.approx(0.0, abs=1e-9)  # teleported, not pushed
    session.set_target_spin(0.0)
    before = world_pose(session, "target")[2]
    drag_mouse(
        page,
        node_screen_point(page, "/target/body", offset=(0.12, 0.0)),
        node_screen_point(page, "/target/body", offset=(0.0, 0.12)),
        steps=10,
        modifier="Control",
    )
    assert wait_until(
        lambda: abs(world_pose(session, "target")[2] - before - math.pi / 2) < math.radians(4), timeout=20.0
    )


@pytest.mark.playground(policy="d4pg", initial_condition="ic1", speed=10.0)
def test_trained_policy_captures_from_ic1_at_10x_and_shows_the_spin(playground, playground_page, out_dir, tmp_path):
    session = playground.session
    if session.snapshot()["policy"] != "d4pg":
        pytest.skip("no trained policy is shipped in policies/trained/ yet")
    page = playground_page
    session.reset("ic1")  # start the episode with the tab watching (it may have connected late)
    assert wait_until(lambda: session.snapshot()["phase"] != "running", timeout=30.0)
    assert session.snapshot()["status"] == "captured"
    page.get_by_text("Captured", exact=True).last.wait_for(timeout=20_000)
    predicted = session.episodes()[-1]["post_capture_rate_predicted"]
    page.get_by_text(f"Predicted spin of the joined pair {math.degrees(predicted):+.2f} °/s").last.wait_for(
        timeout=20_000
    )
    assert abs(math.degrees(predicted)) < 5.0  # the policy brought the pair nearly to rest
    assert wait_until(lambda: session.snapshot()["phase"] == "finished", timeout=10.0)  # post-capture time over
    page.get_by_role("tab", name="Readouts").click()
    measured = session.snapshot()["post_capture_rate_measured"]
    row = page.locator("tr", has_text="Measured spin after capture")
    row.get_by_text(f"{math.degrees(measured):+.2f} °/s").wait_for(timeout=20_000)
    page.screenshot(path=str(tmp_path / "capture.png"))
    shutil.copy(tmp_path / "capture.png", out_dir / "playground-capture.png")


def test_screenshot_of_the_playground(live, out_dir, tmp_path):
    _playground, playground_page = live
    page = playground_page
    time.sleep(1.5)  # let trails and plots fill in
    page.screenshot(path=str(tmp_path / "playground.png"))
    page.get_by_role("tab", name="Plots").click()
    time.sleep(0.5)
    page.screenshot(path=str(tmp_path / "playground-plots.png"))
    for name in ("playground.png", "playground-plots.png"):
        assert (tmp_path / name).stat().st_size > 20_000
        shutil.copy(tmp_path / name, out_dir / name)
