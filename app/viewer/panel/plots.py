"""The panel's "Plots" tab: the angular rates (paper Fig. 6), the angular momenta about the
combined centre of mass and the end-effector's distance to the docking port over the last
:data:`PLOT_WINDOW` control steps, or the replayed episode with a cursor while a replay is shown."""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import viser
import viser.uplot

from app.viewer.panel.common import rgb_hex
from app.viewer.panel.plot_series import PLOTS, plot_values
from app.viewer.scene.bodies import COLOURS
from app.viewer.scrubber import ScrubberPanel

PLOT_WINDOW = 400
"""Control steps kept in the live plots (80 s of simulated time)."""
PLOT_REFRESH_S = 0.5
"""Shortest wall time between two redraws of the live plots [s]: each redraw sends every plot's
whole window (up to 400 rows of 4 or 5 float64 columns each, about 45 kB), the panel's largest
message, where a control step adds one row."""
REPLAY_CURSOR = "replay instant"
"""Legend of the plots' cursor: the instant a replay shows (empty in the live plots)."""


class RollingSeries:
    """Rolling buffers of the live plots: an x column ``t`` and y columns, at most ``length`` rows.

    Appended from the live loop's thread and read from the render thread, hence the lock."""

    def __init__(self, names: tuple[str, ...], length: int = PLOT_WINDOW):
        self.names = names
        self.buffers = {n: deque(maxlen=length) for n in names}
        self._lock = threading.Lock()

    def clear(self) -> None:
        with self._lock:
            for buf in self.buffers.values():
                buf.clear()

    def append(self, **values: float) -> None:
        with self._lock:
            for n in self.names:
                v = values.get(n)
                self.buffers[n].append(math.nan if v is None else float(v))

    def data(self) -> tuple[np.ndarray, ...]:
        """The columns for uPlot; before two rows exist, an empty 1 s span (uPlot needs a finite x range)."""
        with self._lock:
            if len(self.buffers[self.names[0]]) < 2:
                return (np.array([0.0, 1.0]),) + tuple(np.full(2, math.nan) for _ in self.names[1:])
            return tuple(np.array(self.buffers[n]) for n in self.names)


def _series(label: str, colour: tuple[int, int, int], **extra) -> viser.uplot.Series:
    return viser.uplot.Series(label=label, stroke=rgb_hex(colour), width=2, spanGaps=False, **extra)


def _plot(gui: viser.GuiApi, data, title: str, *series: viser.uplot.Series) -> viser.GuiUplotHandle:
    """A plot of the tab: time [s] on x, ``series`` on y, then the replay cursor."""
    return gui.add_uplot(
        data,
        (viser.uplot.Series(label="t [s]"), *series, _series(REPLAY_CURSOR, COLOURS["edge"])),
        title=title,
        scales={"x": viser.uplot.Scale(time=False, auto=True)},
        axes=(viser.uplot.Axis(stroke="#aab", label="t [s]"), viser.uplot.Axis(stroke="#aab")),
        aspect=1.6,
    )


class PlotsPanel:
    """The Plots tab, built where it is called (inside the tab): the live series fed by
    :meth:`on_record`, drawn at :meth:`refresh`."""

    def __init__(self, gui: viser.GuiApi):
        self.series = {name: RollingSeries(PLOTS[name]) for name in ("rates", "momentum", "distance")}
        self._episode: int | None = None
        self._dirty = False
        self._drawn_at = -math.inf
        self.plots = {
            "rates": _plot(
                gui,
                self.series["rates"].data(),
                "Angular rate [°/s] (paper Fig. 6)",
                _series("target", COLOURS["target"]),
                _series("chaser base", COLOURS["chaser"]),
                _series("combined h/I", COLOURS["pin"], dash=[6, 4]),
            ),
            "momentum": _plot(
                gui,
                self.series["momentum"].data(),
                "Angular momentum about the combined COM [N·m·s]",
                _series("chaser", COLOURS["p_chaser"]),
                _series("target", COLOURS["p_target"]),
                _series("total", COLOURS["p_total"]),
            ),
            "distance": _plot(
                gui,
                self.series["distance"].data(),
                "End-effector to docking port [m]",
                _series("end-effector to port", COLOURS["end_effector"]),
                _series("capture radius", COLOURS["port"], dash=[4, 4]),
            ),
        }

    def on_record(self, record: dict) -> None:
        """Add one control step's telemetry (drawn at the next refresh)."""
        if record["episode_id"] != self._episode:
            self._episode = record["episode_id"]
            for series in self.series.values():
                series.clear()
        for name, values in plot_values(record).items():
            self.series[name].append(**values)
        self._dirty = True

    def refresh(self, replay: ScrubberPanel) -> None:
        """Draw the replay ``replay`` shows, or the live series once they changed (at most every
        :data:`PLOT_REFRESH_S`)."""
        if replay.scrubber.active:
            replay.draw_plots(self.plots)
            self._dirty = True  # the live plots come back after the replay
            return
        now = time.monotonic()
        if self._dirty and now - self._drawn_at >= PLOT_REFRESH_S:
            self._dirty, self._drawn_at = False, now
            for name, handle in self.plots.items():
                handle.data = self.series[name].data()
