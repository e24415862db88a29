"""The panel's "Learn" tab: the lessons (:mod:`app.viewer.panel.lessons`) and, folded, the
plain-language background (``learn.md``, its numbers from :mod:`sim.params`)."""

from __future__ import annotations

import math
import string
from collections.abc import Callable
from pathlib import Path

import viser

from app.lessons.measures import SIGN_SURVEY, survey_sentence
from app.lessons.runner import LessonRunner
from app.viewer.panel.common import pressed
from app.viewer.panel.lessons import LessonPanel
from sim import params as P

LEARN_TEXT = Path(__file__).with_name("learn.md")
"""The tab's plain-language explanation (Markdown; ``${name}`` fields are filled by :func:`learn_markdown`)."""


def learn_markdown() -> str:
    """The Learn tab's text, its numbers taken from :mod:`sim.params` and the measured survey of the
    shipped policy's captures (:data:`app.lessons.measures.SIGN_SURVEY`)."""
    return string.Template(LEARN_TEXT.read_text(encoding="utf-8")).substitute(
        episode_s=f"{P.MAX_EPISODE_STEPS * P.CONTROL_DT:g}",
        capture_cm=f"{100 * P.DOCKING_RADIUS:g}",
        guidance_hz=f"{1 / P.CONTROL_DT:g}",
        observations=len(P.OBSERVATION_NAMES),
        capture_reward=f"{P.CAPTURE_REWARD:g}",
        midway_reward=f"{P.MIDWAY_REWARD:g}",
        midway_cm=f"{100 * P.MIDWAY_RADIUS:g}",
        arm_penalty=f"{P.ARM_LIMIT_PENALTY:g}",
        joint_limit_deg=f"{math.degrees(P.JOINT_LIMIT):.0f}",
        off_table_penalty=f"{P.OFF_TABLE_PENALTY:g}",
        training_spin_deg_s=f"{math.degrees(P.TARGET_SPIN_TRAINING_RANGE):.0f}",
        survey=survey_sentence(),
        inertia_ratio="{:.0f} to {:.0f}".format(*SIGN_SURVEY["inertia_ratio"]),
        target_inertia=f"{P.TARGET_INERTIA:.3f}",
    )


class LearnPanel:
    """The Learn tab, built where it is called (inside the tab), for the lesson ``runner``."""

    def __init__(self, gui: viser.GuiApi, runner: LessonRunner):
        self.lessons = LessonPanel(gui, runner)
        with gui.add_folder("Background", expand_by_default=False):
            gui.add_markdown(learn_markdown())

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        return self.lessons.inputs(pressed)

    def per_tab_inputs(self) -> list[tuple]:
        return self.lessons.per_tab_inputs(pressed)

    def refresh(self) -> dict | None:
        """The lessons' state when it changed (:meth:`LessonPanel.refresh`), else None."""
        return self.lessons.refresh()
