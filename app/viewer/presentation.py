"""Presentation mode: the scene for a class on a projector.

A tab in presentation mode has its control panel minimised to viser's strip (so the scene's
canvas takes nearly the whole window), every panel text scaled up to at least
:data:`MIN_TEXT_PX` at high contrast, and a heads-up overlay floating over the scene: the
time, the status, each body's angular momentum about the combined centre of mass drawn as
bars on one scale (so a class can compare them), the spin the joined pair would have if
captured now (paper Eq. 6: ``h_total / I_total``) and, after a capture, the measured spin.

The overlay is a column down the canvas's left edge, sized in shares of the window's width
(``vw``, so browser zoom changes nothing), with the essential controls in large type (its
``controls`` hook builds them); it takes at most :data:`HUD_HEIGHT_VH` of the window's height
(scrolling within), and notifications stack in the column below it, so they cover neither the
overlay nor the table; the camera fits the table into the rest of the canvas (:data:`INSET`).
Labels wrap rather than being cut, and a number never parts from its unit.

Each tab chooses for itself (the panel's "Presentation mode" button); ``capturelab serve
--present`` starts every new tab in it. The overlay is refreshed with the panel's readouts.
"""

from __future__ import annotations

import html
import math
import threading
from collections.abc import Callable

import viser

from app.session.telemetry import Snapshot
from app.viewer.scene.bodies import COLOURS

MIN_TEXT_PX = 20
"""Smallest text a presentation-mode tab shows [CSS px]."""
TEXT_SCALE = 1.6
"""Factor on viser's text and control sizes in presentation mode (its smallest text is 12.5 px)."""
HUD_TEXT_PX = (MIN_TEXT_PX, 1.75, 28)
"""Text size of the heads-up overlay: (least [CSS px], share of the window's width [vw], most [CSS px])."""
HUD_WIDTH_VW = 24.0
"""Width of the heads-up overlay column [% of the window's width]."""
HUD_GAP_VW = 1.0
"""Gap between the overlay and the window's edges, and between the overlay and the table [% of the window's width]."""
HUD_HEIGHT_VH = 66.0
"""Most of the window's height the overlay takes [% of it]; notifications stack in the column below."""
INSET = (2 * HUD_GAP_VW + HUD_WIDTH_VW) / 100.0
"""Share of the canvas's width, from its left edge, that the overlay reserves (the canvas is the
window less the panel's thin strip, so the overlay takes a little less of it)."""
BAR_FLOOR = 1e-4
"""Smallest full-scale of the angular-momentum bars [N m s] (a world at rest draws empty bars)."""
HUD_CLASS = "capturelab-hud"
"""CSS class of the overlay's content (tests and style sheets find it by this name)."""

PRESENT_STYLE = f"""<style>
:root {{ --mantine-scale: {TEXT_SCALE}; --mantine-color-dimmed: #e8ecf2; --mantine-color-text: #ffffff; }}
body *:not(.{HUD_CLASS}, .{HUD_CLASS} *) {{ font-size: max({MIN_TEXT_PX}px, 1em) !important; }}
.mantine-Text-root, .mantine-InputWrapper-label, .mantine-Slider-markLabel, .mantine-Input-input,
.mantine-Tabs-tab, .mantine-Button-label, .mantine-Checkbox-label, .mantine-Notification-title,
.mantine-Notification-description, .mantine-Paper-root p, .mantine-Paper-root li, .mantine-Paper-root td {{
  color: #ffffff !important; }}
.mantine-Paper-root:has(.{HUD_CLASS}) {{ left: {HUD_GAP_VW}vw !important; top: {HUD_GAP_VW}vw !important;
  right: auto !important; bottom: auto !important; width: {HUD_WIDTH_VW}vw !important;
  max-height: {HUD_HEIGHT_VH}vh !important; overflow-y: auto !important; }}
.mantine-Paper-root:has(.{HUD_CLASS}) .mantine-Button-root {{ height: auto !important; min-height: 2.2em;
  width: 100%; margin-top: 0.25em; }}
.mantine-Paper-root:has(.{HUD_CLASS}) .mantine-Button-label {{ white-space: normal !important;
  overflow: visible !important; text-align: left; line-height: 1.2; }}
body .mantine-Notifications-root {{ left: {HUD_GAP_VW}vw !important; bottom: {HUD_GAP_VW}vw !important;
  top: auto !important; right: auto !important; transform: none !important;
  width: {HUD_WIDTH_VW}vw !important; max-width: {HUD_WIDTH_VW}vw !important;
  max-height: calc({100 - HUD_HEIGHT_VH}vh - {3 * HUD_GAP_VW}vw) !important; overflow: hidden !important; }}
.{HUD_CLASS} {{ font-size: clamp({HUD_TEXT_PX[0]}px, {HUD_TEXT_PX[1]}vw, {HUD_TEXT_PX[2]}px); line-height: 1.35;
  color: #ffffff; font-variant-numeric: tabular-nums; }}
.{HUD_CLASS} .bar {{ display: grid; grid-template-columns: 1fr auto; grid-template-areas: "label value" "track track";
  align-items: center; column-gap: 0.3em; margin-bottom: 0.2em; }}
.{HUD_CLASS} .bar > span:first-child {{ grid-area: label; }}
.{HUD_CLASS} .bar > span:last-child {{ grid-area: value; }}
.{HUD_CLASS} .track {{ grid-area: track; position: relative; height: 0.6em; background: #2a3140; border-radius: 0.2em; }}
.{HUD_CLASS} .track i {{ position: absolute; top: 0; bottom: 0; border-radius: 0.2em; }}
.{HUD_CLASS} .track b {{ position: absolute; left: 50%; top: -0.15em; bottom: -0.15em; width: 2px; background: #fff; }}
.{HUD_CLASS} .spin {{ font-weight: 700; }}
</style>"""
"""The style sheet of a presentation-mode tab (a style element in its overlay applies to the page)."""


NBSP = "\u00a0"
"""Between a number and its unit, so a line never breaks between them."""


def _colour(key: str) -> str:
    return "#{:02x}{:02x}{:02x}".format(*COLOURS[key])


BARS = (("chaser", "chaser", "chaser"), ("target", "target", "target"), ("total", "total", "p_total"))
"""(label, angular-momentum key, colour key) of each bar."""


def _number(x: float | None, spec: str) -> str:
    return "—" if x is None or not math.isfinite(x) else format(x, spec)


def hud_html(
    snap: Snapshot,
    status_label: str,
    why: str | None = None,
    condition: str | None = None,
    spotlight: str | None = None,
) -> str:
    """The overlay's content for ``snap``: the ``spotlight`` world it belongs to (when it is not the
    class world's), time, status (and ``why`` a failed episode failed), the lab ``condition``
    flown, the angular-momentum bars [N m s] on one scale, the predicted and the measured
    post-capture spin [deg/s]."""
    h = snap["angular_momentum"]
    values = {key: h.get(key) for _, key, _ in BARS}
    finite = [abs(v) for v in values.values() if v is not None and math.isfinite(v)]
    scale = max([BAR_FLOOR, *finite])
    rows = []
    for label, key, colour in BARS:
        v = values[key]
        frac = 0.0 if v is None or not math.isfinite(v) else max(-1.0, min(1.0, v / scale))
        left = 50.0 + min(0.0, frac) * 50.0
        rows.append(
            f"<div class='bar' data-body='{key}'><span>{label}</span><span class='track'>"
            f"<i style='left:{left:.1f}%;width:{abs(frac) * 50:.1f}%;background:{_colour(colour)}'></i><b></b>"
            f"</span><span>{_number(v, '+.4f')}</span></div>"
        )
    predicted = snap["post_capture_rate_predicted"]
    measured = snap["post_capture_rate_measured"]
    deg = math.degrees
    why_line = "" if why is None else f"<div data-hud='why'>{html.escape(why)}</div>"
    if condition is not None:
        why_line += f"<div data-hud='condition'>Lab condition: <b>{html.escape(condition)}</b></div>"
    spot = "" if spotlight is None else f"<div data-hud='spotlight'>Spotlight on <b>{html.escape(spotlight)}</b></div>"
    return (
        f"<div class='{HUD_CLASS}'>{spot}"
        f"<div><b>t = {snap['time']:.1f}{NBSP}s</b> · <span data-hud='status'>{status_label}</span></div>{why_line}"
        f"<div>Angular momentum about the combined centre of mass [N·m·s]</div>{''.join(rows)}"
        f"<div class='spin' data-hud='predicted'>Spin if captured now: "
        f"{_number(None if predicted is None else deg(predicted), '+.2f')}{NBSP}°/s</div>"
        f"<div data-hud='measured'>Measured spin after capture: "
        f"{_number(None if measured is None else deg(measured), '+.2f')}{NBSP}°/s</div>"
        "</div>"
    )


class Presentation:
    """Which tabs are in presentation mode, and their overlays.

    ``default``: new tabs start in presentation mode (``capturelab serve --present``).
    ``allow(button, action)`` lets every tab press an overlay's button, ``action(client)``
    running for the pressing tab (:meth:`app.access.viewer_guard.ViewerGuard.allow_per_tab`).
    ``on_layout(client)`` runs after a tab entered or left (to refit its camera to
    :meth:`inset`)."""

    def __init__(
        self,
        server: viser.ViserServer,
        allow: Callable[[viser.GuiButtonHandle, Callable[[viser.ClientHandle], None]], None],
        *,
        default: bool = False,
        on_layout: Callable[[viser.ClientHandle], None] = lambda client: None,
    ):
        self.server = server
        self.allow = allow
        self.default = default
        self.on_layout = on_layout
        self._overlays: dict[int, tuple[viser.PanelHandle, viser.GuiHtmlHandle]] = {}
        self.controls: Callable[[viser.ClientHandle], None] = lambda client: None
        """Builds the essential controls into a tab's overlay (set by the panel)."""
        self.forget_controls: Callable[[int], None] = lambda client_id: None
        """Drops a tab's overlay controls (set by the panel)."""
        self._lock = threading.Lock()
        server.on_client_disconnect(lambda client: self._forget(client.client_id))

    def active(self, client_id: int) -> bool:
        with self._lock:
            return client_id in self._overlays

    def inset(self, client_id: int) -> float:
        """Share of tab ``client_id``'s canvas width, from the left, its overlay covers (0 when not presenting)."""
        return INSET if self.active(client_id) else 0.0

    def toggle(self, client: viser.ClientHandle) -> None:
        """Turn presentation mode on or off for ``client``'s tab."""
        if self.active(client.client_id):
            self.leave(client)
        else:
            self.enter(client)

    def enter(self, client: viser.ClientHandle) -> None:
        """Minimise ``client``'s panel to its strip, enlarge its text, float the overlay over the scene."""
        if self.active(client.client_id):
            return
        panel = client.gui.add_panel()
        with panel.add_tab("Now"):
            client.gui.add_html(PRESENT_STYLE)
            content = client.gui.add_html(f"<div class='{HUD_CLASS}'>…</div>")
            self.controls(client)
            leave = client.gui.add_button("Leave presentation mode", icon=viser.Icon.X)
        self.allow(leave, self.leave)
        panel.float(x=16, y=16)  # the style sheet places and sizes it in shares of the window
        client.gui.main_panel.minimize()
        with self._lock:
            self._overlays[client.client_id] = (panel, content)
        self.on_layout(client)

    def leave(self, client: viser.ClientHandle) -> None:
        """Back to the ordinary layout for ``client``'s tab."""
        overlay = self._forget(client.client_id)
        if overlay is not None:
            overlay[0].remove()
            client.gui.main_panel.expand()
            self.on_layout(client)

    def _forget(self, client_id: int):
        self.forget_controls(client_id)
        with self._lock:
            return self._overlays.pop(client_id, None)

    def refresh(
        self,
        snap: Snapshot,
        status_label: str,
        why: str | None = None,
        condition: str | None = None,
        spotlight: str | None = None,
    ) -> None:
        """Write ``snap`` (``why`` its episode failed, the lab ``condition``, the ``spotlight`` world
        it is from) into every overlay."""
        with self._lock:
            overlays = list(self._overlays.values())
        if not overlays:
            return
        text = hud_html(snap, status_label, why, condition, spotlight)
        for _, content in overlays:
            content.content = text
