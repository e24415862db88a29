"""The class board's calls against a real classroom-mode server: the board lists every world and
draws its picture, the spotlight makes the class world's view follow a world, send-to-all changes
every private world (and not the class world), and collect gives every world's last episode."""

from __future__ import annotations

import csv
import io

import httpx
import numpy as np
import pytest
from support.sessions import NEAR_THE_EDGE, TEST_SESSION
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_STEPS_PER_REQUEST
from app.viewer.panel.gui import SPOTLIGHT_TAIL, status_line

TOKEN = "class-board-token"
TEACHER = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def classroom():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


@pytest.fixture()
def api(classroom):
    with httpx.Client(base_url=classroom.url, timeout=30.0) as client:
        yield client
    for world in classroom.worlds.worlds():
        classroom.worlds.free(world.id)


def new_world(api) -> str:
    reply = api.post("/api/worlds")
    assert reply.status_code == 201
    return reply.json()["id"]


def finish_an_episode(api, world: str) -> dict:
    base = f"/api/worlds/{world}"
    api.post(f"{base}/pause")
    assert api.post(f"{base}/reset", json={"initial_conditions": NEAR_THE_EDGE}).status_code == 200
    push = {"kind": "impulse", "body": "chaser", "impulse_x": -1.0, "impulse_y": 0.0}
    assert api.post(f"{base}/perturb", json=push).status_code == 200
    return api.post(f"{base}/step", json={"steps": MAX_STEPS_PER_REQUEST}).json()["state"]


def test_the_board_lists_every_world_and_draws_it_for_the_instructor_only(api):
    a, b = new_world(api), new_world(api)
    assert api.get("/api/class/board").status_code == 401 and api.get(f"/api/class/picture/{a}").status_code == 401
    rows = api.get("/api/class/board", headers=TEACHER).json()["worlds"]
    assert [r["id"] for r in rows] == [a, b] and all(r["pilot"].startswith("student ") for r in rows)
    picture = api.get(f"/api/class/picture/{a}", headers=TEACHER)
    assert picture.status_code == 200 and picture.headers["content-type"] == "image/jpeg"
    assert picture.content[:2] == b"\xff\xd8" and len(picture.content) > 2000
    assert api.get("/api/class/picture/nope", headers=TEACHER).status_code == 404
    assert api.get("/class").status_code == 200  # the page itself; its calls carry the token


def test_the_spotlight_makes_the_class_view_follow_a_world_until_released(classroom, api):
    a = new_world(api)
    push = {"kind": "move", "body": "chaser", "x": 0.8, "y": 0.6, "angle_deg": 30.0}
    assert api.post(f"/api/worlds/{a}/perturb", json=push).status_code == 200
    assert api.post("/api/class/spotlight", json={"world": a}).status_code == 401
    assert api.post("/api/class/spotlight", json={"world": a}, headers=TEACHER).json() == {"spotlight": a}
    world = classroom.worlds.get(a)
    label, shown = classroom.viewer.follow()  # the world the class world's view shows now
    assert shown is world.session and label == f"world {world.number} ({world.session.manual.pilot})"
    drawn, own = shown.frame(), world.session.frame()
    np.testing.assert_allclose(drawn.q[:2], own.q[:2], atol=0.05)
    assert abs(drawn.q[0] - classroom.session.frame().q[0]) > 0.1  # not the class world's chaser
    assert api.post(f"/api/worlds/{a}/pause").status_code == 200  # its figures hold still
    said = f"🔦 **Spotlight on {label}**"
    line = lambda: status_line(world.session.snapshot())  # noqa: E731
    assert wait_until(lambda: classroom.viewer.gui.status.content == f"{said}{SPOTLIGHT_TAIL}\n\n{line()}", timeout=10)
    assert api.post("/api/class/spotlight", json={"world": "nope"}, headers=TEACHER).status_code == 404
    assert api.post("/api/class/spotlight", json={"world": None}, headers=TEACHER).json() == {"spotlight": None}
    assert classroom.viewer.follow() is None
    assert wait_until(lambda: "Spotlight" not in classroom.viewer.gui.status.content, timeout=10), "and says so no more"


def test_send_to_all_sets_every_private_world_and_leaves_the_class_world(classroom, api):
    worlds = [new_world(api), new_world(api)]
    body = {"start": "easy", "spin_deg_per_s": 3.0, "policy": "classical", "lab_condition": "pressure_drop"}
    assert api.post("/api/class/send", json=body).status_code == 401
    reply = api.post("/api/class/send", json=body, headers=TEACHER).json()
    assert reply == {"worlds": 2, "refused": []}
    for world in worlds:
        state = api.get(f"/api/worlds/{world}/state").json()
        assert (state["initial_condition"], state["policy"]) == ("easy", "classical")
        assert api.get(f"/api/worlds/{world}/realism").json()["realism"]["name"] == "pressure_drop"
    assert classroom.session.snapshot()["policy"] == "zero" and classroom.session.realism.name == "ideal"
    bad = api.post("/api/class/send", json={"policy": "nope"}, headers=TEACHER)
    assert bad.status_code == 422 and "nope" in bad.json()["detail"]


def test_collect_gives_every_worlds_last_episode_freed_worlds_included(classroom, api):
    a, b, c = new_world(api), new_world(api), new_world(api)
    finish_an_episode(api, a)
    ended = finish_an_episode(api, a)
    finish_an_episode(api, b)
    assert api.post(f"/api/worlds/{b}/manual/pilot", json={"name": "Grace"}).status_code == 200
    assert api.delete(f"/api/worlds/{b}").status_code == 204  # its episodes go to the class results
    assert api.get("/api/class/collect.csv").status_code == 401
    reply = api.get("/api/class/collect.csv", headers=TEACHER)
    rows = list(csv.DictReader(io.StringIO(reply.text)))
    assert reply.headers["content-type"].startswith("text/csv") and len(rows) == 2  # c finished nothing
    by_pilot = {r["pilot"]: r for r in rows}
    assert by_pilot["Grace"]["freed"] == "True" and by_pilot["Grace"]["outcome"] == "off_table"
    (mine,) = [r for r in rows if r["freed"] == "False"]
    assert int(mine["id"]) == ended["episode_id"] and mine["outcome"] == "off_table"
    assert float(mine["thrust_impulse"]) >= 0 and c not in reply.text and a not in reply.text  # no ids leak
    assert api.get("/api/class/collect").status_code == 401
    table = api.get("/api/class/collect", headers=TEACHER).json()  # what the board's table and plots draw
    assert table["columns"] == list(rows[0])
    assert [{k: "" if v is None else str(v) for k, v in row.items()} for row in table["rows"]] == rows
