"""The live session as the tests set it up."""

from __future__ import annotations

from app.session.limits import MAX_STEPS_PER_REQUEST

TEST_SESSION = dict(policy="zero", initial_condition="ic1", auto_restart=False)
"""Session options of the test servers: no guidance (the chaser never thrusts, so it stays put
while the loop runs), a known start (Table 4 IC 1), no restarts."""


def fresh_episode(session) -> None:
    """Back to the test defaults: the zero policy at 1x, a new IC 1 episode, running."""
    session.set_policy("zero")
    session.set_speed(1.0)
    session.set_auto_restart(False)
    session.reset("ic1")
    session.resume()


NEAR_THE_EDGE = dict(
    x_c=0.3, y_c=1.2, q_c_deg=0.0, q1_deg=0.0, q2_deg=0.0, q3_deg=0.0, x_t=2.3, y_t=1.2, q_t_deg=0.0, qd_t_deg_per_s=3.0
)
"""A start 0.15 m from the table's left edge (the zero policy never thrusts)."""


def finish_an_episode(api) -> dict:
    """Push the chaser off the table's left edge and step until the episode ends; returns its summary."""
    api.post("/api/pause")
    assert api.post("/api/reset", json={"initial_conditions": NEAR_THE_EDGE}).status_code == 200
    push = {"kind": "impulse", "body": "chaser", "impulse_x": -1.0, "impulse_y": 0.0}
    assert api.post("/api/perturb", json=push).status_code == 200
    reply = api.post("/api/step", json={"steps": MAX_STEPS_PER_REQUEST})
    assert reply.status_code == 200 and reply.json()["state"]["outcome"] is not None
    episode_id = reply.json()["state"]["episode_id"]
    return api.get(f"/api/episodes/{episode_id}").json()
