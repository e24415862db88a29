"""The panel's live plots (app.viewer.panel.plots) on a real viser viewer: each control step's
record reaches the plots, and a redraw (every plot's whole window) is sent at most every
PLOT_REFRESH_S however often the panel refreshes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from support.sessions import TEST_SESSION

from app.session.live import LiveSession
from app.viewer.panel.plots import PLOT_REFRESH_S
from app.viewer.playground import Playground


def last_time_drawn(plots) -> float:
    return float(np.asarray(plots.plots["rates"].data[0])[-1])


def test_the_live_plots_follow_the_steps_at_most_every_plot_refresh_s():
    session = LiveSession(**TEST_SESSION)
    viewer = Playground(session, relay_key="k" * 32)
    try:
        plots, replay = viewer.gui.plots, viewer.gui.episodes.replay
        session.step_once()
        session.step_once()
        plots.refresh(replay)
        drawn = last_time_drawn(plots)
        assert drawn == pytest.approx(session.snapshot()["time"])
        session.step_once()
        plots.refresh(replay)
        assert last_time_drawn(plots) == drawn, "a second redraw within PLOT_REFRESH_S"
        time.sleep(PLOT_REFRESH_S)
        plots.refresh(replay)
        assert last_time_drawn(plots) == pytest.approx(session.snapshot()["time"]) and last_time_drawn(plots) > drawn
    finally:
        viewer.stop()
