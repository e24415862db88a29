"""A lesson in every world, over the web API of a real server (uvicorn, one LiveSession per world
over the pymunk twin, the shipped policy flying, a viser viewer per world): the class's lesson
sets each private world up and steps it, each world flies its own runs, the reveal's spread is
made of the figures those worlds measured (their own episodes' figures, their median and
extremes, the choices they bore out), a freed world drops out, a world made during the run joins
and one not done by the reveal is left out and says so, and the class world alone may run it.

The runs are flown by stepping each world (``POST .../step``) rather than waiting on its clock."""

from __future__ import annotations

import statistics
from collections import Counter

import httpx
import pytest
from support.sessions import TEST_SESSION, fresh_episode
from support.viewer_client import gui_update, viewer
from support.waiting import wait_until

from app.lessons.classwide import WHERE
from app.lessons.content import LESSONS
from app.lessons.measures import deg_s
from app.lessons.runner import UNFINISHED
from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_STEPS_PER_REQUEST

MOMENTUM = next(x for x in LESSONS if x.key == "momentum")
STEPS_TO_DONE = 8
"""Requests of MAX_STEPS_PER_REQUEST steps that fly one run of the momentum lesson past its coast."""


@pytest.fixture(scope="module")
def live():
    with PlaygroundServer(ServerOptions(max_worlds=5, worlds_per_client=5), **TEST_SESSION) as server:
        yield server


@pytest.fixture()
def api(live):
    live.lessons.stop()
    fresh_episode(live.session)
    with httpx.Client(base_url=live.url, timeout=60.0) as client:
        yield client
    live.lessons.stop()
    for world in live.worlds.worlds():
        live.worlds.free(world.id)


def new_world(api) -> tuple[str, str]:
    reply = api.post("/api/worlds")
    assert reply.status_code == 201, reply.text
    return reply.json()["id"], f"/api/worlds/{reply.json()['id']}"


def lesson(api, base: str = "/api") -> dict:
    return api.get(f"{base}/lessons/current").json()


def fly_to_the_end(api, base: str) -> dict:
    """Step world ``base`` until its lesson's runs are done (the class's tick marks them); its lesson state."""
    for _ in range(STEPS_TO_DONE):
        state = lesson(api, base)
        if all(r["done"] for r in state["runs"]):
            break
        reply = api.post(f"{base}/step", json={"steps": MAX_STEPS_PER_REQUEST})
        assert reply.status_code in (200, 409), reply.text  # 409: the episode ended
    assert wait_until(lambda: all(r["done"] for r in lesson(api, base)["runs"]), timeout=10), lesson(api, base)
    return lesson(api, base)


def spin_of(api, base: str, episode_id: int) -> float | None:
    """The spin after the capture the momentum lesson judges by, from the world's own episode summary."""
    summary = api.get(f"{base}/episodes/{episode_id}").json()
    measured = summary["post_capture_rate_measured"]
    return measured if measured is not None else summary["post_capture_rate_predicted"]


def test_every_world_flies_its_own_runs_and_the_reveal_spreads_their_figures(live, api):
    worlds = [new_world(api) for _ in range(3)]
    (_, a), (_, b), (gone_id, gone) = worlds
    assert api.post(f"{b}/realism", json={"bundle": "pressure_drop"}).status_code == 200  # b flies another lab
    state = api.post("/api/lessons/start", json={"lesson": "momentum"}).json()
    assert state["where"] == "every" and [w["step"] for w in state["worlds"]] == ["set_up"] * 3
    for _, base in worlds:  # each world is set up for the lesson's run, paused, and led
        snap, here = api.get(f"{base}/state").json(), lesson(api, base)
        assert (snap["policy"], snap["initial_condition"], snap["paused"]) == ("d4pg", "ic2", True)
        assert here["led"] and here["lesson"] == "momentum" and here["runs"][0]["episode_id"] == snap["episode_id"]
        assert api.post(f"{base}/lessons/advance").status_code == 409, "the class steps it, not its own call"
        assert api.post(f"{base}/lessons/stop").status_code == 409

    assert api.post("/api/lessons/advance").json()["step"] == "predict"
    key = live.lessons.runner_of(live.worlds.get(worlds[0][0])).answer_key("a tab of world a")
    assert api.post(f"{a}/lessons/answer", json={"choice": 2, "key": key}).status_code == 200
    gone_key = live.lessons.runner_of(live.worlds.get(gone_id)).answer_key("a tab of the world to go")
    assert api.post(f"{gone}/lessons/answer", json={"choice": 0, "key": gone_key}).status_code == 200
    assert lesson(api)["answers_total"] == 2, "the class counts every world's tabs"

    assert api.post("/api/lessons/advance").json()["step"] == "run"
    assert all(lesson(api, base)["step"] == "run" for _, base in worlds)
    assert api.delete(f"/api/worlds/{gone_id}").status_code == 204  # freed during the run: drops out
    assert lesson(api)["answers_total"] == 1 and len(lesson(api)["worlds"]) == 2
    flown = {base: fly_to_the_end(api, base) for base in ("/api", a, b)}

    state = api.post("/api/lessons/advance").json()
    assert state["step"] == "reveal"
    spread = state["spread"]
    numbers = [live.worlds.get(w).number for w, _ in worlds[:2]]
    assert [r["world"] for r in spread["rows"]] == [None, *numbers] and spread["not_done"] == []
    measured = [spin_of(api, base, flown[base]["runs"][0]["episode_id"]) for base in ("/api", a, b)]
    assert [r["figures"][0] for r in spread["rows"]] == pytest.approx(measured, abs=1e-12)
    assert len(set(measured)) > 1, "a world under another lab condition measures another spin"
    (figure,) = spread["figures"]
    assert (figure["n"], figure["min"], figure["max"]) == (3, min(measured), max(measured))
    assert figure["median"] == pytest.approx(statistics.median(measured), abs=1e-12)
    for base, row in zip(("/api", a, b), spread["rows"], strict=True):
        assert row["judged"] == lesson(api, base)["judged"], "each world's own verdict from its own run"
    judged = Counter(r["judged"] for r in spread["rows"])
    assert spread["bore_out"] == [judged[i] for i in range(len(MOMENTUM.choices))]
    assert state["answers"] == [0, 0, 1, 0], "every world's answers, the freed world's gone"
    said = f"n = 3, median **{deg_s(statistics.median(measured))}**, {deg_s(min(measured))} to {deg_s(max(measured))}"
    assert said in state["text"]
    for base in (a, b):  # each world shows its own run beside the class's spread
        here = lesson(api, base)
        assert here["spread"] == spread and here["class_answers"] == [0, 0, 1, 0] and said in here["text"]

    _, late = new_world(api)  # made at the reveal: waits for the next lesson
    assert lesson(api, late)["lesson"] is None
    assert api.post("/api/lessons/advance").json()["step"] == "explain"
    assert api.post("/api/lessons/advance").json()["lesson"] is None
    for base in (a, b):
        assert lesson(api, base)["lesson"] is None and not lesson(api, base)["led"]
    assert api.post(f"{a}/lessons/start", json={"lesson": "push"}).status_code == 200, "its own controls again"


def test_a_world_made_during_the_run_joins_and_is_left_out_if_not_done(live, api):
    _, a = new_world(api)
    api.post("/api/lessons/start", json={"lesson": "momentum"})
    api.post("/api/lessons/advance")
    api.post("/api/lessons/advance")
    late_id, late = new_world(api)  # made during the run: joins at once, its run starts
    assert wait_until(lambda: lesson(api, late).get("step") == "run", timeout=10), lesson(api, late)
    assert lesson(api, late)["led"] and api.get(f"{late}/state").json()["policy"] == "d4pg"
    api.post(f"{late}/pause")  # and it does not finish by the reveal
    for base in ("/api", a):
        fly_to_the_end(api, base)
    reply = api.post("/api/lessons/advance")
    assert reply.status_code == 200, reply.text
    spread = reply.json()["spread"]
    number = live.worlds.get(late_id).number
    assert spread["not_done"] == [number] and number not in [r["world"] for r in spread["rows"]]
    assert spread["figures"][0]["n"] == 2
    assert f"Not counted: world {number} (its runs were not done at the reveal)." in reply.json()["text"]
    here = lesson(api, late)
    assert here["step"] == "reveal" and here["measures"] is None and here["runs_done_at_reveal"] is False
    assert UNFINISHED in here["text"]


def test_the_instructor_may_run_the_lesson_in_the_class_world_only(live, api):
    _, a = new_world(api)
    assert api.post("/api/lessons/start", json={"lesson": "momentum", "worlds": "nowhere"}).status_code == 422
    state = api.post("/api/lessons/start", json={"lesson": "momentum", "worlds": "class"}).json()
    assert state["where"] == "class" and state["worlds"] == []
    assert lesson(api, a)["lesson"] is None and not lesson(api, a)["led"], "the private world is left alone"
    assert api.post(f"{a}/lessons/start", json={"lesson": "push"}).status_code == 200


def test_the_learn_tab_chooses_where_the_runs_fly(live, api):
    panel = live.viewer.gui.learn.lessons
    assert panel.where is not None and set(panel.where.options) == set(WHERE.values())
    with viewer(live) as ws:
        ws.send(gui_update(panel.where, value=WHERE["class"]))
        assert wait_until(lambda: panel.where.value == WHERE["class"], timeout=10)
        ws.send(gui_update(panel.start, value=True))
        assert wait_until(lambda: lesson(api).get("where") == "class", timeout=10), lesson(api)
        dropped = live.guard.dropped_messages
        ws.send(gui_update(panel.where, value="Somewhere else"))  # not an option: the guard drops it
        assert wait_until(lambda: live.guard.dropped_messages > dropped, timeout=10)
        assert panel.where.value == WHERE["class"]
