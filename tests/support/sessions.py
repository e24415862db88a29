"""The live session as the tests set it up."""

from __future__ import annotations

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
