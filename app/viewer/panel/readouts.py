"""The panel's "Readouts" tab: the live figures of the world (time, status, return, angular and
linear momentum about the combined centre of mass, the post-capture spin, fuel, the joints), the
Lab tab's tracking table and the legend of the scene's colours."""

from __future__ import annotations

import math

import viser

from app.session.live import LiveSession
from app.viewer.panel.common import deg, fmt, rgb_hex, status_label
from app.viewer.panel.lab import LabPanel
from app.viewer.scene.bodies import COLOURS, LEGEND, MOMENTUM_ARROW_SCALE
from sim import params as P


def joint_gauge(angle: float, limit: float = P.JOINT_LIMIT, width: int = 15) -> str:
    """A text gauge of a joint angle [rad] between its limits, e.g. ``−90° ├──●───┤ +90°``."""
    frac = min(max((angle + limit) / (2 * limit), 0.0), 1.0)
    k = round(frac * (width - 1))
    bar = "".join("●" if i == k else "─" for i in range(width))
    return f"`├{bar}┤`"


def legend_markdown() -> str:
    """What the colours in the scene mean."""
    rows = "\n".join(f"- <span style='color:{rgb_hex(COLOURS[key])}'>■</span> {text}" for key, text in LEGEND)
    return f"**Legend** (1 m of arrow = {1 / MOMENTUM_ARROW_SCALE:g} kg·m/s)\n\n{rows}"


def detumble_text(detumble: dict | None) -> str:
    """The readout of a policy's post-capture phase (the snapshot's ``detumble`` entry)."""
    if detumble is None:
        return "—"
    if detumble["active"]:
        state = f"**detumbling**, {detumble['elapsed']:.1f} s since capture"
    elif detumble["rest_time"] is not None:
        state = f"at rest {detumble['rest_time']:.1f} s after capture"
    else:
        state = f"not at rest within {P.DETUMBLE_DURATION:g} s"
    return f"{state}, fuel {detumble['fuel']:.3f} N·s"


def readouts_markdown(snap: dict) -> str:
    """The Readouts tab's table of the session's state ``snap``."""
    h = snap["angular_momentum"]
    p = snap["linear_momentum"]
    fuel = snap["fuel"]
    joints = "<br>".join(f"q{i + 1} {math.degrees(a):+6.1f}° {joint_gauge(a)}" for i, a in enumerate(snap["joints"]))

    def vec(v):
        return f"({v[0]:+.3f}, {v[1]:+.3f})"

    measured = snap["post_capture_rate_measured"]
    rows = [
        ("Time", f"{snap['time']:.1f} s (step {snap['step']} of {P.MAX_EPISODE_STEPS})"),
        ("Status", status_label(snap["status"])),
        ("Return so far", f"{snap['episode_return']:+.2f} (max {P.RETURN_MAX:.0f})"),
        (
            "Angular momentum about combined COM",
            f"chaser {fmt(h['chaser'], '+.4f')}, target {fmt(h['target'], '+.4f')}, "
            f"**total {fmt(h['total'], '+.4f')}** N·m·s",
        ),
        ("Post-capture spin if captured now", f"{fmt(deg(snap['post_capture_rate_predicted']), '+.2f')} °/s"),
        ("Measured spin after capture", f"{fmt(deg(measured), '+.2f')} °/s" if measured is not None else "—"),
        ("Target spin", f"{fmt(deg(snap['target_spin']), '+.2f')} °/s"),
        ("Linear momentum [kg·m/s]", f"chaser {vec(p['chaser'])}, target {vec(p['target'])}, total {vec(p['total'])}"),
        ("Kinetic energy", f"{snap['kinetic_energy'] * 1000:.2f} mJ"),
        ("Fuel used (thruster impulse)", f"{fuel['thruster_impulse']:.3f} N·s"),
        ("Detumble after capture", detumble_text(snap["detumble"])),
        ("End-effector to port", f"{snap['docking_distance']:.3f} m"),
        (f"Joints (limits ±{math.degrees(P.JOINT_LIMIT):.0f}°)", joints),
        ("Real time", f"{snap['realtime_factor']:.2f} of requested {snap['speed']:g}×"),
    ]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"| Quantity | Value |\n|---|---|\n{table}"


class ReadoutsPanel:
    """The Readouts tab, built where it is called (inside the tab); ``lab`` adds its tracking table."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession, lab: LabPanel):
        self.readouts = gui.add_markdown(readouts_markdown(session.snapshot()))
        lab.add_readouts(gui)
        gui.add_markdown(legend_markdown())

    def refresh(self, snap: dict) -> None:
        self.readouts.content = readouts_markdown(snap)
