"""The web API against a real server: uvicorn on a free loopback port, the real LiveSession
over the pymunk twin, the real viser viewer; requests through httpx and websockets. Every
check reads the physics back (from the API and from the session the GUI drives)."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import time

import httpx
import numpy as np
import pytest
import websockets.sync.client
from support.sessions import TEST_SESSION, finish_an_episode, fresh_episode
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_STEPS_PER_REQUEST
from sim import params as P


@pytest.fixture(scope="module")
def live():
    """One server for the module: zero policy, Table 4 IC 1, no auto-restart."""
    with PlaygroundServer(**TEST_SESSION) as server:
        yield server


@pytest.fixture()
def api(live):
    """An httpx client on ``live``, which starts each test running at 1x from IC 1."""
    fresh_episode(live.session)
    with httpx.Client(base_url=live.url, timeout=30.0) as client:
        yield client


def world(live):
    """(q (6,), qd (6,), target pose (3,), target velocity (3,)) read from the pymunk world."""
    return live.session.generalised_state()


def test_state_has_simulated_time_and_status_and_time_advances(live, api):
    first = api.get("/api/state").json()
    assert first["status"] == "approaching" and first["phase"] == "running"
    time.sleep(0.6)
    later = api.get("/api/state").json()
    assert later["time"] > first["time"] + 0.3
    assert later["episode_id"] == first["episode_id"]


def test_pause_step_resume(live, api):
    api.post("/api/pause")
    t0 = api.get("/api/state").json()["time"]
    time.sleep(0.4)
    assert api.get("/api/state").json()["time"] == t0
    reply = api.post("/api/step", json={"steps": 3}).json()
    times = [r["time"] for r in reply["records"]]
    assert len(times) == 3 and t0 < times[0] <= t0 + P.CONTROL_DT + 1e-9
    np.testing.assert_allclose(np.diff(times), P.CONTROL_DT, atol=1e-9)
    assert reply["state"]["time"] == pytest.approx(times[-1]) == pytest.approx(live.session.time)
    assert reply["state"]["paused"]
    api.post("/api/resume")
    assert wait_until(lambda: api.get("/api/state").json()["time"] > times[-1] + 0.2, timeout=5)


def test_speed_changes_simulated_seconds_per_wall_second(live, api):
    assert api.post("/api/speed", json={"factor": 5}).json()["speed"] == 5
    t0, w0 = api.get("/api/state").json()["time"], time.monotonic()
    time.sleep(1.0)
    t1, w1 = api.get("/api/state").json()["time"], time.monotonic()
    assert (t1 - t0) / (w1 - w0) > 2.5  # at 1x it cannot exceed ~1


def test_spin_sets_the_target_rate_in_the_world_and_the_gui_slider(live, api):
    reply = api.post("/api/spin", json={"deg_per_s": -7.5})
    assert reply.status_code == 200
    assert world(live)[3][2] == pytest.approx(math.radians(-7.5), abs=1e-12)
    assert wait_until(lambda: live.viewer.gui.control.spin.value == -7.5, timeout=3)


def test_reset_to_a_preset_a_seeded_draw_and_explicit_conditions(live, api):
    before = api.get("/api/state").json()["episode_id"]
    state = api.post("/api/reset", json={"preset": "ic2"}).json()
    assert state["episode_id"] == before + 1 and state["initial_condition"] == "ic2"
    ic = P.TABLE4_INITIAL_CONDITIONS["ic2"]
    q, _, target, _ = world(live)
    np.testing.assert_allclose(q[3:], [ic["q1"], ic["q2"], ic["q3"]], atol=0.02)
    np.testing.assert_allclose(target[:2], [ic["x_t"], ic["y_t"]], atol=0.02)

    api.post("/api/pause")
    a = api.post("/api/reset", json={"preset": "random", "seed": 7}).json()
    pose_a = world(live)[0].copy()
    b = api.post("/api/reset", json={"preset": "random", "seed": 7}).json()
    assert a["seed"] == b["seed"] == 7
    np.testing.assert_allclose(world(live)[0], pose_a)

    fields = dict(
        x_c=0.8,
        y_c=1.0,
        q_c_deg=30.0,
        q1_deg=20.0,
        q2_deg=-40.0,
        q3_deg=10.0,
        x_t=2.5,
        y_t=1.4,
        q_t_deg=-60.0,
        qd_t_deg_per_s=4.0,
    )
    assert api.post("/api/reset", json={"initial_conditions": fields}).status_code == 200
    q, qd, target, target_vel = world(live)
    np.testing.assert_allclose(q, [0.8, 1.0, *np.radians([30.0, 20.0, -40.0, 10.0])], atol=1e-9)
    np.testing.assert_allclose(target, [2.5, 1.4, math.radians(-60.0)], atol=1e-9)
    assert target_vel[2] == pytest.approx(math.radians(4.0))
    assert np.allclose(qd, 0.0)


def test_an_infeasible_start_is_refused_and_leaves_the_world_alone(live, api):
    api.post("/api/pause")
    before = api.get("/api/state").json()
    overlapping = dict(
        x_c=2.2, y_c=1.2, q_c_deg=0, q1_deg=0, q2_deg=0, q3_deg=0, x_t=2.3, y_t=1.2, q_t_deg=0, qd_t_deg_per_s=0
    )
    reply = api.post("/api/reset", json={"initial_conditions": overlapping})
    assert reply.status_code == 422 and "overlap" in reply.json()["detail"]
    after = api.get("/api/state").json()
    assert after["episode_id"] == before["episode_id"] and after["chaser"] == before["chaser"]


def test_policy_switch_is_seen_by_the_gui_and_flies(live, api):
    assert api.get("/api/policies").json()["current"] == "zero"
    assert api.post("/api/policy", json={"name": "random"}).json()["policy"] == "random"
    assert wait_until(lambda: live.viewer.gui.control.policy.value == "random", timeout=3)
    assert wait_until(lambda: any(abs(r["a_x"]) > 0 for r in live.session.records()), timeout=3)
    reply = api.post("/api/policy", json={"name": "../../etc/passwd"})
    assert reply.status_code == 422 and "allowed" in reply.json()["detail"]


def test_impulse_changes_the_total_linear_momentum_by_exactly_the_impulse(live, api):
    api.post("/api/pause")
    before = api.get("/api/state").json()["linear_momentum"]["total"]
    reply = api.post("/api/perturb", json={"kind": "impulse", "body": "chaser", "impulse_x": 0.6, "impulse_y": -0.3})
    assert reply.status_code == 200
    after = reply.json()["linear_momentum"]["total"]
    np.testing.assert_allclose(np.subtract(after, before), [0.6, -0.3], atol=1e-9)
    target = api.post("/api/perturb", json={"kind": "impulse", "body": "target", "impulse_x": 0.0, "impulse_y": 0.5})
    p_target = target.json()["linear_momentum"]["target"]
    assert p_target[1] == pytest.approx(0.5, abs=1e-9)


def test_move_puts_a_platform_at_the_pose_and_refuses_leaving_the_table(live, api):
    api.post("/api/pause")
    reply = api.post("/api/perturb", json={"kind": "move", "body": "chaser", "x": 1.0, "y": 0.8, "angle_deg": 30})
    assert reply.status_code == 200
    np.testing.assert_allclose(world(live)[0][:3], [1.0, 0.8, math.radians(30)], atol=1e-9)
    refused = api.post("/api/perturb", json={"kind": "move", "body": "target", "x": 0.05, "y": 1.2, "angle_deg": 0})
    assert refused.status_code == 409 and "table" in refused.json()["detail"]
    np.testing.assert_allclose(
        world(live)[2][:2],
        [P.TABLE4_INITIAL_CONDITIONS["ic1"]["x_t"], P.TABLE4_INITIAL_CONDITIONS["ic1"]["y_t"]],
        atol=0.01,
    )


def test_the_two_paper_experiments_and_release(live, api):
    api.post("/api/pause")
    assert abs(world(live)[3][2]) > 0.05  # IC 1 spins at 5 deg/s
    assert api.post("/api/perturb", json={"kind": "stop_target"}).status_code == 200
    np.testing.assert_allclose(world(live)[3], 0.0, atol=1e-12)
    v0 = world(live)[1][:2].copy()
    assert api.post("/api/perturb", json={"kind": "push_chaser"}).status_code == 200
    assert np.linalg.norm(world(live)[1][:2] - v0) > 1e-3
    reply = api.post("/api/perturb", json={"kind": "release_capture"})
    assert reply.status_code == 409 and "captur" in reply.json()["detail"]


@pytest.mark.parametrize(
    "path, body, field, words",
    [
        ("/api/spin", {"deg_per_s": 25}, "deg_per_s", ["-20", "20", "deg/s"]),
        ("/api/spin", {"deg_per_s": "fast"}, "deg_per_s", ["number"]),
        ("/api/spin", {}, "deg_per_s", ["required"]),
        ("/api/speed", {"factor": 0.1}, "factor", ["0.25", "10"]),
        ("/api/speed", {"factor": 1, "extra": 2}, "extra", ["not permitted"]),
        ("/api/reset", {"preset": "ic9"}, "preset", ["ic1"]),
        ("/api/reset", {"preset": "random", "seed": -1}, "seed", ["0", str(2**32 - 1)]),
        ("/api/reset", {"initial_conditions": {"x_c": 1}}, "initial_conditions.y_c", ["required"]),
        ("/api/step", {"steps": 0}, "steps", ["1", str(MAX_STEPS_PER_REQUEST)]),
        ("/api/perturb", {"kind": "impulse", "body": "chaser", "impulse_x": 5, "impulse_y": 0}, "impulse_x", ["N s"]),
        ("/api/perturb", {"kind": "move", "body": "moon", "x": 1, "y": 1, "angle_deg": 0}, "body", ["chaser"]),
        ("/api/perturb", {"kind": "teleport"}, "body", ["impulse", "move", "stop_target"]),
        ("/api/perturb", {"kind": "move", "body": "chaser", "x": 9, "y": 1, "angle_deg": 0}, "x", ["0", "3.5", "m"]),
    ],
)
def test_bad_requests_get_422_naming_the_field_and_range_and_change_nothing(live, api, path, body, field, words):
    api.post("/api/pause")
    before = api.get("/api/state").json()
    reply = api.post(path, json=body)
    assert reply.status_code == 422, reply.text
    detail = reply.json()["detail"]
    assert field.split(".")[-1] in detail or field in detail, detail
    for word in words:
        assert word in detail, detail
    after = api.get("/api/state").json()
    for key in ("time", "episode_id", "chaser", "target", "speed", "policy"):
        assert after[key] == before[key], key


@pytest.mark.parametrize(
    "raw", [b'{"deg_per_s": NaN}', b'{"deg_per_s": Infinity}', b'{"deg_per_s": 1e999}', b"{not json", b"[1, 2]"]
)
def test_non_finite_or_malformed_bodies_never_reach_the_world(live, api, raw):
    spin = world(live)[3][2]
    reply = api.post("/api/spin", content=raw, headers={"content-type": "application/json"})
    assert reply.status_code == 422, reply.text
    assert world(live)[3][2] == spin
    assert np.isfinite(np.concatenate(world(live))).all()


def test_stream_pushes_every_control_step(live, api):
    api.post("/api/speed", json={"factor": 4})
    url = live.url.replace("http://", "ws://") + "/api/stream"
    with websockets.sync.client.connect(url, open_timeout=10) as ws:
        first = json.loads(ws.recv(timeout=10))
        assert first["type"] == "snapshot" and "time" in first["state"]
        steps, deadline = [], time.monotonic() + 10
        while len(steps) < 8 and time.monotonic() < deadline:
            event = json.loads(ws.recv(timeout=10))
            if event["type"] == "step":
                steps.append(event["record"])
    assert len(steps) == 8
    np.testing.assert_allclose(np.diff([r["time"] for r in steps]), P.CONTROL_DT, atol=1e-9)
    assert [r["step"] for r in steps] == list(range(steps[0]["step"], steps[0]["step"] + 8))


def test_telemetry_csv_round_trips_to_the_recorded_outcome(live, api):
    summary = finish_an_episode(api)
    assert summary["outcome"] == "off_table" and 2 < summary["steps"] < 50
    assert summary["id"] in [e["id"] for e in api.get("/api/episodes").json()]

    reply = api.get(f"/api/episodes/{summary['id']}/telemetry", params={"format": "csv"})
    assert reply.status_code == 200 and reply.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(reply.text)))
    assert len(rows) == summary["steps"]
    last = rows[-1]
    assert last["status"] == summary["outcome"]
    assert float(last["time"]) == summary["duration"]
    assert float(last["episode_return"]) == summary["episode_return"]
    assert math.fsum(float(r["reward"]) for r in rows) == pytest.approx(summary["episode_return"], abs=1e-9)
    assert [int(r["step"]) for r in rows] == list(range(1, len(rows) + 1))

    data = api.get(f"/api/episodes/{summary['id']}/telemetry").json()
    assert data["episode"]["outcome"] == "off_table" and len(data["records"]) == len(rows)
    for row, record in zip(rows, data["records"], strict=False):
        assert float(row["h_total"]) == record["h_total"] and float(row["x_c"]) == record["x_c"]


def test_unknown_episodes_are_404(live, api):
    assert api.get("/api/episodes/987654/telemetry").status_code == 404
    assert api.get("/api/episodes/987654/telemetry", params={"format": "csv"}).status_code == 404
    assert api.get("/api/episodes/987654").status_code == 404
    assert api.get("/api/episodes/1/telemetry", params={"format": "xml"}).status_code == 422


def test_history_is_bounded_and_record_writes_every_episode(tmp_path):
    with (
        PlaygroundServer(
            ServerOptions(record_dir=str(tmp_path)),
            policy="zero",
            initial_condition="ic1",
            auto_restart=False,
            history_limit=2,
        ) as server,
        httpx.Client(base_url=server.url, timeout=30.0) as api,
    ):
        ids = []
        for _ in range(3):
            ids.append(finish_an_episode(api)["id"])
            api.post("/api/reset", json={"preset": "ic1"})
        assert [e["id"] for e in api.get("/api/episodes").json()] == ids[1:]  # the oldest was dropped
        assert api.get(f"/api/episodes/{ids[0]}/telemetry").status_code == 404
        kept = api.get(f"/api/episodes/{ids[2]}/telemetry", params={"format": "csv"}).text
    files = sorted(tmp_path.glob("*.csv"))
    names = [f.name for f in files]
    assert len([n for n in names if n.endswith("-off_table.csv")]) == 3, names
    assert any(f.read_text() == kept for f in files)  # the file on disk is the download
    first = list(csv.DictReader(io.StringIO(files[0].read_text())))
    assert first[-1]["status"] == "off_table" and float(first[0]["x_c"]) < 0.3


def test_landing_page_and_docs_are_served_without_external_links(live, api):
    page = api.get("/")
    assert page.status_code == 200 and "capturelab" in page.text
    assert "/docs" in page.text and "model-card" in page.text
    for asset in ("/static/app.js", "/static/style.css", "/static/viewer.css", "/viser/"):
        reply = api.get(asset)
        assert reply.status_code == 200, asset
    assert api.get("/viser/").text.count('<link rel="stylesheet" href="/static/viewer.css">') == 1
    for text in (page.text, api.get("/static/app.js").text, api.get("/static/style.css").text):
        assert "http://" not in text.replace("http://<", "") and "https://" not in text
    assert api.get("/docs").status_code == 200
    schema = api.get("/openapi.json").json()
    spin = schema["components"]["schemas"]["SpinRequest"]["properties"]["deg_per_s"]
    assert spin["minimum"] == -20 and spin["maximum"] == 20 and spin["x-unit"] == "deg/s"
    info = api.get("/api/info").json()
    assert info["viser"]["path"] == "/viser/" and info["token_required"] is False


def test_the_model_card_of_the_loaded_policy(live, api):
    from app.web.model_card import model_card_path

    assert api.get("/api/info").json()["model_card"] is None  # the zero baseline has none
    assert api.get("/model-card/").status_code == 404 and api.get("/api/model-card").status_code == 404
    if model_card_path("d4pg") is None or "d4pg" not in api.get("/api/policies").json()["available"]:
        pytest.skip("no trained policy with a model card is shipped yet")
    api.post("/api/policy", json={"name": "d4pg"})
    assert api.get("/api/info").json()["model_card"] == "/model-card/"
    page = api.get("/model-card/")
    assert page.status_code == 200 and "<h1" in page.text
    for src in re.findall(r'<img src="([^"]+)"', page.text):
        assert src.startswith("http") is False
        assert api.get(f"/model-card/{src}").status_code == 200, src
    assert api.get("/api/model-card").text == model_card_path("d4pg").read_text(encoding="utf-8")
