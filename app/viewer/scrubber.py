"""The Episodes tab's timeline scrubber: replay a finished episode (or the current one) in the
live viewer, scrub its time or play it back at a quarter to four times real time, then go back
to the live world where it was.

While a replay is shown the live world is paused (and resumed on leaving if it was running), and
the viewer draws :meth:`Scrubber.frame` instead of the live frame: the episode's control steps
(0.2 s apart) interpolated at the frame rate (:func:`app.export.frames.episode_from_records`),
so playback is smooth. A readout in the tab shows that instant's time, status and spin, and
every function in :attr:`ScrubberPanel.listeners` is told it (a replay event of
:data:`app.session.telemetry.ReplayEvent`: the landing page's "Now" box follows the replay). The
controls are the panel's, shared by the tabs like the others (only a steering tab may use them).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping

import numpy as np
import viser

from app.export.frames import RecordedEpisode, episode_from_records
from app.session.frame import SceneFrame
from app.session.limits import excerpt
from app.session.live import LiveSession
from app.session.telemetry import ReplayEvent
from app.viewer.notices import for_person
from app.viewer.panel.plot_series import plot_columns, with_cursor

PLAYBACK_RATES = {"¼×": 0.25, "½×": 0.5, "1×": 1.0, "2×": 2.0, "4×": 4.0}
"""Replay speeds: simulated seconds per wall second."""
CURRENT = "current episode"


def _deg(rate: float | None) -> str:
    return "—" if rate is None else f"{math.degrees(rate):+.2f} °/s"


class Scrubber:
    """The replay's state (thread-safe: the panel's callbacks set it, the render thread reads it)."""

    def __init__(self, session: LiveSession):
        self.session = session
        self.episode: RecordedEpisode | None = None
        self.episode_id: int | None = None
        """Id of the episode replayed (None: the current one, or no replay)."""
        self.plots: dict[str, tuple[np.ndarray, ...]] = {}
        """The replayed episode's plot columns per plot (:func:`app.viewer.panel.plot_series.plot_columns`)."""
        self.time = 0.0
        self.playing = False
        self.rate = 1.0
        self._resume_live = False
        self._entries = 0
        """Replays entered so far: the scene's episode id while one is drawn is its negative,
        so the trails start afresh on each (live ids are positive)."""
        self._clock = time.monotonic()
        self._lock = threading.Lock()

    @property
    def active(self) -> bool:
        return self.episode is not None

    def enter(self, episode_id: int | None) -> RecordedEpisode:
        """Replay finished episode ``episode_id`` (None: the current one, which pauses). KeyError
        for an id not kept; ValueError for an episode without a control step yet."""
        data = self.session.current_episode() if episode_id is None else self.session.episode(episode_id)
        episode = episode_from_records(data["episode"], data["records"])
        plots = plot_columns(data["records"])
        with self._lock:
            if self.episode is None:
                self._resume_live = not self.session.snapshot()["paused"]
            self.session.pause()
            self.episode, self.time, self.playing = episode, episode.frames[0].time, False
            self.episode_id = data["episode"]["id"]
            self.plots = plots
            self._entries += 1
        return episode

    def leave(self) -> None:
        """Back to the live world, running again if it ran before the replay."""
        with self._lock:
            if self.episode is None:
                return
            self.episode, self.episode_id, self.playing = None, None, False
            resume, self._resume_live = self._resume_live, False
        if resume:
            self.session.resume()

    def seek(self, t: float) -> None:
        """Show simulated time ``t`` [s] (clamped to the episode)."""
        with self._lock:
            if self.episode is not None:
                first, last = self.episode.frames[0].time, self.episode.frames[-1].time
                self.time = min(max(float(t), first), last)

    def play(self, playing: bool) -> None:
        with self._lock:
            self.playing = bool(playing) and self.episode is not None
            self._clock = time.monotonic()

    def scene_frame(self) -> SceneFrame | None:
        """The recorded instant shown now (advancing playback first), or None when not replaying."""
        with self._lock:
            episode = self.episode
            if episode is None:
                return None
            now = time.monotonic()
            if self.playing:
                self.time += self.rate * (now - self._clock)
                if self.time >= episode.frames[-1].time:
                    self.time, self.playing = episode.frames[-1].time, False
            self._clock = now
            times = np.array([f.time for f in episode.frames])
            index = int(np.clip(np.searchsorted(times, self.time + 1e-9, side="right") - 1, 0, len(times) - 1))
            return episode.frames[index]

    def frame(self) -> SceneFrame | None:
        """What the viewer draws instead of the live world while replaying, else None."""
        f = self.scene_frame()
        return None if f is None else dataclasses.replace(f, episode_id=-self._entries)


class ScrubberPanel:
    """The scrubber's controls, built where the panel's context is (inside the Episodes tab);
    ``choice`` is the tab's episode dropdown and ``ids`` maps its labels to episode ids."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession, choice, ids: Callable[[], dict[str, int]]):
        self.scrubber = Scrubber(session)
        self._choice, self._ids = choice, ids
        self._plotted: tuple[int, float] | None = None
        """(replay, time) the plots were last drawn for."""
        self.listeners: list[Callable[[ReplayEvent], None]] = []
        """Told each new instant of the replay shown, and its end (the telemetry stream's replay events)."""
        self._announced: tuple | None = None
        with gui.add_folder("Replay"):
            self.source = gui.add_dropdown("Replay of", ("chosen episode", CURRENT), hint="What to replay")
            self.enter = gui.add_button("Replay", icon=viser.Icon.PLAYER_TRACK_PREV)
            self.time = gui.add_slider("Time [s]", 0.0, 1.0, 1.0 / 30.0, 0.0, disabled=True)
            self.speed = gui.add_dropdown("Replay speed", tuple(PLAYBACK_RATES), initial_value="1×")
            self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, disabled=True)
            self.leave = gui.add_button("Back to live", icon=viser.Icon.ARROW_BACK, disabled=True)
            self.readout = gui.add_markdown("Not replaying: the scene shows the live world.")
        self._wire()

    def _wire(self) -> None:
        s = self.scrubber

        @self.enter.on_click
        def _(event):
            for_person(event, self._enter, "Not replayed")

        @self.time.on_update
        def _(event):
            for_person(event, lambda: s.seek(self.time.value), "Not replayed")

        @self.speed.on_update
        def _(event):
            s.rate = PLAYBACK_RATES[self.speed.value]

        @self.play.on_click
        def _(event):
            for_person(event, lambda: s.play(not s.playing), "Not replayed")

        @self.leave.on_click
        def _(event):
            for_person(event, self._leave, "Not replayed")

    def _enter(self) -> None:
        if self.source.value == CURRENT:
            episode = self.scrubber.enter(None)
        else:
            episode_id = self._ids().get(self._choice.value)
            if episode_id is None:
                raise ValueError("no finished episode is chosen above")
            episode = self.scrubber.enter(episode_id)
        self.time.min, self.time.max = episode.frames[0].time, episode.frames[-1].time
        self.time.value = episode.frames[0].time
        for handle in (self.time, self.play, self.leave):
            handle.disabled = False

    def _leave(self) -> None:
        self.scrubber.leave()
        for handle in (self.time, self.play, self.leave):
            handle.disabled = True
        self.readout.content = "Not replaying: the scene shows the live world."
        self._announce({"type": "replay", "active": False})

    def _announce(self, event: ReplayEvent) -> None:
        """Tell the listeners ``event`` unless it is the one told last."""
        key = tuple(event.values())
        if key == self._announced:
            return
        self._announced = key
        for listener in list(self.listeners):
            listener(event)

    def inputs(self, pressed: Callable[[object], object]) -> list[tuple]:
        """Each control with the rule its new value must pass."""

        def in_episode(value) -> float:
            episode = self.scrubber.episode
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Time: {excerpt(value)} is not a number of seconds")
            if episode is not None and not (episode.frames[0].time - 1e-6 <= value <= episode.frames[-1].time + 1e-6):
                raise ValueError(f"Time: {excerpt(value)} s is outside the episode")
            return float(value)

        def one_of(options):
            def rule(value):
                if value not in options:
                    raise ValueError(f"{excerpt(value)} is not one of {list(options)}")
                return value

            return rule

        return [
            (self.enter, pressed),
            (self.play, pressed),
            (self.leave, pressed),
            (self.time, in_episode),
            (self.speed, one_of(tuple(PLAYBACK_RATES))),
            (self.source, one_of(("chosen episode", CURRENT))),
        ]

    def refresh(self) -> None:
        """Bring the slider, the play button and the readout up to the replay's instant."""
        s = self.scrubber
        frame = s.scene_frame()
        if frame is None:
            return
        if s.playing:
            self.time.value = round(frame.time, 3)
        self.play.label = "Pause" if s.playing else "Play"
        episode = s.episode
        if episode is None:
            return
        self.readout.content = (
            f"**Replay** of {episode.policy} from {episode.start}: **t = {frame.time:.2f} s** of "
            f"{episode.frames[-1].time:.2f} s · {frame.status.replace('_', ' ')}"
            f"{' · pinned' if frame.captured else ''}\n\n"
            f"Spin if captured now (h/I): {_deg(frame.combined_spin)} · measured: {_deg(frame.measured_spin)}\n\n"
            f"Chaser ({frame.q[0]:.3f}, {frame.q[1]:.3f}) m · target ({frame.target_pose[0]:.3f}, "
            f"{frame.target_pose[1]:.3f}) m"
        )
        self._announce(
            {
                "type": "replay",
                "active": True,
                "episode_id": s.episode_id,
                "time": round(frame.time, 2),
                "duration": round(episode.frames[-1].time, 2),
                "status": frame.status,
            }
        )

    def draw_plots(self, handles: Mapping[str, viser.GuiUplotHandle]) -> None:
        """Show the replayed episode in the plots (``handles`` by :data:`app.viewer.panel.plot_series.PLOTS` name),
        with a cursor at the instant shown; redrawn only when that instant moved."""
        s = self.scrubber
        frame = s.frame()
        if frame is None:
            return
        key = (frame.episode_id, frame.time)
        if key == self._plotted:
            return
        self._plotted = key
        for name, handle in handles.items():
            handle.data = with_cursor(s.plots[name], frame.time)
