"""Recorded runs: an episode's start plus the command of each 0.2 s guidance step, enough to fly
it again exactly in a fresh :class:`sim.twin.TwinWorld`.

A :class:`RunStart` is how the live session starts every episode (so a replay starts the same
way, bit for bit): explicit initial conditions or a seeded Table 3 draw, then an optional
target spin override. A :class:`GuidanceStep` is what one guidance step handed the twin: the
six desired accelerations of ``act`` [m/s^2, rad/s^2] (whoever chose them: a policy, a person,
or zeros once guidance stopped) or the base effort of ``act_post_capture`` [N, N m] in a
detumble phase. The values are the ones handed to the twin, before its clipping, which the
replay repeats. Whatever produced the commands, the same commands from the same start give the
same physics (the twin is deterministic with realism off): :meth:`app.session.ghost.GhostRun.fly` with
the ``recorded`` guidance flies a run again. Perturbations of the live world (pushes, drags,
moves) and changes of the lab condition during the episode are not part of a run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.session.telemetry import InitialFields
from sim import params as P
from sim.initial_conditions import InitialConditions
from sim.twin import TwinWorld

ACT = "act"
"""A guidance step of six desired accelerations (:meth:`sim.twin.TwinWorld.act`)."""
POST_CAPTURE = "post_capture"
"""A post-capture step of a base effort [F_x, F_y, tau_c] (:meth:`sim.twin.TwinWorld.act_post_capture`)."""
STEP_SIZES = {ACT: len(P.ACTION_BOUNDS), POST_CAPTURE: 3}


@dataclass(frozen=True)
class RunStart:
    """Where an episode starts: ``label`` (``random``, ``ic1``..``ic3`` or ``custom``), the explicit
    start ``initial_conditions`` (one start) or None for a Table 3 draw seeded by ``seed``, and
    the target spin ``target_spin`` [rad/s] set after the reset (None: the start's own)."""

    label: str
    initial_conditions: InitialConditions | None
    seed: int | None
    target_spin: float | None = None

    def apply(self, world: TwinWorld) -> np.ndarray:
        """Reset ``world`` to this start (ValueError, world unchanged, for an infeasible one);
        returns the observation (16,)."""
        world.reset(initial_conditions=self.initial_conditions, seed=self.seed)
        if self.target_spin is not None:
            world.set_target_spin(self.target_spin)
        return world.observation()

    @property
    def fields(self) -> InitialFields | None:
        """The explicit start as named fields [m, rad, rad/s], or None for a seeded draw."""
        return None if self.initial_conditions is None else self.initial_conditions.as_fields()

    def as_dict(self) -> dict:
        return {"label": self.label, "fields": self.fields, "seed": self.seed, "target_spin": self.target_spin}


@dataclass(frozen=True)
class GuidanceStep:
    """One guidance step's command: ``kind`` (:data:`ACT` or :data:`POST_CAPTURE`) and its values."""

    kind: str
    values: tuple[float, ...]

    def __post_init__(self):
        if STEP_SIZES.get(self.kind) != len(self.values):
            raise ValueError(f"a {self.kind!r} step needs {STEP_SIZES.get(self.kind)} values, got {len(self.values)}")

    def apply(self, world: TwinWorld) -> np.ndarray:
        """Start this guidance step on ``world``; returns the effort held (6,) [N, N m]."""
        if self.kind == ACT:
            return world.act(self.values)
        return world.act_post_capture(self.values)


def guidance_step(kind: str, values) -> GuidanceStep:
    """A :class:`GuidanceStep` from an array of values."""
    return GuidanceStep(kind, tuple(float(v) for v in np.asarray(values, dtype=float).ravel()))


@dataclass
class RecordedRun:
    """An episode as a start and its guidance steps, oldest first (see the module docstring)."""

    start: RunStart
    steps: list[GuidanceStep] = field(default_factory=list)

    def copy(self) -> RecordedRun:
        return RecordedRun(self.start, list(self.steps))

    def as_dict(self) -> dict:
        """Plain data (JSON-ready): ``{"start": {...}, "steps": [{"kind", "values"}, ...]}``."""
        return {
            "start": self.start.as_dict(),
            "steps": [{"kind": s.kind, "values": list(s.values)} for s in self.steps],
        }
