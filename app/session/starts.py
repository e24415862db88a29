"""Where episodes start: the named starts (:data:`app.session.limits.INITIAL_CONDITIONS`), explicit
initial conditions, seeded Table 3 draws and a target spin override, checked, then applied to
the twin, which makes a new :class:`app.session.episodes.Episode`.

:class:`Starts` keeps the chosen named start (used by resets without one and by auto-restarts),
the episode counter and the random source of fresh seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from app.session.episodes import Episode
from app.session.limits import (
    EASY_START,
    EASY_START_FIELDS,
    INITIAL_CONDITIONS,
    MAX_SEED,
    TARGET_SPIN_LIMIT,
    excerpt,
)
from app.session.runs import RunStart
from sim.initial_conditions import InitialConditions
from sim.twin import TwinWorld
from sim.validation import finite_scalar


def checked_spin(rad_s) -> float:
    """A target spin [rad/s] within +/-:data:`app.session.limits.TARGET_SPIN_LIMIT`, else ValueError naming it."""
    rate = finite_scalar("target spin", rad_s)
    if abs(rate) > TARGET_SPIN_LIMIT:
        raise ValueError(
            f"target spin {math.degrees(rate):.2f} deg/s is beyond +/-{math.degrees(TARGET_SPIN_LIMIT):.0f} deg/s"
        )
    return rate


def checked_start_name(name) -> str:
    """``name`` if it is one of :data:`app.session.limits.INITIAL_CONDITIONS`, else ValueError naming it."""
    if name not in INITIAL_CONDITIONS:
        raise ValueError(f"unknown initial condition {excerpt(name)}; expected one of {INITIAL_CONDITIONS}")
    return name


def _checked_seed(seed) -> int | None:
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED
    ):
        raise ValueError(f"seed must be an integer from 0 to {MAX_SEED}, got {excerpt(seed)}")
    return None if seed is None else int(seed)


class Starts:
    """The chosen named start, the episode counter and the source of fresh seeds."""

    def __init__(self, rng: np.random.Generator | None = None):
        self.choice = "ic1"
        """The named start of resets without one and of auto-restarts."""
        self.started = 0
        self._rng = rng or np.random.default_rng()

    def resolve(self, initial_condition, seed) -> tuple[str, InitialConditions | None, int | None]:
        """(label, explicit start or None for a Table 3 draw, seed) for a reset request.

        ``initial_condition``: None (the current choice), a name of
        :data:`app.session.limits.INITIAL_CONDITIONS`, :class:`InitialConditions` (one start) or a
        mapping of its named fields [m, rad, rad/s]; ``seed`` seeds a ``"random"`` draw (None: a
        fresh seed)."""
        seed = _checked_seed(seed)
        if initial_condition is None:
            initial_condition = self.choice
        if isinstance(initial_condition, InitialConditions):
            return "custom", initial_condition, None
        if isinstance(initial_condition, Mapping):
            return "custom", InitialConditions.from_fields(**initial_condition), None
        if initial_condition not in INITIAL_CONDITIONS:
            raise ValueError(
                f"unknown initial condition {excerpt(initial_condition)}; expected one of {INITIAL_CONDITIONS}, "
                "InitialConditions or a mapping of its fields"
            )
        if initial_condition == "random":
            return "random", None, int(self._rng.integers(2**31)) if seed is None else seed
        if initial_condition == EASY_START:
            return EASY_START, InitialConditions.from_fields(**EASY_START_FIELDS), None
        return initial_condition, InitialConditions.table4(initial_condition), None

    def begin(self, world: TwinWorld, initial_condition, seed, target_spin: float | None, policy: str) -> Episode:
        """Reset ``world`` to the requested start (ValueError, world unchanged, for a bad or
        infeasible one) and return the new episode, flown by ``policy``."""
        label, ic, seed = self.resolve(initial_condition, seed)
        start = RunStart(label, ic, seed, target_spin)
        start.apply(world)
        if label != "custom":
            self.choice = label
        self.started += 1
        fields = ic.as_fields() if ic is not None else None
        if fields is not None and target_spin is not None:
            fields["qd_t"] = target_spin
        return Episode(self.started, label, seed, policy, fields, start)
