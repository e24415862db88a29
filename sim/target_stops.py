"""Training perturbation of the analytic model: the target stopped and turned mid-episode.

The paper's second perturbation experiment (Sec. V; :data:`sim.params.PERTURBATION_TIME`,
:data:`sim.params.TARGET_TURN`) stops the target's spin 8 s into an IC 2 run and turns its
attitude by 60 deg, so the docking port the chaser was closing on is suddenly elsewhere and no
longer comes round. For training, :class:`TargetStops` draws such an event per episode: with
probability ``share`` an episode's target is stopped at a guidance step drawn uniformly within
:data:`STOP_WINDOW` and turned by an angle drawn uniformly in +/- ``TARGET_TURN`` (the
experiment's +60 deg is at the edge of that range). An event falls only on a chaser still outside
the mid-way disc (Eq. 5's mid-way bonus not yet taken): later, the turned target could be placed
onto an arm already at the port, a collision no guidance could avoid (the twin refuses such a
pose, :meth:`sim.twin.TwinWorld.set_pose`); such an episode goes on unperturbed.

Stopping sets the target's whole velocity to zero (spin and, where it is a free body, its
translation), as the twin's :meth:`~sim.twin.TwinWorld.stop_target` does. The draws use their own
generator (:func:`stops_generator`), so with ``share`` 0 nothing is drawn and the environment is
the one without it bit for bit (``docs/training.md``, "Stopped targets").
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P

STOP_WINDOW = (2.0, 20.0)
"""When a drawn stop may fall [s after the reset]; the experiment's 8 s is inside it."""


def check_share(share) -> float:
    """``share`` as a float, or ValueError naming it unless it is a number in [0, 1]."""
    if isinstance(share, bool) or not isinstance(share, int | float | np.integer | np.floating):
        raise ValueError(f"target_stop_share must be a number in [0, 1], got {share!r}")
    if not (math.isfinite(share) and 0.0 <= share <= 1.0):
        raise ValueError(f"target_stop_share must be in [0, 1], got {share!r}")
    return float(share)


def stops_generator(seed: int | None) -> np.random.Generator:
    """The generator of the stops' draws for a simulator seeded with ``seed``: its own stream,
    apart from the starts', the realism condition's and the randomisation's."""
    return np.random.default_rng(None if seed is None else [seed, 3])


class TargetStops:
    """The drawn stop of each of N environments' episodes (module docstring).

    ``at_step`` (N,): the guidance step count at which the target is stopped (before that step
    is flown), -1 for none; ``turn`` (N,) [rad]: its attitude change then."""

    def __init__(self, num_envs: int, share: float = 0.0, seed: int | None = None):
        self.share = check_share(share)
        self.rng = stops_generator(seed)
        self.at_step = np.full(num_envs, -1, dtype=np.int64)
        self.turn = np.zeros(num_envs)
        self.applied = np.zeros(num_envs, dtype=bool)
        """Whether each env's current episode has had its stop."""

    @property
    def active(self) -> bool:
        return self.share > 0.0

    def reseed(self, seed: int | None) -> None:
        self.rng = stops_generator(seed)

    def draw(self, mask: np.ndarray) -> None:
        """New episodes in the envs of ``mask`` (N,) bool: each draws whether, when and how far its target turns."""
        self.applied[mask] = False
        if not self.active:
            return
        k = int(mask.sum())
        first, last = (round(t / P.CONTROL_DT) for t in STOP_WINDOW)
        stops = self.rng.random(k) < self.share
        self.at_step[mask] = np.where(stops, self.rng.integers(first, last + 1, size=k), -1)
        self.turn[mask] = self.rng.uniform(-P.TARGET_TURN, P.TARGET_TURN, size=k)

    def apply(
        self, steps: np.ndarray, midway_armed: np.ndarray, target_pose: np.ndarray, target_vel: np.ndarray
    ) -> np.ndarray:
        """Stop and turn, in place, the targets (poses and velocities (N, 3)) whose stop falls at
        the step count ``steps`` (N,) with the chaser still outside the mid-way disc
        (``midway_armed`` (N,) bool); returns which envs were (N,) bool."""
        due = (self.at_step == steps) & ~self.applied
        hit = due & midway_armed
        self.applied |= due
        if hit.any():
            target_vel[hit] = 0.0
            target_pose[hit, 2] += self.turn[hit]
        return hit
