"""Predict-then-check lessons: what each one sets up, asks, runs, measures and explains.

A :class:`Lesson` is a short sequence (:data:`STEPS`): set the world up (a start, a target spin,
a policy; paused), ask a prediction as a multiple-choice question, run one or more episodes
(:class:`Run`), reveal what was measured in those runs, explain. The reveal and the explanation
(:mod:`app.lessons.reveals`) are built from the runs' own records
(:func:`app.lessons.measures.measure`): the numbers a class
sees are the ones its runs produced, the way the chaser's angular momentum came out is read from
them, and the choice the runs bore out is judged from them (``Lesson.judge``), never written
down in advance. A claim that is not about the run is a property of the model, with its
equation. Every constant in the text comes from :mod:`sim.params`; degrees only in the text.

The state machine that steps through a lesson is :class:`app.lessons.runner.LessonRunner`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from app.lessons import reveals as R
from app.lessons.measures import Figure
from sim import params as P

STEPS = ("set_up", "predict", "run", "reveal", "explain")
"""The steps of every lesson, in order."""
STEP_TITLES = {
    "set_up": "Set-up",
    "predict": "Predict",
    "run": "Run",
    "reveal": "Reveal",
    "explain": "Explain",
}
LETTERS = "ABCD"
"""How a choice is named to a person (at most four choices)."""
COAST_S = 3.0
"""Simulated time a captured pair is watched before a lesson's run counts as done [s] (the
measured spin is the mean over it); a detumble after the capture is watched to its end first."""


@dataclass(frozen=True)
class Run:
    """One episode of a lesson: ``policy`` (a catalogue name) from ``start`` (a name of
    :data:`app.session.limits.INITIAL_CONDITIONS`), the target at ``target_spin`` [rad/s] (None: the
    start's own), the chaser pushed by :data:`sim.params.PUSH_DELTA_V` once the episode reaches
    ``push_at`` [s] (None: no push)."""

    policy: str
    start: str
    target_spin: float | None = None
    push_at: float | None = None


@dataclass(frozen=True)
class Lesson:
    """One lesson (see the module docstring). ``judge(measures)`` gives the index of the choice
    the runs bore out, ``reveal(measures)`` and ``explain(measures)`` the Markdown of those steps,
    all from one :func:`app.lessons.measures.measure` dict per run; ``speed`` is the simulation
    speed it runs at [sim s per wall s]."""

    key: str
    title: str
    set_up: str
    question: str
    choices: tuple[str, ...]
    runs: tuple[Run, ...]
    judge: Callable[[list[dict]], int]
    reveal: Callable[[list[dict]], str]
    explain: Callable[[list[dict]], str]
    speed: float = 1.0
    figures: tuple[Figure, ...] = ()
    """The figures ``judge`` decides by (the spread over worlds shows them); none when the outcome alone decides."""

    def __post_init__(self):
        if not 2 <= len(self.choices) <= len(LETTERS):
            raise ValueError(f"lesson {self.key}: {len(self.choices)} choices; 2 to {len(LETTERS)} allowed")


COMPARE_RUNS = (Run("d4pg", "ic3"), Run("classical", "ic3"))
"""The learned-versus-classical lesson's runs: the same start, each guidance in turn."""

LESSONS: tuple[Lesson, ...] = (
    Lesson(
        key="momentum",
        title="Angular momentum at capture",
        set_up=(
            f"The trained policy (`d4pg`) flies from **Table 4 IC 2**. The target spins at "
            f"**{math.degrees(R.IC2_SPIN):.0f}\u00a0°/s**. The world is paused."
        ),
        question=(
            "When the pin locks, chaser and target become one rigid body. How fast will that body spin "
            "just after the capture?"
        ),
        choices=(
            f"As fast as the target did ({math.degrees(R.IC2_SPIN):.0f} °/s)",
            f"Half the target's spin ({math.degrees(R.IC2_SPIN) / 2:g} °/s)",
            "At h / I from just before the capture",
            "Exactly zero",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=R.momentum_judge,
        reveal=R.momentum_reveal,
        explain=R.momentum_explain,
        figures=R.MOMENTUM_FIGURES,
    ),
    Lesson(
        key="pre_rotation",
        title="Why the chaser turns before it reaches out",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**; the target spins at **{math.degrees(R.IC2_SPIN):.0f}\u00a0°/s**. Watch "
            "the chaser's base (blue) as the arm gets close. Paused."
        ),
        question="In the last seconds before the arm reaches the port, what does the chaser's base do?",
        choices=(
            "It holds still; only the arm moves",
            "It turns the same way as the target",
            "It turns against the target's spin",
            "It turns much faster than the target",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=R.pre_rotation_judge,
        reveal=R.pre_rotation_reveal,
        explain=R.pre_rotation_explain,
        figures=R.PRE_ROTATION_FIGURES,
    ),
    Lesson(
        key="push",
        title="Recovering from a push",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**. At t = {P.PERTURBATION_TIME:g}\u00a0s the chaser is pushed: its base "
            f"gets a velocity change of **{R.PUSH_CM_S:g}\u00a0cm/s** (the paper's first perturbation experiment). "
            "Paused."
        ),
        question=f"What happens after the push at t = {P.PERTURBATION_TIME:g} s?",
        choices=(
            "It cannot recover: it collides or leaves the table",
            "It recovers and still captures the target",
            "It drifts about until time runs out",
        ),
        runs=(Run("d4pg", "ic2", push_at=P.PERTURBATION_TIME),),
        judge=R.push_judge,
        reveal=R.push_reveal,
        explain=R.push_explain,
    ),
    Lesson(
        key="beyond_training",
        title="Beyond the training range",
        set_up=(
            f"The policy was trained with target spins up to **±{R.TRAINING_DEG:.0f}\u00a0°/s**. Now the target of "
            f"**Table 4 IC 2** spins at **{math.degrees(R.BEYOND_TRAINING_SPIN):.0f}\u00a0°/s**; `d4pg` flies. Paused."
        ),
        question=f"The target spins at {math.degrees(R.BEYOND_TRAINING_SPIN):.0f} °/s. What happens?",
        choices=(
            "It captures, and the joined pair barely spins",
            "It fails: a collision, off the table or time out",
            "It captures, but the joined pair keeps spinning",
        ),
        runs=(Run("d4pg", "ic2", target_spin=R.BEYOND_TRAINING_SPIN),),
        judge=R.beyond_judge,
        reveal=R.beyond_reveal,
        explain=R.beyond_explain,
        figures=R.BEYOND_FIGURES,
    ),
    Lesson(
        key="guidance_control",
        title="Guidance versus control",
        set_up=(
            f"`d4pg` from **Table 4 IC 2**. The network sees {len(P.OBSERVATION_NAMES)} numbers "
            f"{R.GUIDANCE_HZ:g} times a second. Paused."
        ),
        question=f"What does the neural network send out, {R.GUIDANCE_HZ:g} times a second?",
        choices=(
            "Thruster forces and joint torques",
            "Desired accelerations of the base and joints",
            "Where the arm's tip should go next",
            "Nothing: it only watches",
        ),
        runs=(Run("d4pg", "ic2"),),
        judge=R.guidance_judge,
        reveal=R.guidance_reveal,
        explain=R.guidance_explain,
        figures=R.GUIDANCE_FIGURES,
    ),
    Lesson(
        key="learned_classical",
        title="Learned versus classical guidance",
        set_up=(
            "Two runs from the same start, **Table 4 IC 3**: first the trained policy (`d4pg`), then the "
            "hand-written `classical` baseline, as the playground flies it (after a capture it fires its "
            "thrusters to stop the joined pair). Paused."
        ),
        question="At the instant of capture, before any thruster acts on the joined pair, which run leaves it spinning more slowly?",
        choices=("The learned policy", "The classical baseline", "About the same"),
        runs=COMPARE_RUNS,
        judge=R.compare_judge,
        reveal=R.compare_reveal,
        explain=R.compare_explain,
        speed=2.0,
        figures=tuple(R.capture_spin_figure(i, run.policy) for i, run in enumerate(COMPARE_RUNS)),
    ),
)
"""The lessons, in the order the Learn tab lists them."""
