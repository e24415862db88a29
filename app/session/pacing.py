"""Real-time pacing of the live loop: how many whole physics sub-steps the wall time owes, and
how close the loop keeps to the requested speed.

The loop asks :meth:`PacingClock.owed` once per iteration with the wall time since the last
one; the clock adds ``speed * wall_dt`` simulated seconds to its debt and pays it in whole
sub-steps (the fraction carries over, so no time is lost or invented). :meth:`measure` keeps the
real-time factor: simulated over requested time, over about the last second of running.
"""

from __future__ import annotations

from collections import deque

from app.session.limits import SPEED_RANGE
from sim.validation import finite_scalar

MAX_FRAME_WALL = 0.1
"""Longest wall interval one loop iteration catches up on [s]; longer stalls slow the sim down."""
REALTIME_WINDOW = 60
"""Loop iterations over which the achieved speed is measured (about one second)."""


def checked_speed(speed) -> float:
    """``speed`` as a float within :data:`app.session.limits.SPEED_RANGE`, else ValueError naming it."""
    x = finite_scalar("speed", speed)
    if not SPEED_RANGE[0] <= x <= SPEED_RANGE[1]:
        raise ValueError(f"speed {x} is outside {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")
    return x


class PacingClock:
    """Speed (simulated seconds per wall second), the sub-step debt and the real-time factor.

    ``substep``: the physics sub-step [s]."""

    def __init__(self, substep: float, speed: float = 1.0):
        self.substep = substep
        self.speed = checked_speed(speed)
        self.realtime_factor = 1.0
        self._debt = 0.0
        """Fraction of a sub-step owed to real time."""
        self._window: deque[tuple[float, float]] = deque(maxlen=REALTIME_WINDOW)

    def set_speed(self, speed) -> float:
        """Validate and set the speed; returns it."""
        self.speed = checked_speed(speed)
        return self.speed

    def owed(self, wall_dt: float) -> int:
        """The whole sub-steps that ``wall_dt`` wall seconds (at most :data:`MAX_FRAME_WALL`) at this
        speed owe, with the carry. :meth:`measure` takes the uncapped time, so a loop that falls
        behind shows it in the real-time factor."""
        self._debt += min(wall_dt, MAX_FRAME_WALL) * self.speed / self.substep
        n = int(self._debt)
        self._debt -= n
        return n

    def measure(self, wall_dt: float, simulated: float) -> None:
        """Record that ``wall_dt`` wall seconds advanced ``simulated`` simulated seconds."""
        self._window.append((wall_dt * self.speed, simulated))
        requested = sum(w for w, _ in self._window)
        if requested > 0:
            self.realtime_factor = sum(s for _, s in self._window) / requested

    def restart(self) -> None:
        """A new episode: no debt carried over, the factor measured afresh."""
        self._debt = 0.0
        self._window.clear()
