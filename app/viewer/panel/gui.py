"""The playground's control panel, bound to a :class:`app.session.live.LiveSession`: a status line
over one tab per job (Control, Readouts, Plots, Lab, Episodes, Learn, School; each its own class in
:mod:`app.viewer.panel`), and the notices every tab is shown at an episode's end.

The panel is shared by every browser tab (viser replays it to late joiners). Controls call
the session; :meth:`PlaygroundGui.refresh` writes the session's state back into the panel, so
a change made elsewhere (another tab, the web API) shows up everywhere. What the tabs are shown
beyond the session's own events (a replay's instant, a lesson's step) goes to
:attr:`PlaygroundGui.listeners` (the telemetry stream's viewer events).
"""

from __future__ import annotations

import html
import json
from collections.abc import Callable

import viser

from app.lessons.runner import LessonRunner
from app.session.live import LiveSession
from app.session.telemetry import ViewerEvent
from app.viewer.notices import for_person, plain_language
from app.viewer.panel.common import deg, fmt, status_label
from app.viewer.panel.control import ControlPanel
from app.viewer.panel.episodes import EpisodesPanel, why_failed
from app.viewer.panel.lab import LabPanel
from app.viewer.panel.learn import LearnPanel
from app.viewer.panel.lessons import NEXT_LABELS
from app.viewer.panel.plots import PlotsPanel
from app.viewer.panel.readouts import ReadoutsPanel
from app.viewer.panel.school import SchoolPanel
from app.viewer.presentation import Presentation

OUTCOME_NOTICES = {
    "captured": ("Captured", "green"),
    "collided": ("Collision", "red"),
    "off_table": ("Off the table", "orange"),
    "timeout": ("Timeout", "yellow"),
}
"""Notification title and colour per episode outcome."""
SPOTLIGHT_TAIL = (
    ": the scene, this line and the overlay are that world's; the tabs below steer and show the class world."
)
"""What the status line adds after naming the spotlit world."""
WATCHING_CLASS = "capturelab-watching"
"""CSS class of the marker a watching tab's panel holds (:meth:`PlaygroundGui.watching_marker`)."""
RELEASE_NOTICE = (
    "Capture released",
    "The pin is open: chaser and target are two free bodies again. They drift on together because "
    "they share one velocity at the moment of release; nothing pushes them apart.",
)
"""What every tab is told after "Release capture"."""


def status_line(snap: dict, spotlight: str | None = None) -> str:
    """The line above the tabs (``spotlight``: the label of the world shown instead, whose ``snap`` it is)."""
    state = "⏸ paused" if snap["paused"] else f"▶ {snap['speed']:g}×"
    line = (
        f"**t = {snap['time']:.1f} s** · {status_label(snap['status'])} · "
        f"return {snap['episode_return']:+.1f} · {state} · `{snap['policy']}`"
    )
    if spotlight is not None:
        line = f"🔦 **Spotlight on {spotlight}**{SPOTLIGHT_TAIL}\n\n{line}"
    return line


class PlaygroundGui:
    """Builds the panel on ``server.gui`` and keeps it in step with ``session``.

    Only tabs that steer reach the callbacks (the viewer guard drops a read-only tab's input
    before viser sees it). ``on_top_view(client)`` resets a tab's camera; ``lessons`` is the lesson
    in progress (:class:`app.lessons.runner.LessonRunner`; default: one of its own); ``class_ladder``
    gives the School tab the class leaderboard per rung (None: none to show). :meth:`inputs` and
    :meth:`per_tab_inputs` give the guard each control's rule, collected from the tabs; a new
    control goes in its tab's class with its action and its rule.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        session: LiveSession,
        on_top_view: Callable[[viser.ClientHandle], None],
        drag_force_limit: float,
        presentation: Presentation,
        on_orbit: Callable[[viser.ClientHandle], None],
        lessons: LessonRunner | None = None,
        allow_input: Callable[[viser.GuiInputHandle, Callable[[object], object]], None] = lambda handle, rule: None,
        class_ladder: Callable[[], dict] | None = None,
    ):
        self.server = server
        self.lesson_runner = lessons or LessonRunner(session)
        self.session = session
        self.presentation = presentation
        self._episode_notices: dict[int, viser.NotificationHandle] = {}
        gui = server.gui
        self.status = gui.add_markdown(status_line(session.snapshot()))
        self.lab = LabPanel(session, self._act)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Control"):
            self.control = ControlPanel(
                gui,
                session,
                self._act,
                on_top_view=on_top_view,
                on_present=presentation.toggle,
                on_orbit=on_orbit,
                drag_force_limit=drag_force_limit,
                allow_input=allow_input,
            )
        presentation.controls, presentation.forget_controls = self.control.add_overlay, self.control.forget_overlay
        with tabs.add_tab("Readouts"):
            self.readouts = ReadoutsPanel(gui, session, self.lab)
        with tabs.add_tab("Plots"):
            self.plots = PlotsPanel(gui)
        with tabs.add_tab("Lab"):
            self.lab.add_controls(gui)
        with tabs.add_tab("Episodes"):
            self.episodes = EpisodesPanel(gui, session)
        with tabs.add_tab("Learn"):
            self.learn = LearnPanel(gui, self.lesson_runner)
        with tabs.add_tab("School"):
            self.school = SchoolPanel(gui, session, self._act, class_ladder)
        self.listeners: list[Callable[[ViewerEvent], None]] = self.episodes.replay.listeners
        """Told each viewer event (:data:`app.session.telemetry.ViewerEvent`)."""
        self._lesson_told: tuple = (None, None)
        """(lesson, step) last told."""
        server.on_client_disconnect(self._forget_tab)

    def watching_marker(self) -> str:
        """An invisible element for a tab that watches (:data:`WATCHING_CLASS`), listing the labels
        of the shared lesson buttons and dropdowns it cannot use, which the landing page then hides."""
        lesson = self.learn.lessons
        buttons = sorted({lesson.start.label, lesson.end.label, "Next step", *NEXT_LABELS.values()})
        inputs = sorted(handle.label for handle in (lesson.choice, lesson.where) if handle is not None)
        return (
            f"<div class='{WATCHING_CLASS}' hidden data-hide='{html.escape(json.dumps(buttons))}' "
            f"data-hide-inputs='{html.escape(json.dumps(inputs))}'></div>"
        )

    def _forget_tab(self, client: viser.ClientHandle) -> None:
        """A tab closed: its notice handle goes, and its lesson answer key (and an answer it gave while asked)."""
        self._episode_notices.pop(client.client_id, None)
        self.lesson_runner.forget(client.client_id)

    def _act(self, event: viser.GuiEvent, fn: Callable[[], object]) -> None:
        """Run a control's action for a person's event; a refusal is shown to that person and the
        controls re-synced from the world."""
        if event.client is not None and not for_person(event, fn):
            self.control.forget()

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        """Every control a tab may set, with the rule its new value must pass: the web API's
        rule for the same input (:mod:`app.session.schemas`, the session's policy catalogue)."""
        return [
            *self.control.inputs(),
            *self.episodes.inputs(),
            *self.lab.inputs(),
            *self.learn.inputs(),
            *self.school.inputs(),
        ]

    def per_tab_inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object], Callable]]:
        """Controls that act on the pressing tab alone (every tab may use them), with their rule
        and their action on that tab's client."""
        return [*self.control.per_tab_inputs(), *self.episodes.per_tab_inputs(), *self.learn.per_tab_inputs()]

    def refresh(self, spotlight: tuple[str, LiveSession] | None = None) -> dict:
        """Bring the readouts, the status line, the controls and the plots up to date; returns the
        snapshot shown. ``spotlight``: (label, session) of a world the scene shows instead (the
        class board's spotlight): the status line and the overlay show its figures and name it."""
        snap = self.session.snapshot()
        if spotlight is None:
            self.status.content = status_line(snap)
            self.presentation.refresh(
                snap, status_label(snap["status"]), self.episodes.why(snap), self.session.realism.name
            )
        else:
            label, shown = spotlight
            seen = shown.snapshot()
            self.status.content = status_line(seen, label)
            why = why_failed(seen, shown.episodes())
            self.presentation.refresh(seen, status_label(seen["status"]), why, shown.realism.name, label)
        self.readouts.refresh(snap)
        self.lab.refresh()
        self.control.refresh(snap)
        self.episodes.refresh(snap)
        lesson = self.learn.refresh()
        self.school.refresh(snap)
        if lesson is not None:
            self._tell_lesson(lesson)
        self.plots.refresh(self.episodes.replay)
        return snap

    def _tell_lesson(self, state: dict) -> None:
        """A lesson event for the listeners once the lesson or its step (of the Learn tab's new ``state``) changed."""
        now = (state["lesson"], state.get("step"))
        if now != self._lesson_told:
            self._lesson_told = now
            for listener in list(self.listeners):
                listener({"type": "lesson", "lesson": now[0], "step": now[1]})

    def on_record(self, record: dict) -> None:
        """Add one control step's telemetry to the plots (drawn at the next refresh)."""
        self.plots.on_record(record)

    # ----------------------------------------------------------------------------------
    def notify_episode_end(self, episode: dict) -> None:
        """Tell every tab how the episode ended (on viser's event loop: replacing a notice from the
        loop thread raced viser's own message flushing, seen once in a 10-minute soak)."""
        self.server.get_event_loop().call_soon_threadsafe(self._show_episode_notice, episode)

    def notify_release(self) -> None:
        """Tell every tab what a released capture does (on viser's event loop, like the episode notice)."""
        self.server.get_event_loop().call_soon_threadsafe(self._show_notice, *RELEASE_NOTICE, "blue")

    def _show_episode_notice(self, episode: dict) -> None:
        self._show_notice(*episode_notice(episode))

    def _show_notice(self, title: str, body: str, colour: str) -> None:
        for client_id, client in list(self.server.get_clients().items()):
            previous = self._episode_notices.pop(client_id, None)
            if previous is not None:  # one episode notice at a time, even at 10x with auto-restart
                previous.remove()
            self._episode_notices[client_id] = client.add_notification(
                title, body, auto_close_seconds=8.0, color=colour
            )


def episode_notice(episode: dict) -> tuple[str, str, str]:
    """(title, text, colour) of the notice at the end of ``episode`` (an episode summary)."""
    title, colour = OUTCOME_NOTICES.get(episode["outcome"], (episode["outcome"], "gray"))
    body = f"Episode {episode['id']} after {episode['duration']:.1f} s, return {episode['episode_return']:+.1f}."
    if episode["outcome"] == "captured":
        body += (
            f" Predicted spin of the joined pair {fmt(deg(episode['post_capture_rate_predicted']), '+.2f')} °/s "
            "(total angular momentum over the combined moment of inertia); the measured spin follows on screen."
        )
    elif episode.get("why"):
        body += f" {episode['why']}"
    elif episode.get("detail"):
        body += f" {plain_language(str(episode['detail']))}."
    return title, body, colour
