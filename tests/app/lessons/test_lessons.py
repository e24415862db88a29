"""Lessons in the Learn tab: each one end to end in real Chromium (set-up, a prediction, the run,
the reveal with that run's own figures, the explanation). Classroom mode's lessons are in
``test_lessons_classroom.py`` (its own module, so that this module's shared tab is closed while
those tests open theirs).

Real server (uvicorn, the pymunk twin flown by the shipped policy and the classical baseline,
viser), real Debian Chromium via Playwright. The runs are sped up to 10x by the test (a lesson
itself runs at its own speed)."""

from __future__ import annotations

import pytest
from support.browser import choose, fresh_start, shows
from support.waiting import wait_until

from app.lessons.content import LESSONS, LETTERS
from app.lessons.measures import seconds
from sim import params as P

pytestmark = pytest.mark.browser

CLICK_TIMEOUT_MS = 90_000
"""How long a click may wait for a tab under software WebGL on a busy machine [ms]."""
RUN_TIMEOUT = 90.0
"""Wall time the runs of one lesson may take at 10x on a loaded machine [s]."""


def runs_done(runner) -> bool:
    state = runner.state()
    return len(state["runs"]) == state["runs_total"] and all(r["done"] for r in state["runs"])


@pytest.mark.parametrize("lesson", LESSONS, ids=[x.key for x in LESSONS])
def test_each_lesson_runs_end_to_end(shared_playground, lesson):
    server, page = shared_playground
    session, runner = server.session, server.viewer.lessons
    page.set_default_timeout(CLICK_TIMEOUT_MS)
    runner.stop()
    fresh_start(server, page)
    page.get_by_role("tab", name="Learn").click()
    choose(page, "Lesson", lesson.title)
    page.get_by_role("button", name="Start lesson").click()

    # set-up: the world at the first run's start, with its policy and spin, paused
    assert wait_until(lambda: runner.state()["lesson"] == lesson.key, timeout=10.0)
    first = lesson.runs[0]
    snap = session.snapshot()
    assert snap["paused"] and snap["policy"] == first.policy and snap["initial_condition"] == first.start
    spin = first.target_spin if first.target_spin is not None else P.TABLE4_INITIAL_CONDITIONS[first.start]["qd_t"]
    assert snap["target_spin"] == pytest.approx(spin, abs=1e-9)
    assert wait_until(lambda: shows(page, "Step 1 of 5 · Set-up"), timeout=10.0)

    # predict: the choices are buttons; one answer from this tab is counted
    page.get_by_role("button", name="Ask the question").click()
    answer = page.get_by_role("button", name=f"B: {lesson.choices[1]}")
    assert wait_until(answer.is_visible, timeout=10.0)
    answer.click()
    assert wait_until(lambda: runner.state()["answers_total"] == 1, timeout=10.0)
    assert wait_until(lambda: shows(page, "Answers so far: 1."), timeout=10.0)

    # run (sped up by the test), then reveal with the figures of these runs
    session.set_speed(10.0)
    page.get_by_role("button", name="Run it").click()
    assert wait_until(lambda: runs_done(runner), timeout=RUN_TIMEOUT), runner.state()
    assert session.snapshot()["paused"], "the world holds the last run's end"
    page.get_by_role("button", name="Reveal").click()
    assert wait_until(lambda: runner.state()["step"] == "reveal", timeout=10.0)
    state = runner.state()
    assert state["answers"] == [0, 1] + [0] * (len(lesson.choices) - 2)
    assert 0 <= state["judged"] < len(lesson.choices)
    summaries = [session.episode(r["episode_id"])["episode"] for r in state["runs"]]
    assert [s["policy"] for s in summaries] == [r.policy for r in lesson.runs]
    assert wait_until(lambda: shows(page, f"This run bore out {LETTERS[state['judged']]}"), timeout=10.0)
    for summary, measured in zip(summaries, state["measures"], strict=True):
        assert measured["outcome"] == summary["outcome"] and measured["capture_time"] == summary["capture_time"]
        when = summary["capture_time"] if summary["outcome"] == "captured" else summary["duration"]
        assert shows(page, seconds(when)), f"the reveal shows this run's time {seconds(when)}"
    assert shows(page, "The class answered A: 0 · B: 1")

    # explain, then the list again
    page.get_by_role("button", name="Explain").click()
    assert wait_until(lambda: shows(page, "Step 5 of 5 · Explain"), timeout=10.0)
    page.get_by_role("button", name="Finish the lesson").click()
    assert wait_until(lambda: runner.state()["lesson"] is None, timeout=10.0)
