"""What the panel's tabs share: the rule of a button and of a dropdown, how a number and a
status are written for a person, and the type of a control's action runner.

Degrees are used only in the panel, where a person reads or types an angle.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import viser

from app.session.limits import excerpt
from app.session.live import RELEASED
from sim import params as P

Act = Callable[[viser.GuiEvent, Callable[[], object]], None]
"""``act(event, fn)``: run a control's action ``fn`` for a person's ``event``, showing a refusal to that person."""

STATUS_LABELS = {
    "approaching": "approaching",
    "mid_way": f"mid-way (inside {P.MIDWAY_RADIUS:g}\u00a0m)",
    "captured": "captured",
    RELEASED: "released: two free bodies drifting on together",
    "collided": "collided",
    "off_table": "off the table",
    "timeout": "timed out",
}
"""How the panel, the overlay and the episode list name a status or an outcome."""


def status_label(status: str) -> str:
    return STATUS_LABELS.get(status, status)


def deg(x: float | None) -> float:
    return float("nan") if x is None else math.degrees(x)


def fmt(x: float | None, spec: str = "+.3f") -> str:
    """A number for the readouts, or an em dash for a missing value."""
    if x is None or not math.isfinite(x):
        return "—"
    return format(x, spec)


def rgb_hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def pressed(value) -> bool:
    """The rule of a button press or a checkbox: a boolean."""
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {excerpt(value)}")
    return value


def one_of(label: str, options: tuple[str, ...]):
    """The rule of a dropdown: one of its options."""

    def rule(value) -> str:
        if value not in options:
            raise ValueError(f"{label}: {excerpt(value)} is not one of {list(options)}")
        return value

    return rule
