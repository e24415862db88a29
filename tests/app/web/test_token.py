"""Classroom control: the token, the API's 401/403, and read-only browser tabs.

Real server (uvicorn, LiveSession over the pymunk twin, viser) on loopback with an explicit
``--token`` (which turns classroom mode on there too), real Debian Chromium via Playwright."""

from __future__ import annotations

import logging
import math
import time

import httpx
import numpy as np
import pytest
from support.browser import drag_mouse, node_screen_point, open_landing
from support.sessions import TEST_SESSION
from support.waiting import wait_until

from app.access.token import ControlToken, TokenRedactingFilter, is_loopback
from app.server import PlaygroundServer, ServerOptions

TOKEN = "classroom-secret-42"
OPEN_POSTS = {"/api/lessons/answer", "/api/worlds"}
"""POSTs every tab may send: a student's answer to a lesson's question (it steers nothing), and the
making of a private world of one's own (tests/app/web/test_worlds_api.py)."""
WORLD_SCOPED = "/api/worlds/{world_id}/"
"""A private world's calls: its id is the key, not the token (tests/app/web/test_worlds_api.py)."""
VIEWPORT = {"width": 1000, "height": 640}
"""Small, so software WebGL keeps up on two cores."""


@pytest.mark.parametrize(
    "host, loopback",
    [
        ("127.0.0.1", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("127.0.0.5", True),
        ("0.0.0.0", False),
        ("::", False),
        ("192.168.1.20", False),
        ("lab-pc", False),
    ],
)
def test_only_loopback_hosts_are_open(host, loopback):
    assert is_loopback(host) is loopback
    token = ControlToken.for_host(host)
    assert token.required is not loopback
    if not loopback:
        assert len(token.value) >= 32 and token.value != ControlToken.for_host(host).value


def test_token_checks():
    token = ControlToken.for_host("127.0.0.1", TOKEN)
    assert token.required
    assert token.check_bearer(None) == 401 and token.check_bearer("Basic abc") == 401
    assert token.check_bearer("Bearer ") == 401
    assert token.check_bearer("Bearer wrong-token") == 403 and token.check_bearer(f"Bearer {TOKEN}x") == 403
    assert token.check_bearer(f"Bearer {TOKEN}") is None and token.check_bearer(f"bearer {TOKEN}") is None
    assert token.matches_url(f"/?token={TOKEN}") and not token.matches_url("/?token=nope")
    assert not token.matches_url("/") and not token.matches_url(f"/?token={TOKEN}&token={TOKEN}")
    assert ControlToken.for_host("127.0.0.1").check_bearer(None) is None  # open mode
    for bad in ("", "short", "has space in it", "tok/en/with/slashes"):
        with pytest.raises(ValueError, match="--token"):
            ControlToken.for_host("0.0.0.0", bad)


def test_the_access_log_never_shows_the_token():
    token = ControlToken(TOKEN)
    record = logging.LogRecord(
        "uvicorn.access",
        logging.INFO,
        __file__,
        1,
        '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5000", "GET", f"/?token={TOKEN}", "1.1", 200),
        None,
    )
    assert TokenRedactingFilter(token).filter(record)
    assert TOKEN not in record.getMessage() and "token=***" in record.getMessage()


@pytest.fixture(scope="module")
def classroom():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


def post_operations(url: str) -> list[str]:
    schema = httpx.get(f"{url}/openapi.json").json()
    return [path for path, ops in schema["paths"].items() if "post" in ops]


def test_every_mutating_call_needs_the_token_and_a_refused_one_changes_nothing(classroom):
    session = classroom.session
    session.pause()
    before = session.snapshot()
    paths = [p for p in post_operations(classroom.url) if p not in OPEN_POSTS and not p.startswith(WORLD_SCOPED)]
    assert {
        "/api/reset",
        "/api/spin",
        "/api/policy",
        "/api/pause",
        "/api/resume",
        "/api/step",
        "/api/speed",
        "/api/perturb",
    } <= set(paths)
    with httpx.Client(base_url=classroom.url, timeout=30.0) as api:
        assert api.get("/api/state").status_code == 200  # watching needs no token
        bodies = {
            "/api/spin": {"deg_per_s": 12},
            "/api/reset": {"preset": "ic3"},
            "/api/speed": {"factor": 3},
            "/api/policy": {"name": "random"},
            "/api/step": {"steps": 5},
            "/api/perturb": {"kind": "move", "body": "chaser", "x": 1.0, "y": 0.7, "angle_deg": 45},
        }
        for path in paths:
            for headers, status in (
                ({}, 401),
                ({"Authorization": "Bearer not-the-token"}, 403),
                ({"Authorization": f"Basic {TOKEN}"}, 401),
            ):
                reply = api.post(path, json=bodies.get(path), headers=headers)
                assert reply.status_code == status, (path, headers, reply.text)
            assert api.post(path, json={"garbage": True}).status_code == 401  # refused before validation
        assert api.post("/api/spin", json={"deg_per_s": 12}).headers["www-authenticate"] == "Bearer"
        after = session.snapshot()
        for key in ("time", "episode_id", "paused", "speed", "policy", "chaser", "target", "initial_condition"):
            assert after[key] == before[key], key

        good = {"Authorization": f"Bearer {TOKEN}"}
        assert api.get("/api/access", headers=good).json() == {"token_required": True, "control": True}
        assert api.get("/api/access").json()["control"] is False
        assert api.post("/api/spin", json={"deg_per_s": 12}, headers=good).status_code == 200
        assert session.snapshot()["target"]["omega"] == pytest.approx(math.radians(12))
        assert api.post("/api/resume", headers=good).json()["paused"] is False


# ---------------------------------------------------------------------------------------- browser
def page_point(page, frame, name: str, offset=(0.0, 0.0)):
    """Page coordinates of a scene node inside the viewer iframe."""
    box = page.locator("#viewer").bounding_box()
    x, y = node_screen_point(frame, name, offset)
    return box["x"] + x, box["y"] + y


def chaser_pose(classroom) -> np.ndarray:
    return classroom.session.generalised_state()[0][:3].copy()


@pytest.mark.browser
def test_a_read_only_tab_cannot_steer_and_the_token_tab_can(classroom, open_page):
    """Also: the GUI (a real tab) and the API see each other's changes."""
    session, access = classroom.session, classroom.guard
    session.reset("ic1")
    session.resume()

    watcher, frame = open_landing(open_page, f"{classroom.url}/", VIEWPORT)
    assert TOKEN not in frame.url and TOKEN not in watcher.locator("#viewer").get_attribute("src")
    assert watcher.locator("#access").inner_text() == "watching (read-only)"
    frame.get_by_role("button", name="Pause").click()  # a control: ignored
    time.sleep(1.0)
    assert session.snapshot()["paused"] is False and access.dropped_messages > 0
    session.pause()
    pose = chaser_pose(classroom)
    shift_drag_chaser(watcher, frame)  # Shift + drag moves a platform rigidly: ignored
    time.sleep(1.0)
    np.testing.assert_allclose(chaser_pose(classroom), pose, atol=1e-12)
    watcher.close()

    session.resume()
    teacher, frame = open_landing(open_page, f"{classroom.url}/?token={TOKEN}", VIEWPORT)
    assert "token" not in teacher.url  # kept out of the address bar, handed to the viewer only
    assert TOKEN in teacher.locator("#viewer").get_attribute("src")
    assert wait_until(lambda: teacher.locator("#access").inner_text() == "instructor control", timeout=10)
    assert len(access.controllers) == 1
    good = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=classroom.url, headers=good, timeout=30.0) as api:
        # The GUI and the API see each other's changes: a GUI click shows in the API ...
        frame.get_by_role("button", name="Pause").click()
        assert wait_until(lambda: api.get("/api/state").json()["paused"], timeout=10)
        # ... and an API call shows in this tab's panel.
        assert api.post("/api/spin", json={"deg_per_s": 12.5}).status_code == 200
        spin_box = (
            frame.get_by_text("Spin (°/s)", exact=True)
            .locator("xpath=ancestor::div[contains(@class,'Flex-root')][1]")
            .locator("input:not([type='hidden'])")
            .first
        )
        assert wait_until(lambda: spin_box.input_value() == "12.5", timeout=10)
        assert api.post("/api/policy", json={"name": "random"}).status_code == 200
        assert wait_until(lambda: teacher.locator("#r-policy").inner_text() == "random", timeout=10)
        assert wait_until(lambda: "(random)" in teacher.locator("#model-card").inner_text(), timeout=10)
    pose = chaser_pose(classroom)
    shift_drag_chaser(teacher, frame)
    assert wait_until(lambda: np.linalg.norm(chaser_pose(classroom)[:2] - pose[:2]) > 0.1, timeout=10)
    moved = chaser_pose(classroom)[:2] - pose[:2]
    assert moved[0] > 0.1 and moved[1] > 0.05, moved


def shift_drag_chaser(page, frame) -> None:
    """Shift + drag the chaser 0.3 m right and 0.2 m up on the screen."""
    start = page_point(page, frame, "/chaser/body")
    end = page_point(page, frame, "/chaser/body", offset=(0.3, 0.2))
    drag_mouse(page, start, end, steps=15, pause=0.03, modifier="Shift")
