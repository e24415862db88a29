"""The "You fly" folder of the Control tab (its end-effector handle in the scene: :mod:`app.viewer.scene.manual`).

The folder tells the keys (:data:`app.session.manual.KEYS`, read by the landing page), holds the pilot's
name, the base pad (:data:`app.session.manual.PAD_BUTTONS`, for touch screens), "Let go of the handle",
the live score term by term and the leaderboard (:mod:`app.session.score`). Every value a tab sends
passes the viewer guard with the rules of :mod:`app.session.manual`.
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from app.session.manual import BRAKE, MANUAL, MANUAL_SPEED, PAD_BUTTONS, PAD_PULSE_STEPS, check_pilot, keys_markdown
from app.session.score import score_markdown
from app.viewer.notices import for_person
from sim import params as P


def help_markdown() -> str:
    """What the folder says about flying by hand, from the constants."""
    return (
        f"Choose the policy **`{MANUAL}`** to fly yourself (the speed drops to {MANUAL_SPEED:g}×; "
        f"**Pause** and **Speed** work as ever). Your commands are the policy's own: six desired "
        f"accelerations, held for each {P.CONTROL_DT:g} s guidance step, through the same controller.\n\n"
        "**Keys** (on the page; click the scene first). Hold a key to command its axis, let go for zero:\n\n"
        f"{keys_markdown()}\n\n"
        "**Handle**: drag the yellow sphere (mouse or finger) to where the end-effector should go; the arm "
        "follows it and keeps its heading, the base stays put unless you move it.\n\n"
        f"**Pad**: each press pushes the base for {PAD_PULSE_STEPS * P.CONTROL_DT:g} s; **{BRAKE}** stops it."
    )


class ManualPanel:
    """The "You fly" folder on ``gui`` for ``session`` (a :class:`app.session.live.LiveSession`)."""

    def __init__(self, gui: viser.GuiApi, session):
        self.session = session
        self._board_version = -1
        with gui.add_folder("You fly"):
            gui.add_markdown(help_markdown())
            self.pilot = gui.add_text("Your name", session.manual.pilot, hint="Shown on the leaderboard")
            self.pad = gui.add_button_group("Base pad", (*PAD_BUTTONS, BRAKE), hint="Push the base (manual only)")
            self.let_go = gui.add_button("Let go of the handle", hint="The arm stops following the handle")
            self.score = gui.add_markdown(score_markdown(None, 0.0))
            self.board = gui.add_markdown(session.leaderboard.markdown())
        self._wire()

    def _wire(self) -> None:
        manual = self.session.manual

        @self.pilot.on_update
        def _(event):
            for_person(event, lambda: manual.set_pilot(self.pilot.value), "Not applied")

        @self.pad.on_click
        def _(event):
            for_person(event, lambda: manual.press_pad(self.pad.value), "Not applied")

        @self.let_go.on_click
        def _(event):
            for_person(event, lambda: manual.set_goal(None), "Not applied")

    def inputs(self, pressed: Callable, one_of: Callable) -> list[tuple]:
        """The folder's controls with their rules (for the viewer guard): ``pressed`` is a button's
        rule, ``one_of(label, options)`` makes a choice's."""
        return [
            (self.pilot, check_pilot),
            (self.pad, one_of("Base pad", (*PAD_BUTTONS, BRAKE))),
            (self.let_go, pressed),
        ]

    def refresh(self, snap: dict) -> None:
        """The score of the episode so far and, when it changed, the leaderboard."""
        self.score.content = score_markdown(snap["return_terms"], snap["episode_return"])
        board = self.session.leaderboard
        if board.version != self._board_version:
            self._board_version = board.version
            self.board.content = board.markdown()
