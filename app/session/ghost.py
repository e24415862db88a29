"""The ghost run ("Replay beside"): another guidance flown from a finished episode's start in a
second twin world, in step with the live world, so two approaches can be watched at once.

:class:`GhostRun` owns its own :class:`sim.twin.TwinWorld`; the live session starts a guidance
step on it whenever it starts one on the live world and advances it by the same physics
slices, so the ghost's time is the live time. Nothing flows back: the ghost never touches the
live world, and perturbations of the live world do not reach the ghost. Guidance
(:data:`GHOST_GUIDANCE`): a policy of the registry (with its detumble phase after a capture,
as in :func:`policies.evaluation.evaluate.detumble`), or ``recorded``: the episode's own commands
(:class:`app.session.runs.RecordedRun`), then zeros once they run out (or where the live episode was
perturbed into a capture the ghost has not made: its detumble commands need a captured ghost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.session.limits import excerpt
from app.session.runs import ACT, POST_CAPTURE, RecordedRun, guidance_step
from policies.registry import load_policy
from sim import params as P
from sim.realism import Realism
from sim.twin import TwinConfig, TwinWorld
from sim.twin.measures import detumble_verdict, fuel_spent

RECORDED = "recorded"
GHOST_GUIDANCE = ("d4pg", "classical", "zero", RECORDED)
"""What a ghost can fly: the learned policy, the classical guidance, no guidance, or the episode's recorded commands."""


def check_guidance(name) -> str:
    """``name`` if a ghost can fly it, else ValueError naming it and the choices."""
    if not isinstance(name, str) or name not in GHOST_GUIDANCE:
        raise ValueError(f"unknown ghost guidance {excerpt(name)}; expected one of {list(GHOST_GUIDANCE)}")
    return name


@dataclass(frozen=True)
class GhostFrame:
    """The ghost's bodies at one instant, for drawing: ``q`` (6,) chaser coordinates [m, rad],
    ``target_pose`` (3,) [m, rad], ``captured``, ``time`` [s]."""

    time: float
    q: np.ndarray
    target_pose: np.ndarray
    captured: bool


class GhostRun:
    """``guidance`` (:data:`GHOST_GUIDANCE`) flown from ``run``'s start in a fresh twin with the
    live world's physics ``config`` and evaluation condition ``realism`` (the lab's imperfections
    then act on both runs alike); ``episode_id`` names the episode it replays beside, which was
    perturbed ``perturbations`` times live (pushes, drags, moves: the ghost repeats none of them).
    ValueError (nothing started) for an unknown guidance or a policy that cannot be loaded."""

    def __init__(
        self,
        run: RecordedRun,
        guidance: str,
        episode_id: int,
        config: TwinConfig,
        realism: Realism | str = "ideal",
        perturbations: int = 0,
    ):
        self.guidance = check_guidance(guidance)
        self.episode_id = episode_id
        self.perturbations = perturbations
        self._policy = None if guidance == RECORDED else load_policy(guidance)
        self._commands = run.steps if guidance == RECORDED else []
        self.world = TwinWorld(config=config, realism=realism)
        run.start.apply(self.world)
        self._steps = 0
        self._detumble_steps = 0
        self._detumble_fuel_from: float | None = None
        self.rest_time: float | None = None
        """Time from capture to rest [s] once a detumble ended (NaN: not at rest in time), else None."""

    @property
    def detumbling(self) -> bool:
        return self._detumble_fuel_from is not None and self.rest_time is None

    def begin_step(self) -> None:
        """Start the ghost's next 0.2 s guidance step (the live world starts one now)."""
        world = self.world
        if self._policy is None:  # the recorded commands; a detumble command needs the ghost captured too
            step = self._commands[self._steps] if self._steps < len(self._commands) else None
            if step is None or (step.kind == POST_CAPTURE and not world.captured):
                step = guidance_step(ACT, np.zeros(len(P.ACTION_BOUNDS)))
        elif world.captured and self._policy.post_capture is not None and self._detumble_goes_on():
            step = guidance_step(POST_CAPTURE, self._policy.post_capture(world.observation()[None])[0])
            self._detumble_steps += 1
        elif world.episode_over:
            step = guidance_step(ACT, np.zeros(len(P.ACTION_BOUNDS)))
        else:
            step = guidance_step(ACT, self._policy(world.observation()[None])[0])
        step.apply(world)
        self._steps += 1

    def _detumble_goes_on(self) -> bool:
        if self.rest_time is not None:
            return False
        if self._detumble_fuel_from is None:
            self._detumble_fuel_from = fuel_spent(self.world)
        verdict = detumble_verdict(self.world, self._detumble_steps)
        if verdict is not None:
            self.rest_time = verdict
        return verdict is None

    def advance(self, duration: float) -> None:
        """Advance the ghost's physics by ``duration`` [s] (the live world's slice)."""
        self.world.advance(duration)

    def fly(self, steps: int | None = None) -> TwinWorld:
        """Fly headless, a whole guidance step at a time as the live loop slices it: ``steps``
        steps, or (None) until the episode is over. Returns the ghost's world."""
        config = self.world.config
        step_duration = config.substeps_per_step * config.substep
        done = 0
        while (not self.world.episode_over) if steps is None else done < steps:
            self.begin_step()
            self.advance(step_duration)
            done += 1
        return self.world

    def frame(self) -> GhostFrame:
        q, _, target_pose, _ = self.world.generalised_state()
        return GhostFrame(self.world.time, q, target_pose, self.world.captured)

    def summary(self) -> dict:
        """The ghost's readout (:class:`app.session.telemetry.GhostState`)."""
        world = self.world
        rest = self.rest_time
        return {
            "episode_id": self.episode_id,
            "guidance": self.guidance,
            "perturbations": self.perturbations,
            "time": world.time,
            "status": world.status,
            "detumbling": self.detumbling,
            "rest_time": None if rest is None or math.isnan(rest) else rest,
            "fuel": fuel_spent(world),
            "docking_distance": world.telemetry()["docking_distance"],
        }
