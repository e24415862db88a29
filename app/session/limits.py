"""The playground's input limits, shared by the live session, the panel, the viewer's input
checks and the web API's request schemas (so every way in is held to the same rule).

Physical limits come from :mod:`sim.params`; these are the playground's own choices.
"""

from __future__ import annotations

from sim import params as P

SPEED_RANGE = (0.25, 10.0)
"""Allowed simulation speed, simulated seconds per wall second."""
TARGET_SPIN_LIMIT = 2 * P.TARGET_SPIN_TRAINING_RANGE
"""The playground lets the target spin up to twice the training range, +/-20 deg/s [rad/s]."""
EASY_START = "easy"
"""The named start for learning to fly by hand (:data:`EASY_START_FIELDS`)."""
EASY_START_FIELDS = dict(
    x_c=1.1,
    y_c=1.3,
    q_c=-90 * P.DEG,
    q1=-31 * P.DEG,
    q2=72 * P.DEG,
    q3=-41 * P.DEG,
    x_t=2.3,
    y_t=1.2,
    q_t=90 * P.DEG,
    qd_t=0.0,
)
"""The easy start [m, rad, rad/s]: a still target whose docking cone faces the chaser, and the arm
already pointing into it, its end-effector 0.15 m out along the cone's axis from the port."""
INITIAL_CONDITIONS = ("random", "ic1", "ic2", "ic3", EASY_START)
"""Named starts: a seeded Table 3 draw, one of the paper's Table 4 cases, or the easy start."""
DEMO_START = "ic2"
"""The playground's default start: Table 4 IC 2, the paper's second laboratory case (the shipped
policy's capture time from each Table 4 start is in ``policies/trained/MODEL_CARD.md``)."""
HISTORY_LIMIT = 50
"""Finished episodes kept for download unless told otherwise (``--history``)."""
MAX_SEED = 2**32 - 1
"""Largest seed of a random start."""
MAX_STEPS_PER_REQUEST = 50
"""Most guidance steps one /api/step request runs (10 s simulated), so a request holds the world briefly."""
MAX_BODY_BYTES = 64 * 1024
"""Largest request body, and largest websocket message from a browser, the server reads [bytes]."""
EXCERPT_CHARS = 40
"""Longest quote of a bad value in an error message [characters]."""


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)``, cut to about ``limit`` characters: how an error message quotes a bad value."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


def short(text: str, limit: int = EXCERPT_CHARS) -> str:
    """``text`` cut to at most ``limit`` characters (an ellipsis marks a cut)."""
    return text if len(text) <= limit else f"{text[: limit - 3]}..."
