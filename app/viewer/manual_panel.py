"""The "You fly" part of the viewer: its panel folder and the end-effector handle in the scene.

The folder tells the keys (:data:`app.session.manual.KEYS`, read by the landing page), holds the pilot's
name, the base pad (:data:`app.session.manual.PAD_BUTTONS`, for touch screens), "Let go of the handle",
the live score term by term and the leaderboard (:mod:`app.session.score`). The handle is a sphere at
the end-effector while ``manual`` flies; a drag (mouse or touch) puts it where the end-effector
should go. Every value a tab sends passes the viewer guard with the rules of :mod:`app.session.manual`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from app.session.manual import BRAKE, MANUAL, MANUAL_SPEED, PAD_BUTTONS, PAD_PULSE_STEPS, check_pilot, keys_markdown
from app.session.score import score_markdown
from app.viewer.notices import for_person
from app.viewer.scene.bodies import MARKER_Z
from sim import params as P

HANDLE_NAME = "/manual/handle"
HANDLE_RADIUS = 0.04
"""Radius of the drawn handle [m] (big enough for a finger on a tablet)."""
HANDLE_COLOUR = (255, 200, 40)
HANDLE_Z = MARKER_Z + 0.05
"""Height of the handle above the table [m]: above every body, so a press on it picks it."""
HANDLE_MOVE = 1e-3
"""The drawn handle is moved once the point it marks moved this far [m]."""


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


class ManualHandle:
    """The draggable end-effector handle on ``scene`` for ``session``; drawn at the goal while
    one is set, else at the end-effector, and only while ``manual`` flies."""

    def __init__(self, scene: viser.SceneApi, session):
        self.session = session
        self.node = scene.add_icosphere(
            HANDLE_NAME, radius=HANDLE_RADIUS, color=HANDLE_COLOUR, position=(0.0, 0.0, HANDLE_Z), visible=False
        )
        self._drawn: tuple[bool, np.ndarray] | None = None
        self.node.on_drag("left")(self._on_drag)

    async def _on_drag(self, event: viser.SceneNodeDragEvent) -> None:
        try:
            self.session.manual.set_goal(np.array(event.end_position[:2]))
        except ValueError as exc:  # off the table or not flying by hand: the goal stays
            if event.phase == "start" and event.client is not None:
                event.client.add_notification("Not applied", str(exc), auto_close_seconds=5.0, color="red")

    def update(self, end_effector: np.ndarray) -> None:
        """Draw the handle (``end_effector`` (2,) [m]: where it sits without a goal)."""
        state = self.session.manual.state()
        visible = state["active"]
        point = np.array(state["goal"]) if state["goal"] is not None else np.asarray(end_effector, dtype=float)
        if (
            self._drawn is not None
            and self._drawn[0] == visible
            and np.linalg.norm(point - self._drawn[1]) < HANDLE_MOVE
        ):
            return
        self._drawn = (visible, point)
        self.node.position = (float(point[0]), float(point[1]), HANDLE_Z)
        self.node.visible = visible
