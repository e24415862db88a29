"""The post-capture guidance phase in the live session, exact replay of recorded runs, and the
ghost run ("Replay beside") beside the live one: the real LiveSession on the real pymunk twin,
a real PlaygroundServer over httpx, and real Chromium for the ghost's scene nodes."""

from __future__ import annotations

import math

import httpx
import numpy as np
import pytest
from support.sessions import TEST_SESSION, finish_an_episode
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.ghost import RECORDED, GhostRun
from app.session.live import LiveSession
from app.session.runs import ACT, POST_CAPTURE
from app.viewer.panel.ghost import ghost_readout
from policies.evaluation.evaluate import pymunk_episodes
from policies.registry import available_policies, load_policy
from sim import params as P
from sim.initial_conditions import InitialConditions
from sim.twin.measures import combined_motion

METRE_TOLERANCE = 1e-9
TOKEN = "ghost-test-token-0123456789abcdef0123456789"


def step_until(session: LiveSession, done, limit: int = P.MAX_EPISODE_STEPS + 200) -> list[dict]:
    """``session.step_once()`` until ``done(snapshot)``; returns the records."""
    records = []
    for _ in range(limit):
        records.append(session.step_once())
        if done(session.snapshot()):
            return records
    raise AssertionError(f"not done after {limit} steps: {session.snapshot()['phase']}")


def assert_same_state(world_a, world_b) -> None:
    for a, b in zip(world_a.generalised_state(), world_b.generalised_state(), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=METRE_TOLERANCE)


@pytest.fixture(scope="module")
def classical_ic1():
    """A live session that flew classical from Table 4 IC 1 through capture and detumble to rest
    (paused, stepped), with the records and the detumble snapshots seen on the way."""
    session = LiveSession("classical", initial_condition="ic1", post_capture_s=0.0)
    seen = []

    def done(snap):
        if snap["phase"] == "detumbling":
            seen.append(snap["detumble"])
        return snap["phase"] == "post_capture"

    records = step_until(session, done)
    yield session, records, seen
    session.stop()


def test_classical_captures_ic1_and_detumbles_to_rest_with_the_phase_shown(classical_ic1):
    session, records, seen = classical_ic1
    phases = [r["phase"] for r in records]
    assert phases[0] == "running" and "detumbling" in phases and phases[-1] == "post_capture"
    first_detumble = phases.index("detumbling")
    assert set(phases[first_detumble:-1]) == {"detumbling"}  # no gap, then the hold after rest
    assert seen and all(d["active"] and d["rest_time"] is None for d in seen)
    assert [d["elapsed"] for d in seen] == sorted(d["elapsed"] for d in seen) and seen[-1]["fuel"] > 0
    # the detumble law's base effort is recorded, within the effort limits, joints unpowered
    detumble = [r for r in records if r["phase"] == "detumbling"][1:]
    efforts = np.array([[r["u_x"], r["u_y"], r["u_c"], r["u_1"], r["u_2"], r["u_3"]] for r in detumble])
    assert np.abs(efforts[:, :3]).max() > 0 and np.all(np.abs(efforts[:, :3]) <= P.EFFORT_LIMITS[:3])
    assert np.all(efforts[:, 3:] == 0)

    snap = session.snapshot()
    summary = session.episodes()[-1]
    assert snap["outcome"] == summary["outcome"] == "captured" and snap["status"] == "captured"
    assert snap["detumble"]["active"] is False and snap["detumble"]["rest_time"] == summary["rest_time"]
    assert 0 < summary["rest_time"] <= P.DETUMBLE_DURATION and summary["detumble_fuel"] > 0
    speed, spin = combined_motion(session._world)
    assert abs(spin) < P.REST_ANGULAR_RATE and speed < P.REST_LINEAR_SPEED

    # the same phase logic as the evaluation in the twin: the same time to rest and fuel
    twin = pymunk_episodes(load_policy("classical"), 1, 0, initial_conditions=InitialConditions.table4("ic1"))
    assert summary["rest_time"] == pytest.approx(twin.rest_time[0], abs=1e-12)
    assert summary["detumble_fuel"] == pytest.approx(twin.detumble_fuel[0], abs=1e-12)


def test_the_recorded_classical_run_replays_exactly(classical_ic1):
    session, records, _ = classical_ic1
    run = session.recorded_run(session.snapshot()["episode_id"])
    kinds = [s.kind for s in run.steps]
    assert len(run.steps) == len(records) and ACT in kinds and POST_CAPTURE in kinds
    replayed = GhostRun(run, RECORDED, 0, session.config).fly(len(run.steps))
    assert replayed.time == pytest.approx(session.time, abs=1e-12)
    assert replayed.status == "captured" and replayed.captured
    assert_same_state(replayed, session._world)


@pytest.mark.skipif("d4pg" not in available_policies(), reason="no trained weights shipped")
def test_the_learned_policy_keeps_stopping_guidance_at_capture():
    session = LiveSession("d4pg", initial_condition="ic1", post_capture_s=0.0)
    records = step_until(session, lambda s: s["phase"] != "running")
    assert session.snapshot()["outcome"] == "captured", session.snapshot()["status"]
    session.step_once()
    snap = session.snapshot()
    assert snap["phase"] == "post_capture" and snap["detumble"] is None
    assert session.episodes()[-1]["rest_time"] is None
    run = session.recorded_run(snap["episode_id"])
    assert {s.kind for s in run.steps} == {ACT} and len(run.steps) == len(records) + 1
    assert run.steps[-1].values == (0.0,) * 6  # no guidance after the capture


@pytest.mark.slow
def test_a_run_of_arbitrary_commands_from_a_seeded_draw_replays_exactly():
    """The random policy's commands, as arbitrary as a student's (it is not re-run: its stream is
    unseeded), from a seeded Table 3 draw with the target's spin overridden."""
    session = LiveSession("random", initial_condition="random", seed=4242)
    session.reset("random", seed=4242, target_spin=math.radians(-3.0))
    records = step_until(session, lambda s: s["outcome"] is not None or s["step"] >= 150)
    episode_id = session.snapshot()["episode_id"]
    run = session.recorded_run(episode_id)
    assert run.start.seed == 4242 and run.start.target_spin == pytest.approx(math.radians(-3.0))
    values = np.array([s.values for s in run.steps])
    assert len(values) == len(records) and np.abs(values).max() > 0.1 * P.ACTION_BOUNDS.min()
    replayed = GhostRun(run, RECORDED, 0, session.config).fly(len(run.steps))
    assert replayed.status == session._world.status
    assert_same_state(replayed, session._world)
    # the replay is deterministic: a second one lands on the same state, and JSON round-trips the values
    np.testing.assert_array_equal(
        GhostRun(run, RECORDED, 0, session.config).fly(len(run.steps)).generalised_state()[0],
        replayed.generalised_state()[0],
    )
    assert [tuple(s["values"]) for s in run.as_dict()["steps"]] == [s.values for s in run.steps]


def test_a_recorded_ghost_flies_in_step_with_the_live_rerun_and_never_touches_it(classical_ic1):
    """Replay beside with the episode's own commands while the live world flies classical again
    from the same start: both are the same run, so they agree at every step; a push on the live
    world then leaves the ghost alone."""
    session, records, _ = classical_ic1
    episode_id = session.snapshot()["episode_id"]
    snap = session.start_ghost(episode_id, "recorded")
    assert snap["episode_id"] == episode_id + 1 and snap["ghost"]["time"] == snap["time"] == 0.0
    ghost = session._control.ghost.world
    assert_same_state(ghost, session._world)  # the same start
    for record in records[:40]:
        step = session.step_once()
        assert step["time"] == pytest.approx(record["time"], abs=1e-12)
        assert session.snapshot()["ghost"]["time"] == session.time
        assert_same_state(ghost, session._world)
    before = ghost.generalised_state()
    session.push_chaser()
    session.step_once()
    live_v = session.generalised_state()[1][:2]
    assert np.linalg.norm(live_v - ghost.generalised_state()[1][:2]) > 0.5 * np.linalg.norm(P.PUSH_DELTA_V)
    assert ghost.time == session.time and not np.array_equal(before[0], ghost.generalised_state()[0])
    session.reset("ic1")
    assert session.snapshot()["ghost"] is None and session.ghost_frame() is None


@pytest.mark.slow
def test_a_recorded_ghost_of_a_perturbed_episode_says_it_does_not_repeat_the_perturbations():
    session = LiveSession("classical", initial_condition="ic1", post_capture_s=0.0)
    try:
        step_until(session, lambda snap: snap["time"] >= 1.0)
        session.push_chaser()
        session.apply_impulse("target", (0.0, 0.02))
        step_until(session, lambda snap: snap["phase"] in ("post_capture", "finished"))
        episode_id = session.snapshot()["episode_id"]
        session.reset("ic1")  # the pushed episode is now a finished one
        assert session.episodes()[-1]["perturbations"] == 2
        for guidance, said in (("recorded", True), ("classical", False)):
            ghost = session.start_ghost(episode_id, guidance)["ghost"]
            assert ghost["perturbations"] == 2
            assert ("perturbed live 2 times" in ghost_readout(ghost)) is said, ghost_readout(ghost)
    finally:
        session.stop()


@pytest.mark.slow
def test_a_classical_ghost_detumbles_like_the_live_classical_run(classical_ic1):
    session, _, _ = classical_ic1
    flown = next(e for e in session.episodes() if e["policy"] == "classical")
    session.set_policy("zero")  # the live world now flies no guidance beside the ghost
    session.start_ghost(flown["id"], "classical")
    step_until(session, lambda s: s["ghost"]["rest_time"] is not None, limit=200)
    ghost = session.snapshot()["ghost"]
    assert ghost["status"] == "captured" and not ghost["detumbling"]
    assert ghost["rest_time"] == pytest.approx(flown["rest_time"], abs=1e-12)
    assert session.snapshot()["status"] != "captured" and ghost["time"] == session.time


def test_ghost_over_the_web_api(playground):
    session = playground.session
    with httpx.Client(base_url=playground.url, timeout=30.0) as api:
        finished = finish_an_episode(api)
        bad = api.post("/api/ghost", json={"episode_id": finished["id"], "guidance": "autopilot"})
        assert bad.status_code == 422 and "autopilot" in bad.json()["detail"]
        missing = api.post("/api/ghost", json={"episode_id": 9999, "guidance": "classical"})
        assert missing.status_code == 404 and "9999" in missing.json()["detail"]
        assert api.post("/api/ghost", json={"episode_id": "1", "guidance": "zero"}).status_code == 422
        assert api.post("/api/ghost", json={"episode_id": 1, "guidance": "zero", "x": 1}).status_code == 422
        assert api.get("/api/state").json()["ghost"] is None and session.running

        reply = api.post("/api/ghost", json={"episode_id": finished["id"], "guidance": "classical"})
        assert reply.status_code == 200, reply.text
        state = reply.json()
        assert state["ghost"]["guidance"] == "classical" and state["ghost"]["episode_id"] == finished["id"]
        assert state["episode_id"] == finished["id"] + 1 and state["ghost"]["time"] == state["time"]
        frame, ghost = session.frame(), session.ghost_frame()
        assert frame.time == ghost.time
        np.testing.assert_array_equal(ghost.q, frame.q)  # the same start (nothing has moved yet)
        np.testing.assert_array_equal(ghost.target_pose, frame.target_pose)

        stepped = api.post("/api/step", json={"steps": 10}).json()
        assert stepped["state"]["time"] == pytest.approx(10 * P.CONTROL_DT)  # paused since the episode ended
        assert stepped["state"]["ghost"]["time"] == stepped["state"]["time"]
        assert np.abs(session.ghost_frame().q - session.frame().q).max() > 1e-4  # classical moves, zero does not
        # the Episodes tab's line, refreshed by the render thread
        readout = playground.viewer.gui.episodes.ghost.readout
        assert wait_until(lambda: readout.content.startswith(f"Ghost of episode {finished['id']} flying classical"))

        run = api.get(f"/api/episodes/{finished['id']}/run").json()
        assert run["start"]["label"] == "custom" and run["steps"][0]["kind"] == "act"
        assert api.get("/api/episodes/9999/run").status_code == 404

        cleared = api.delete("/api/ghost")
        assert cleared.status_code == 200 and cleared.json()["ghost"] is None
        api.post("/api/ghost", json={"episode_id": finished["id"], "guidance": "zero"})
        assert api.post("/api/reset", json={"preset": "ic1"}).json()["ghost"] is None
        assert session.running and all(np.isfinite(a).all() for a in session.generalised_state())


def test_in_classroom_mode_only_the_token_starts_or_clears_a_ghost():
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        good = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=server.url, headers=good, timeout=30.0) as teacher:
            finished = finish_an_episode(teacher)
        with httpx.Client(base_url=server.url, timeout=30.0) as api:
            body = {"episode_id": finished["id"], "guidance": "classical"}
            assert api.post("/api/ghost", json=body).status_code == 401
            assert api.post("/api/ghost", json=body, headers={"Authorization": "Bearer nope"}).status_code == 403
            assert server.session.snapshot()["ghost"] is None
            assert api.post("/api/ghost", json=body, headers=good).status_code == 200
            assert api.delete("/api/ghost").status_code == 401 and server.session.snapshot()["ghost"] is not None
            assert api.get(f"/api/episodes/{finished['id']}/run").status_code == 200  # reading needs no token


JS_NODE_VISIBLE = """(name) => {
  const node = window.__viserMutable?.nodeRefFromName?.[name];
  return node ? node.visible : null;
}"""


@pytest.mark.browser
def test_the_ghost_appears_in_the_scene(playground, open_page):
    session = playground.session
    with httpx.Client(base_url=playground.url, timeout=30.0) as api:
        finished = finish_an_episode(api)
    page = open_page(playground.viewer_url)
    assert page.evaluate(JS_NODE_VISIBLE, "/ghost/chaser/body") is not None  # built, hidden
    assert page.evaluate(JS_NODE_VISIBLE, "/ghost") is False
    session.start_ghost(finished["id"], "classical")
    session.resume()
    assert wait_until(lambda: page.evaluate(JS_NODE_VISIBLE, "/ghost") is True, timeout=10)
    session.clear_ghost()
    assert wait_until(lambda: page.evaluate(JS_NODE_VISIBLE, "/ghost") is False, timeout=10)
