"""The panel's "Episodes" tab: pick a finished episode to download, replay it on the timeline,
fly a ghost beside it, and the list of finished episodes with their figures."""

from __future__ import annotations

from collections.abc import Callable

import viser

from app.session.limits import EASY_START
from app.session.live import LiveSession
from app.viewer.panel.common import deg, fmt, pressed, status_label
from app.viewer.panel.exports import EpisodeDownloads
from app.viewer.panel.ghost import GhostPanel
from app.viewer.scrubber import ScrubberPanel

SHORT_IC_LABELS = {"ic1": "IC 1", "ic2": "IC 2", "ic3": "IC 3", EASY_START: "easy", "custom": "custom"}
"""How the episode list names a start."""
WHY_SHOWN = 5
"""Failed episodes whose explanation the list shows (newest first)."""


def history_markdown(episodes: list[dict]) -> str:
    """The list of finished ``episodes`` (their summaries), newest first."""
    if not episodes:
        return "No finished episode yet. Each one is listed here with its outcome and figures."
    lines = ["| # | start | policy | outcome | t [s] | return | spin [°/s] |", "|---|---|---|---|---|---|---|"]
    for e in reversed(episodes):
        start = SHORT_IC_LABELS.get(e["initial_condition"], e["initial_condition"])
        if e["initial_condition"] == "random":
            start = f"seed {e['seed']}"
        spin = (
            "—"
            if e["outcome"] != "captured"
            else f"{fmt(deg(e['post_capture_rate_predicted']), '+.2f')} / "
            f"{fmt(deg(e['post_capture_rate_measured']), '+.2f')}"
        )
        lines.append(
            f"| {e['id']} | {start} | {e['policy']} | {status_label(e['outcome'])} "
            f"| {e['duration']:.1f} | {e['episode_return']:+.1f} | {spin} |"
        )
    lines.append(
        "\nSpin: the combined body's rate at capture, predicted (total angular momentum over the combined "
        "moment of inertia) / measured (mean after capture)."
    )
    failed = [e for e in reversed(episodes) if e.get("why")][:WHY_SHOWN]
    if failed:
        lines.append("\n**Why it failed**\n")
        lines.extend(f"- {e['id']}: {e['why']}" for e in failed)
    return "\n".join(lines)


def why_failed(snap: dict, episodes: list[dict]) -> str | None:
    """Why the episode ``snap`` shows failed (:mod:`app.session.failure`), from its world's finished
    ``episodes`` (their summaries), once it has; else None."""
    if snap["outcome"] is None or snap["outcome"] == "captured":
        return None
    return next((e["why"] for e in episodes if e["id"] == snap["episode_id"]), None)


class EpisodesPanel:
    """The Episodes tab, built where it is called (inside the tab), bound to ``session``."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession):
        self.session = session
        self._shown: tuple = ()
        self._episodes: list[dict] = []
        self.downloads = EpisodeDownloads(gui, session)
        self.replay = ScrubberPanel(gui, session, self.downloads.choice, lambda: self.downloads.ids)
        self.ghost = GhostPanel(gui, session, self.downloads.choice, lambda: self.downloads.ids)
        self.history = gui.add_markdown(history_markdown([]))

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        return [*self.downloads.inputs(), *self.replay.inputs(pressed), *self.ghost.inputs(pressed)]

    def per_tab_inputs(self) -> list[tuple]:
        return self.downloads.per_tab_inputs(pressed)

    def why(self, snap: dict) -> str | None:
        """Why the episode ``snap`` shows failed, from this world's finished episodes (:func:`why_failed`)."""
        return why_failed(snap, self._episodes)

    def refresh(self, snap: dict) -> None:
        """The replay's and the ghost's readouts, and the list once an episode ended or was measured."""
        self.replay.refresh()
        self.ghost.refresh(snap)
        episodes = self._episodes = self.session.episodes()
        shown = tuple((e["id"], e["post_capture_rate_measured"]) for e in episodes)
        if shown != self._shown:
            self._shown = shown
            self.history.content = history_markdown(episodes)
            self.downloads.refresh(episodes)
