"""The lab's thrusters in the scene: a jet on the chaser at each of its eight nozzles while that
thruster is open, and the plume's cone in front of it when plumes are on (:mod:`sim.twin.lab.thrusters`,
:mod:`sim.twin.lab.plume`, ``docs/realism.md``).

Drawn from :meth:`app.session.live.LiveSession.jets` (which thrusters are open in the present
physics sub-step, and the condition's plume settings); the nodes hang under the chaser's frame of
:class:`app.viewer.scene.bodies.PlaygroundScene`, so they move with it. A node is sent to the browsers only
when it changes. Without the thrusters in use (the ideal twin: a continuous force) nothing shows.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from app.viewer.scene.bodies import PLATFORM_HEIGHT
from sim.twin.lab.thrusters import LAYOUT

JET_LENGTH = 0.09
"""Drawn length of an open thruster's jet [m]."""
PLUME_DRAW_LENGTH = 0.8
"""Drawn length of a plume cone's edges [m] (the push falls as 1 / r^2 well before that)."""
JET_Z = PLATFORM_HEIGHT + 0.006
"""Height of the jets and the cones above the table [m] (just over the platform's top)."""
COLOURS = {"jet": (120, 235, 255), "plume": (150, 190, 210)}
"""Colours of the jets and the plume cones (RGB 0-255)."""


def jet_name(k: int) -> str:
    """Scene node of thruster ``k``'s jet."""
    return f"/chaser/jets/{k}"


def plume_name(k: int) -> str:
    """Scene node of thruster ``k``'s plume cone."""
    return f"/chaser/plumes/{k}"


def jet_segment(k: int) -> np.ndarray:
    """Thruster ``k``'s jet in the chaser's frame (1, 2, 3) [m]: from its nozzle along its exhaust."""
    nozzle, exhaust = LAYOUT.positions[k], -LAYOUT.directions[k]
    end = nozzle + JET_LENGTH * exhaust
    return np.array([[[*nozzle, JET_Z], [*end, JET_Z]]])


def plume_edges(k: int, half_angle: float) -> np.ndarray:
    """Thruster ``k``'s plume cone as its two edges in the chaser's frame (2, 2, 3) [m]."""
    nozzle, (ex, ey) = LAYOUT.positions[k], -LAYOUT.directions[k]
    edges = []
    for a in (-half_angle, half_angle):
        c, s = math.cos(a), math.sin(a)
        end = nozzle + PLUME_DRAW_LENGTH * np.array([ex * c - ey * s, ex * s + ey * c])
        edges.append([[*nozzle, JET_Z], [*end, JET_Z]])
    return np.array(edges)


class ThrusterJets:
    """The jets and plume cones of the chaser's thrusters on ``server.scene`` (see the module docstring)."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        scene = server.scene
        scene.add_frame("/chaser/jets", show_axes=False)
        scene.add_frame("/chaser/plumes", show_axes=False)
        self.jets = [
            scene.add_line_segments(jet_name(k), jet_segment(k), COLOURS["jet"], thickness=0.03, visible=False)
            for k in range(len(LAYOUT.names))
        ]
        self.plumes = [
            scene.add_line_segments(
                plume_name(k), plume_edges(k, 0.0), COLOURS["plume"], thickness=0.006, visible=False
            )
            for k in range(len(LAYOUT.names))
        ]
        self._shown: tuple | None = None
        self._half_angle: float | None = None

    def update(self, readout: dict | None) -> None:
        """Show the jets open and their plumes per ``readout`` (:meth:`app.session.live.LiveSession.jets`);
        None (a replay is drawn) hides them all."""
        if readout is None:
            jets = plumes = (False,) * len(self.jets)
        else:
            jets = tuple(bool(v) for v in readout["thrusters_open"])
            plumes = jets if readout["plume_efficiency"] > 0 else (False,) * len(jets)
            half_angle = readout["plume_half_angle"]
            if half_angle != self._half_angle:
                self._half_angle = half_angle
                for k, cone in enumerate(self.plumes):
                    cone.points = plume_edges(k, half_angle)
        if (jets, plumes) == self._shown:
            return
        self._shown = (jets, plumes)
        with self.server.atomic():  # a jet and its cone show up together
            for handle, on in (*zip(self.jets, jets, strict=True), *zip(self.plumes, plumes, strict=True)):
                if handle.visible != on:
                    handle.visible = on
