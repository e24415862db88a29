"""The Episodes tab's "Replay beside" controls: fly a ghost run from a finished episode's start
beside the live world, and the ghost's line (its bodies in the scene: :mod:`app.viewer.scene.ghost`).
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from app.session.ghost import GHOST_GUIDANCE, RECORDED, check_guidance
from app.session.live import LiveSession
from app.viewer.notices import for_person
from app.viewer.scene.ghost import GUIDANCE_LABELS


def ghost_readout(ghost: dict | None) -> str:
    """The ghost's line under its controls (``ghost``: the snapshot's ``ghost`` entry)."""
    if ghost is None:
        return "No ghost. Pick a finished episode above, a guidance, then Replay beside."
    rest = "" if ghost["rest_time"] is None else f", at rest {ghost['rest_time']:.1f} s after capture"
    phase = " · detumbling" if ghost["detumbling"] else ""
    n = ghost["perturbations"]
    unrepeated = (
        f" · the episode was perturbed live {n} time{'s' if n > 1 else ''}: its own commands alone do not repeat it"
        if n and ghost["guidance"] == RECORDED
        else ""
    )
    return (
        f"Ghost of episode {ghost['episode_id']} flying {GUIDANCE_LABELS[ghost['guidance']]}: "
        f"t = {ghost['time']:.1f} s · {ghost['status'].replace('_', ' ')}{phase}{rest} · "
        f"fuel {ghost['fuel']:.3f} N·s{unrepeated}"
    )


class GhostPanel:
    """The "Replay beside" controls, built where the panel's context is (inside the Episodes tab);
    ``choice`` is the tab's episode dropdown and ``ids`` maps its labels to episode ids."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession, choice, ids: Callable[[], dict[str, int]]):
        self.session = session
        self._choice, self._ids = choice, ids
        by_label = {label: name for name, label in GUIDANCE_LABELS.items() if name in GHOST_GUIDANCE}
        self._by_label = by_label
        with gui.add_folder("Replay beside"):
            self.guidance = gui.add_dropdown(
                "Ghost flies", tuple(by_label), initial_value=GUIDANCE_LABELS["classical"], hint="The ghost's guidance"
            )
            self.start = gui.add_button(
                "Replay beside",
                icon=viser.Icon.GHOST,
                hint="Restart from the chosen episode's start, with a translucent ghost flying the guidance above",
            )
            self.clear = gui.add_button("Clear ghost", icon=viser.Icon.GHOST_OFF)
            self.readout = gui.add_markdown(ghost_readout(None))
        self._readout = self.readout.content

        @self.start.on_click
        def _(event):
            for_person(event, self._start, "No ghost")

        @self.clear.on_click
        def _(event):
            for_person(event, session.clear_ghost, "No ghost")

    def _checked_guidance(self, value) -> str:
        """The rule of the dropdown: one of its labels of a guidance a ghost can fly."""
        if value not in self._by_label:
            raise ValueError(f"Ghost flies: {value!r} is not one of {list(self._by_label)}")
        return check_guidance(self._by_label[value])

    def inputs(self, pressed: Callable[[object], object]) -> list[tuple]:
        return [(self.guidance, self._checked_guidance), (self.start, pressed), (self.clear, pressed)]

    def _start(self) -> None:
        episode_id = self._ids().get(self._choice.value)
        if episode_id is None:
            raise ValueError("no finished episode is chosen")
        self.session.start_ghost(episode_id, self._by_label[self.guidance.value])

    def refresh(self, snap: dict) -> None:
        """Bring the readout up to date (``snap``: the session's snapshot)."""
        text = ghost_readout(snap["ghost"])
        if text != self._readout:
            self._readout = self.readout.content = text
