"""The live session's run settings a person toggles (pause, auto-restart) and the check of a flag."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.session.limits import excerpt


def flag(name: str, value) -> bool:
    """``value`` as a bool, else ValueError naming ``name`` (no truthiness: 0, "no" or None are refused)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {excerpt(value)}")
    return bool(value)


@dataclass
class RunSettings:
    """``paused``: the loop holds the world; ``auto_restart``: a new episode starts by itself
    after one ends (``restart_delay_s`` wall seconds after it froze); ``post_capture_s``: simulated
    seconds the combined body is shown after a capture."""

    paused: bool = False
    auto_restart: bool = False
    post_capture_s: float = 10.0
    restart_delay_s: float = 3.0
