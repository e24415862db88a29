"""The flight school over the web API on a real server: every rung starts (a feasible start), an
episode flown by hand from a rung counts on that rung in its own world only, and the class
leaderboard per rung has one entry per world, its best, under its pilot's name."""

from __future__ import annotations

import httpx
import pytest
from support.sessions import TEST_SESSION

from app.server import PlaygroundServer, ServerOptions
from app.session.ladder import RUNG_NAMES
from app.session.limits import MAX_STEPS_PER_REQUEST


@pytest.fixture(scope="module")
def live():
    with PlaygroundServer(ServerOptions(worlds_per_client=4), **TEST_SESSION) as server:
        yield server


def fly_off_the_table(api, base: str, rung: str, push: float) -> dict:
    """Fly ``rung`` by hand with one push along -x until the episode ends (off the table)."""
    assert api.post(f"{base}/policy", json={"name": "manual"}).status_code == 200
    assert api.post(f"{base}/ladder", json={"rung": rung}).status_code == 200
    api.post(f"{base}/pause")
    impulse = {"kind": "impulse", "body": "chaser", "impulse_x": -push, "impulse_y": 0.0}
    assert api.post(f"{base}/perturb", json=impulse).status_code == 200
    state = {}
    for _ in range(10):
        state = api.post(f"{base}/step", json={"steps": MAX_STEPS_PER_REQUEST}).json()["state"]
        if state["outcome"] is not None:
            break
    return state


def test_every_rung_starts_and_says_what_it_teaches(live):
    with httpx.Client(base_url=live.url, timeout=30.0) as api:
        reply = api.get("/api/ladder").json()
        assert [r["name"] for r in reply["rungs"]] == list(RUNG_NAMES) and all(r["teaches"] for r in reply["rungs"])
        assert reply["best"] == dict.fromkeys(RUNG_NAMES)
        for name in RUNG_NAMES:
            assert api.post("/api/ladder", json={"rung": name}).status_code == 200, name
        bad = api.post("/api/ladder", json={"rung": "moon"})
        assert bad.status_code == 422 and "moon" in bad.json()["detail"]


def test_a_rung_flown_by_hand_counts_in_its_world_and_on_the_class_leaderboard(live):
    with httpx.Client(base_url=live.url, timeout=30.0) as api:
        a, b = (f"/api/worlds/{api.post('/api/worlds').json()['id']}" for _ in range(2))
        api.post(f"{a}/manual/pilot", json={"name": "Ada"})
        api.post(f"{b}/manual/pilot", json={"name": "Grace"})
        slow = fly_off_the_table(api, a, "far", 0.6)
        fast = fly_off_the_table(api, a, "far", 1.0)
        other = fly_off_the_table(api, b, "far", 1.0)
        assert slow["outcome"] == fast["outcome"] == other["outcome"] == "off_table"
        best_a = api.get(f"{a}/ladder").json()["best"]
        assert best_a["far"]["id"] in (slow["episode_id"], fast["episode_id"])
        assert best_a["far"]["episode_return"] == max(slow["episode_return"], fast["episode_return"])
        assert (
            best_a["easy"] is None and api.get("/api/ladder").json()["best"]["far"] is None
        )  # the class world flew none
        board = api.get("/api/ladder/class").json()
        assert [e["pilot"] for e in board["far"]] == sorted(
            ["Ada", "Grace"],
            key=lambda p: -{"Ada": best_a["far"]["episode_return"], "Grace": other["episode_return"]}[p],
        )
        assert board["ic2"] == []
