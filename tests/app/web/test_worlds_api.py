"""Private worlds over the web API, against a real server (uvicorn, the real LiveSessions over the
pymunk twin, a real viser viewer per world): each world is its own, the class world is left
alone, ids are keys (404 for any other), the caps refuse plainly, and in classroom mode a student
flies a world without the token but never the class world."""

from __future__ import annotations

import json
import secrets
import statistics
import time

import httpx
import pytest
import websockets.sync.client
from support.sessions import NEAR_THE_EDGE, TEST_SESSION, fresh_episode

from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_STEPS_PER_REQUEST
from app.session.worlds import WORLD_ID_BYTES

TOKEN = "worlds-test-token"


@pytest.fixture(scope="module")
def live():
    with PlaygroundServer(ServerOptions(max_worlds=3, worlds_per_client=2), **TEST_SESSION) as server:
        yield server


@pytest.fixture()
def api(live):
    fresh_episode(live.session)
    with httpx.Client(base_url=live.url, timeout=30.0) as client:
        yield client
    for world in live.worlds.worlds():
        live.worlds.free(world.id)


def new_world(api) -> str:
    reply = api.post("/api/worlds")
    assert reply.status_code == 201, reply.text
    return f"/api/worlds/{reply.json()['id']}"


def test_worlds_are_independent_of_each_other_and_of_the_class_world(live, api):
    a, b = new_world(api), new_world(api)
    assert api.post(f"{a}/pause").json()["paused"] is True
    assert api.post(f"{a}/reset", json={"preset": "ic2"}).json()["initial_condition"] == "ic2"
    assert api.post(f"{b}/spin", json={"deg_per_s": 7.0}).json()["target_spin"] == pytest.approx(0.12217, abs=1e-4)
    push = {"kind": "impulse", "body": "chaser", "impulse_x": 0.5, "impulse_y": 0.0}
    assert api.post(f"{a}/perturb", json=push).json()["chaser"]["vx"] > 0
    assert api.post(f"{a}/realism", json={"bundle": "pressure_drop"}).status_code == 200
    assert api.post(f"{b}/policy", json={"name": "manual"}).json()["policy"] == "manual"
    assert api.post(f"{b}/manual", json={"acceleration": [0.01, 0, 0, 0, 0, 0]}).status_code == 200
    assert api.post(f"{b}/manual/pilot", json={"name": "Ada"}).status_code == 200
    assert api.post(f"{b}/speed", json={"factor": 2.0}).json()["speed"] == 2.0
    sa, sb, sc = (api.get(f"{p}/state").json() for p in (a, b, "/api"))
    assert (sa["paused"], sb["paused"], sc["paused"]) == (True, False, False)
    assert (sa["speed"], sb["speed"], sc["speed"]) == (1.0, 2.0, 1.0)
    assert (sa["initial_condition"], sb["initial_condition"], sc["initial_condition"]) == ("ic2", "ic1", "ic1")
    assert sb["chaser"]["vx"] != sa["chaser"]["vx"] and sc["chaser"]["vx"] == 0.0  # zero policy: nothing pushed it
    conditions = [api.get(f"{p}/realism").json()["realism"]["name"] for p in (a, b, "/api")]
    assert conditions == ["pressure_drop", "ideal", "ideal"]
    assert (sa["policy"], sb["policy"], sc["policy"]) == ("zero", "manual", "zero")
    assert api.get(f"{b}/manual").json()["state"]["pilot"] == "Ada"
    assert api.get("/api/manual").json()["state"]["pilot"] != "Ada" != api.get(f"{a}/manual").json()["state"]["pilot"]
    step = api.post(f"{a}/step", json={"steps": 2}).json()  # a paused world steps; the others run on
    assert len(step["records"]) == 2 and step["state"]["time"] == pytest.approx(0.4)
    listing = api.get("/api/worlds").json()["worlds"]
    pilots = sorted(w["pilot"] for w in listing)
    assert pilots[0] == "Ada" and pilots[1].startswith("student ")  # one name per world until renamed
    assert {(w["policy"], w["lab_condition"], w["paused"]) for w in listing} == {
        ("zero", "pressure_drop", True),
        ("manual", "ideal", False),
    }


def test_same_bodies_limits_and_errors_as_the_class_routes(api):
    a = new_world(api)
    for path, body in (("/speed", {"factor": 0}), ("/spin", {"deg_per_s": 1e9}), ("/policy", {"name": "nope"})):
        world, own = api.post(f"{a}{path}", json=body), api.post(f"/api{path}", json=body)
        assert world.status_code == own.status_code == 422 and world.json() == own.json()
    assert api.get(f"{a}/episodes/7").status_code == 404 and api.get(f"{a}/episodes").json() == []


def test_the_stream_of_a_world_carries_its_own_steps(api):
    a = new_world(api)
    api.post(f"{a}/pause")
    api.post("/api/pause")
    url = api.base_url.copy_with(scheme="ws", path=f"{a}/stream")
    with websockets.sync.client.connect(str(url), open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "snapshot"
        api.post(f"{a}/step", json={"steps": 1})
        assert json.loads(ws.recv(timeout=10))["type"] in ("settings", "step")
    api.post("/api/resume")


def not_found_times(api, paths: list[str], rounds: int = 40) -> list[float]:
    """Median time of a 404 from each of ``paths``, asked in turn (so a change of load hits all alike)."""
    times: list[list[float]] = [[] for _ in paths]
    for _ in range(rounds):
        for spent, path in zip(times, paths, strict=True):
            t = time.perf_counter()
            reply = api.get(path)
            spent.append(time.perf_counter() - t)
            assert reply.status_code == 404 and reply.json() == {"detail": "Not Found"}
    return [statistics.median(spent) for spent in times]


def test_a_random_or_freed_id_is_a_404_like_any_unknown_path(api):
    freed = new_world(api)
    api.delete(freed)
    random_id = f"/api/worlds/{secrets.token_urlsafe(WORLD_ID_BYTES)}"
    for path in (f"{freed}/state", f"{random_id}/state", f"{random_id}/episodes"):
        assert api.get(path).json() == {"detail": "Not Found"}
    for path in (f"{freed}/reset", f"{random_id}/pause", f"{random_id}/manual"):
        assert api.post(path, json={}).status_code == 404
    assert (
        api.delete(random_id).status_code == 404
        and api.get(f"/worlds/{secrets.token_urlsafe(8)}/viser/").status_code == 404
    )
    assert api.get("/api/no-such-route").json() == {"detail": "Not Found"}
    random_time, freed_time = not_found_times(api, [f"{random_id}/state", f"{freed}/state"])
    # no clue whether an id ever named a world (the bound allows for a busy shared machine)
    assert abs(random_time - freed_time) < max(0.002, 0.35 * max(random_time, freed_time))


def test_the_caps_refuse_with_a_plain_reason(live, api):
    new_world(api), new_world(api)
    reply = api.post("/api/worlds")
    assert reply.status_code == 429 and "at most 2 each" in reply.json()["detail"]
    live.worlds.create("192.0.2.7")  # another computer takes the last place
    reply = api.post("/api/worlds")
    assert reply.status_code == 503 and reply.json()["detail"].startswith("the class is full: 3 private worlds")
    assert api.get("/api/worlds").json()["max_worlds"] == 3


@pytest.fixture(scope="module")
def classroom():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


def test_in_classroom_mode_a_student_flies_a_world_without_the_token_but_never_the_class_world(classroom):
    with httpx.Client(base_url=classroom.url, timeout=30.0) as student:
        reply = student.post("/api/worlds")
        assert reply.status_code == 201
        mine = f"/api/worlds/{reply.json()['id']}"
        assert student.post(f"{mine}/policy", json={"name": "manual"}).status_code == 200
        assert student.post(f"{mine}/manual", json={"acceleration": [0.02, 0, 0, 0, 0, 0]}).status_code == 200
        assert student.post(f"{mine}/step", json={"steps": 3}).json()["state"]["chaser"]["vx"] > 0
        assert student.post(f"{mine}/reset", json={"preset": "easy"}).status_code == 200
        for path in ("/api/pause", "/api/reset", "/api/policy"):
            assert student.post(path, json={"name": "manual"}).status_code == 401
        assert student.get("/api/worlds").status_code == 401  # the list of ids is the instructor's
        other = classroom.worlds.create("192.0.2.8")
        guessed = f"/api/worlds/{other.id[:-4]}AAAA"
        assert student.post(f"{guessed}/pause").status_code == 404 and other.session.snapshot()["paused"] is False
        teacher = {"Authorization": f"Bearer {TOKEN}"}
        listing = student.get("/api/worlds", headers=teacher).json()["worlds"]
        assert {w["id"] for w in listing} == {mine.rsplit("/", 1)[1], other.id}
        assert student.post(f"/api/worlds/{other.id}/pause", headers=teacher).json()["paused"] is True
        assert student.delete(mine).status_code == 204 and student.get(f"{mine}/state").status_code == 404
        assert classroom.session.snapshot()["policy"] == "zero"  # the class world never changed hands


def test_a_manual_run_lands_on_its_own_worlds_leaderboard_only(api):
    a, b = new_world(api), new_world(api)
    assert api.post(f"{a}/policy", json={"name": "manual"}).status_code == 200
    assert api.post(f"{a}/manual/pilot", json={"name": "Ada"}).status_code == 200
    api.post(f"{a}/pause")
    assert api.post(f"{a}/reset", json={"initial_conditions": NEAR_THE_EDGE}).status_code == 200
    push = {"kind": "impulse", "body": "chaser", "impulse_x": -1.0, "impulse_y": 0.0}
    assert api.post(f"{a}/perturb", json=push).status_code == 200
    ended = api.post(f"{a}/step", json={"steps": MAX_STEPS_PER_REQUEST}).json()["state"]
    assert ended["outcome"] == "off_table"
    (entry,) = api.get(f"{a}/leaderboard").json()["entries"]
    assert entry["pilot"] == "Ada" and entry["episode_id"] == ended["episode_id"]
    assert api.get(f"{b}/leaderboard").json()["entries"] == []
    assert all(e["pilot"] != "Ada" for e in api.get("/api/leaderboard").json()["entries"])
