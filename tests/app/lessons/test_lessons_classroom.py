"""Lessons in classroom mode: a watching tab follows the instructor's step and may answer but not
steer; bad answers are refused; answers are capped, one per tab; the side column follows a
lesson's reset.

Real server (uvicorn, the pymunk twin, viser) in classroom mode, real Debian Chromium via Playwright."""

from __future__ import annotations

import math
import time

import httpx
import pytest
from support.browser import choose, open_landing, shows
from support.sessions import TEST_SESSION
from support.waiting import wait_until

from app.lessons.content import LESSONS
from app.lessons.runner import MAX_ANSWERS, LessonRunner, NotAsking
from app.server import PlaygroundServer, ServerOptions

pytestmark = pytest.mark.browser

TOKEN = "lesson-secret-1234"
VIEWPORT = {"width": 880, "height": 600}
JSON = {"content-type": "application/json"}
CLICK_TIMEOUT_MS = 90_000
"""How long a click may wait for a tab under software WebGL on a busy machine [ms]."""


@pytest.fixture(scope="module")
def classroom():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


def test_a_watching_tab_follows_the_instructor_and_answers_but_cannot_steer(classroom, open_page):
    runner, guard = classroom.viewer.lessons, classroom.guard
    runner.stop()
    teacher, lead = open_landing(open_page, f"{classroom.url}/?token={TOKEN}", VIEWPORT, timeout_ms=CLICK_TIMEOUT_MS)
    student, follow = open_landing(open_page, f"{classroom.url}/", VIEWPORT, timeout_ms=CLICK_TIMEOUT_MS)
    assert wait_until(lambda: student.locator("#access").inner_text() == "watching (read-only)", timeout=10)
    assert wait_until(lambda: teacher.locator("#access").inner_text() == "instructor control", timeout=10)
    for frame in (lead, follow):
        frame.get_by_role("tab", name="Learn").click()
    lesson = LESSONS[0]
    choose(lead, "Lesson", lesson.title)
    lead.get_by_role("button", name="Start lesson").click()
    assert wait_until(lambda: shows(follow, "Step 1 of 5 · Set-up"), timeout=10.0), "the student's tab follows"

    dropped = guard.dropped_messages
    ask = follow.get_by_role("button", name="Ask the question", include_hidden=True)
    assert wait_until(ask.is_hidden, timeout=10.0), "a watching tab is not shown what it cannot press"
    ask.dispatch_event("click")  # a press forged all the same: dropped
    assert wait_until(lambda: guard.dropped_messages > dropped, timeout=10.0)
    time.sleep(0.5)
    assert runner.state()["step"] == "set_up"

    lead.get_by_role("button", name="Ask the question").click()
    assert wait_until(lambda: shows(follow, "Step 2 of 5 · Predict"), timeout=10.0)
    follow.get_by_role("button", name=f"C: {lesson.choices[2]}").click()
    assert wait_until(lambda: runner.counts == [0, 0, 1, 0], timeout=10.0)
    follow.get_by_role("button", name=f"B: {lesson.choices[1]}").click()  # a tab's new answer replaces its old
    assert wait_until(lambda: runner.counts == [0, 1, 0, 0], timeout=10.0)
    assert wait_until(lambda: shows(lead, "Answers so far: 1."), timeout=10.0), "the instructor sees the count"
    assert runner.state()["answers"] is None, "per-choice counts wait for the reveal"
    assert all(isinstance(voter, int) for voter in runner.voters), "only tab numbers are kept, no names"

    with httpx.Client(base_url=classroom.url, timeout=30.0) as api:
        assert api.post("/api/lessons/advance").status_code == 401
        assert api.post("/api/lessons/stop", headers={"Authorization": "Bearer wrong-token"}).status_code == 403
        assert api.post("/api/lessons/start", json={"lesson": "push"}).status_code == 401
        (student_tab,) = runner.voters
        key = runner.answer_key(student_tab)  # what the student's tab shows under "Answer key for scripts"
        assert api.post("/api/lessons/answer", json={"choice": 3, "key": key}).status_code == 200  # no token
        assert api.get("/api/lessons/current").json()["answers_total"] == 1, "the tab's answer, replaced"
        assert runner.counts == [0, 0, 0, 1]
        assert api.post("/api/lessons/answer", json={"choice": 3, "key": "guess"}).status_code == 403
    assert runner.state()["step"] == "predict" and runner.lesson is lesson
    runner.stop()


def test_bad_answers_are_refused_and_nothing_breaks(classroom):
    runner, session = classroom.viewer.lessons, classroom.session
    runner.stop()
    good = {"Authorization": f"Bearer {TOKEN}"}
    key = runner.answer_key("a tab")
    with httpx.Client(base_url=classroom.url, timeout=30.0) as api:
        assert api.post("/api/lessons/answer", json={"choice": 0, "key": key}).status_code == 409  # no question
        assert api.post("/api/lessons/start", json={"lesson": "nope"}, headers=good).status_code == 422
        assert api.post("/api/lessons/advance", headers=good).status_code == 409
        assert api.post("/api/lessons/start", json={"lesson": "push"}, headers=good).status_code == 200
        assert api.post("/api/lessons/answer", json={"choice": 1, "key": key}).status_code == 409  # at the set-up
        assert api.post("/api/lessons/advance", headers=good).json()["step"] == "predict"
        for bad in (-1, 3, 4, 99, 1.5, "1", True, None, [1], {"x": 1}):
            reply = api.post("/api/lessons/answer", json={"choice": bad, "key": key})
            assert reply.status_code == 422, (bad, reply.text)
        infinite = api.post("/api/lessons/answer", content=b'{"choice": Infinity, "key": "k"}', headers=JSON)
        assert infinite.status_code == 422
        assert api.post("/api/lessons/answer", json={"choice": 1, "key": key, "name": "Ann"}).status_code == 422
        assert api.post("/api/lessons/answer", json={}).status_code == 422
        assert api.get("/api/lessons/current").json()["answers_total"] == 0
        assert api.post("/api/lessons/advance", headers=good).json()["step"] == "run"
        reply = api.post("/api/lessons/advance", headers=good)
        assert reply.status_code == 409 and "still going" in reply.json()["detail"]
    runner.stop()
    before = session.time
    assert wait_until(lambda: session.time > before, timeout=10.0), "the world runs on"
    snap = session.snapshot()
    assert all(math.isfinite(v) for v in (snap["chaser"]["x"], snap["target"]["omega"], snap["time"]))


def test_answers_are_capped_and_one_per_tab(classroom):
    runner = LessonRunner(classroom.session)
    runner.start("momentum")
    with pytest.raises(NotAsking):
        runner.answer(0, voter=1)
    runner.advance()
    for bad in (-1, 4, 2.0, "0", True, None, math.nan):
        with pytest.raises(ValueError, match="choice"):
            runner.answer(bad, voter=7)
    for voter in range(5):
        runner.answer(voter % 2, voter=voter)
    runner.answer(3, voter=0)
    assert runner.counts == [2, 2, 0, 1]
    runner._counts = [MAX_ANSWERS, 0, 0, 0]
    with pytest.raises(ValueError, match="answers"):
        runner.answer(1, voter=99)
    with pytest.raises(ValueError, match="connected tab"):
        runner.answer(1, voter=None)
    runner.advance()
    with pytest.raises(NotAsking):
        runner.answer(0, voter=1)
    runner.stop()


def test_the_side_columns_now_box_follows_a_lessons_reset(classroom, open_page):
    runner, session = classroom.viewer.lessons, classroom.session
    runner.stop()
    page, _ = open_landing(open_page, f"{classroom.url}/?token={TOKEN}", VIEWPORT, timeout_ms=CLICK_TIMEOUT_MS)
    session.resume()
    assert wait_until(lambda: float(page.locator("#r-time").inner_text().split()[0]) > 0.5, timeout=20.0)
    runner.start("push")  # the lesson resets the world to its start and pauses it there
    episode = session.snapshot()["episode_id"]
    assert wait_until(lambda: page.locator("#r-time").inner_text() == "0.0 s", timeout=10.0)
    assert page.locator("#r-episode").inner_text() == f"#{episode}"
    assert page.locator("#r-status").inner_text() == "approaching"
    runner.stop()
