"""The panel's "School" tab: the flight school's rungs (:mod:`app.session.ladder`), easiest first,
each with its one line on what it teaches (the ladder's own text), a button that starts it, this
world's best manual score on it and the class leaderboard on it.

A rung's button is one of the panel's shared controls (only a steering tab may press it; in a
private world every tab of it steers): it starts the rung exactly as ``POST /api/ladder`` does
(:func:`app.session.ladder.start_rung`, the rung named by :class:`app.session.schemas.RungRequest`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import viser

from app.session.ladder import RUNGS, best_per_rung, start_rung
from app.session.live import LiveSession
from app.session.manual import MANUAL
from app.session.schemas import RungRequest, check
from app.viewer.panel.common import Act, pressed, status_label

CLASS_SHOWN = 5
"""Entries of the class leaderboard shown per rung."""
REFRESH_S = 1.0
"""How often the scores are looked up again [s] (the class leaderboard reads every world)."""


def policy_line(policy: str) -> str:
    """What the tab says about the policy flying now (only a run flown by hand counts)."""
    now = "you fly it now" if policy == MANUAL else f"`{policy}` flies now: choose `{MANUAL}` in the Control tab"
    return f"**Flight school**: start a rung, fly it by hand (the `{MANUAL}` policy: {now}); only runs flown by hand count."


def best_line(summary: dict | None) -> str:
    """This world's best episode on a rung."""
    if summary is None:
        return "This world's best: none yet."
    return (
        f"This world's best: **{summary['episode_return']:+.1f}** ({status_label(summary['outcome'])}, "
        f"episode {summary['id']})."
    )


def class_lines(entries: list[dict] | None) -> str:
    """The class leaderboard of a rung (one entry per world, best first); None: no class (a lone world)."""
    if entries is None:
        return ""
    if not entries:
        return "Class: nobody yet."
    rows = " · ".join(
        f"{i}. {e['pilot']} (world {e['world']}) {e['episode_return']:+.1f}"
        for i, e in enumerate(entries[:CLASS_SHOWN], start=1)
    )
    more = f" · and {len(entries) - CLASS_SHOWN} more" if len(entries) > CLASS_SHOWN else ""
    return f"Class: {rows}{more}."


class SchoolPanel:
    """The School tab, built where it is called (inside the tab), for ``session``; ``class_ladder``
    gives the class leaderboard per rung (None: no class to show)."""

    def __init__(
        self, gui: viser.GuiApi, session: LiveSession, act: Act, class_ladder: Callable[[], dict] | None = None
    ):
        self.session, self._act, self._class_ladder = session, act, class_ladder
        self.intro = gui.add_markdown(policy_line(session.snapshot()["policy"]))
        self.lines: dict[str, viser.GuiMarkdownHandle] = {}
        self.buttons: dict[str, viser.GuiButtonHandle] = {}
        self.scores: dict[str, viser.GuiMarkdownHandle] = {}
        for i, rung in enumerate(RUNGS, start=1):
            with gui.add_folder(f"{i}. {rung.title}", expand_by_default=i == 1):
                self.lines[rung.name] = gui.add_markdown(rung.teaches)
                self.buttons[rung.name] = gui.add_button(
                    f"Start {rung.title}",
                    icon=viser.Icon.PLAYER_PLAY,
                    hint=f"A new episode from the {rung.title} start",
                )
                self.scores[rung.name] = gui.add_markdown(best_line(None))
        self._looked = 0.0
        for name, button in self.buttons.items():
            button.on_click(self._starter(name))

    def _starter(self, name: str):
        def start(event: viser.GuiEvent) -> None:
            self._act(event, lambda: start_rung(self.session, check(RungRequest, rung=name).rung))

        return start

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        """The rung buttons, with the rule of a button."""
        return [(button, pressed) for button in self.buttons.values()]

    def scores_markdown(self) -> dict[str, str]:
        """Per rung, the text under its button now: this world's best and the class leaderboard."""
        best = best_per_rung(self.session.episodes())
        board = self._class_ladder() if self._class_ladder is not None else None
        return {
            r.name: "\n\n".join(
                x for x in (best_line(best[r.name]), class_lines(None if board is None else board[r.name])) if x
            )
            for r in RUNGS
        }

    def refresh(self, snap: dict, force: bool = False) -> None:
        """The policy line and, at most every :data:`REFRESH_S`, the scores (``force``: now)."""
        line = policy_line(snap["policy"])
        if self.intro.content != line:
            self.intro.content = line
        now = time.monotonic()
        if not force and now - self._looked < REFRESH_S:
            return
        self._looked = now
        for name, text in self.scores_markdown().items():
            if self.scores[name].content != text:
                self.scores[name].content = text
