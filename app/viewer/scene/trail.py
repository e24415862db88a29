"""Line segments of the scene (circles, polylines) and the trails of the end-effector and the
docking port."""

from __future__ import annotations

import math

import numpy as np
import viser

from app.viewer.scene.updates import set_points

TRAIL_POINTS = 600
"""Points kept in each trail."""
TRAIL_SPACING = 0.004
"""A new trail point is added once the tracked point moved this far [m]."""
TRAIL_RATE = 8.0
"""Trail redraws per second at most [Hz]."""


def circle_segments(radius: float, centre=(0.0, 0.0), z: float = 0.0, n: int = 48) -> np.ndarray:
    """A circle as line segments, shape (n, 2, 3) [m]."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    pts = np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full_like(a, z)], -1)
    return np.stack([pts[:-1], pts[1:]], axis=1)


def polyline_segments(points: np.ndarray, z: float) -> np.ndarray:
    """Consecutive 2-D points (K, 2) as K-1 segments (K-1, 2, 3); one degenerate segment if K < 2."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        pts = np.zeros((2, 2)) if len(pts) == 0 else np.repeat(pts, 2, axis=0)
    p3 = np.concatenate([pts, np.full((len(pts), 1), z)], axis=1)
    return np.stack([p3[:-1], p3[1:]], axis=1)


class Trail:
    """A bounded trail of a moving point, thinned to one point per TRAIL_SPACING and sent to the
    browsers at most TRAIL_RATE times a second (its segments are the scene's largest message).

    Each point keeps the simulated time it was passed at, so a replay seeking back in time
    drops the points after the instant shown (sent at once) instead of keeping the future.
    The points live in one array (the oldest dropped once :data:`TRAIL_POINTS` are kept), so a
    send builds its segments from it directly (a deque of points cost more to gather than the
    rest of a redraw)."""

    def __init__(self, handle: viser.LineSegmentsHandle, z: float):
        self.handle = handle
        self.z = z
        self._xy = np.empty((TRAIL_POINTS, 2))
        self._t = np.empty(TRAIL_POINTS)
        self._n = 0
        self._sent_at = -math.inf
        self._dirty = False

    @property
    def points(self) -> np.ndarray:
        """The points kept, oldest first, (K, 2) [m] (a view: read only)."""
        return self._xy[: self._n]

    @property
    def times(self) -> np.ndarray:
        """Simulated time of each point, (K,) [s] (a view: read only)."""
        return self._t[: self._n]

    @property
    def sent(self) -> bool:
        """Every point added has reached the browsers."""
        return not self._dirty

    def clear(self) -> None:
        self._n = 0
        set_points(self.handle, polyline_segments(np.zeros((0, 2)), self.z))
        self._dirty = False

    def add(self, point: np.ndarray, t: float, now: float) -> None:
        """The tracked point at simulated time ``t`` [s], drawn at clock ``now`` [s]."""
        n = self._n
        if n and t < self._t[n - 1]:  # a seek back: forget the points after t
            self._n = n = int(np.searchsorted(self._t[:n], t, side="right"))
            self._dirty, self._sent_at = True, -math.inf
        if not n or math.hypot(point[0] - self._xy[n - 1, 0], point[1] - self._xy[n - 1, 1]) >= TRAIL_SPACING:
            if n == TRAIL_POINTS:  # full: drop the oldest
                self._xy[:-1], self._t[:-1] = self._xy[1:], self._t[1:]
                n -= 1
            self._xy[n], self._t[n] = point[:2], t
            self._n = n + 1
            self._dirty = True
        if self._dirty and now - self._sent_at >= 1.0 / TRAIL_RATE:
            set_points(self.handle, polyline_segments(self.points, self.z))
            self._sent_at, self._dirty = now, False
