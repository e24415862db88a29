"""The class leaderboard shared by every world's School tab (app.session.ladder.SharedLeaderboard):
one pass over the worlds serves every reader until it is ``max_age_s`` old, then the next reader
sees what was flown meanwhile."""

from __future__ import annotations

import time

from support.sessions import TEST_SESSION

from app.session.ladder import SharedLeaderboard, start_rung
from app.session.live import LiveSession
from app.session.manual import MANUAL
from app.session.worlds import WorldRegistry


def fly_far_off_the_table(session: LiveSession) -> dict:
    """The "far" rung flown by hand with one push along -x until the episode ends; its summary."""
    session.set_policy(MANUAL)
    session.pause()
    start_rung(session, "far")
    session.apply_impulse("chaser", (-1.0, 0.0))
    while session.snapshot()["outcome"] is None:
        session.step_once()
    return session.episodes()[-1]


def test_one_pass_serves_every_reader_until_it_is_old():
    class_world = LiveSession(**TEST_SESSION).start()
    worlds = WorldRegistry(class_world, TEST_SESSION)
    try:
        world = worlds.create("10.0.0.1")
        board = SharedLeaderboard(worlds, max_age_s=0.5)
        first = board()
        assert first["far"] == []
        flown = fly_far_off_the_table(world.session)
        assert board() is first and first["far"] == [], "within max_age_s every reader gets the same pass"
        time.sleep(0.6)
        (entry,) = board()["far"]
        assert (entry["id"], entry["world"], entry["pilot"]) == (flown["id"], 1, "student 1")
        assert entry["episode_return"] == flown["episode_return"]
    finally:
        worlds.stop()
        class_world.stop()
