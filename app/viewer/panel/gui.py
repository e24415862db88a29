"""The playground's control panel: controls, readouts, live plots, episode history and the
Learn tab, bound to a :class:`app.session.live.LiveSession`.

The panel is shared by every browser tab (viser replays it to late joiners). Controls call
the session; :meth:`PlaygroundGui.refresh` writes the session's state back into the panel, so
a change made elsewhere (another tab, the web API) shows up everywhere. Degrees are used only
here, where a person reads or types an angle.
"""

from __future__ import annotations

import math
import string
import threading
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser
import viser.uplot

from app.lessons.runner import LessonRunner
from app.session.limits import EASY_START, INITIAL_CONDITIONS, SPEED_RANGE, TARGET_SPIN_LIMIT, excerpt
from app.session.live import RELEASED, LiveSession
from app.session.schemas import ResetRequest, SpeedRequest, SpinRequest, check
from app.viewer.ghost_view import GhostPanel
from app.viewer.manual_panel import ManualPanel
from app.viewer.notices import for_person, plain_language
from app.viewer.panel.exports import EpisodeDownloads
from app.viewer.panel.lab import LabPanel
from app.viewer.panel.lessons import LessonPanel
from app.viewer.panel.plot_series import PLOTS, plot_values
from app.viewer.presentation import Presentation
from app.viewer.scene.bodies import COLOURS, GRAB_RADIUS_PX, GRID_CELL, MOMENTUM_ARROW_SCALE
from app.viewer.scrubber import ScrubberPanel
from sim import params as P

IC_LABELS = {
    "random": "Random (Table 3 draw)",
    "ic1": "Table 4 IC 1",
    "ic2": "Table 4 IC 2",
    "ic3": "Table 4 IC 3",
    EASY_START: "Easy (still target, arm at the cone)",
}
"""Dropdown labels of :data:`app.session.live.INITIAL_CONDITIONS`."""
IC_BY_LABEL = {label: key for key, label in IC_LABELS.items()}
SHORT_IC_LABELS = {"ic1": "IC 1", "ic2": "IC 2", "ic3": "IC 3", EASY_START: "easy", "custom": "custom"}
LEARN_TEXT = Path(__file__).with_name("learn.md")
"""The Learn tab's plain-language explanation (Markdown; ``${name}`` fields are filled by :func:`learn_markdown`)."""
PLOT_WINDOW = 400
"""Control steps kept in the live plots (80 s of simulated time)."""
REPLAY_CURSOR = "replay instant"
"""Legend of the plots' cursor: the instant a replay shows (empty in the live plots)."""
STATUS_LABELS = {
    "approaching": "approaching",
    "mid_way": f"mid-way (inside {P.MIDWAY_RADIUS:g} m)",
    "captured": "captured",
    RELEASED: "released: two free bodies drifting on together",
    "collided": "collided",
    "off_table": "off the table",
    "timeout": "timed out",
}
OUTCOME_NOTICES = {
    "captured": ("Captured", "green"),
    "collided": ("Collision", "red"),
    "off_table": ("Off the table", "orange"),
    "timeout": ("Timeout", "yellow"),
}
"""Notification title and colour per episode outcome."""
RELEASE_NOTICE = (
    "Capture released",
    "The pin is open: chaser and target are two free bodies again. They drift on together because "
    "they share one velocity at the moment of release; nothing pushes them apart.",
)
"""What every tab is told after "Release capture"."""
GESTURES_HELP = (
    "**Perturb with the mouse**\n\n"
    "- **Drag** a platform or an arm link: a spring pulls it (force capped at {force:.0f} N) "
    "while the policy keeps flying.\n"
    "- **Shift + drag** a platform: move it rigidly (its arm or a captured target comes along).\n"
    "- **Ctrl + drag** a platform: rotate it rigidly about its centre.\n"
    "- A press within {grab_px:.0f} px of a body grabs it. The camera stays on the top view unless "
    "**Orbit the camera** is on; **Top view** puts it back."
)


def learn_markdown() -> str:
    """The Learn tab's text, its numbers taken from :mod:`sim.params`."""
    return string.Template(LEARN_TEXT.read_text(encoding="utf-8")).substitute(
        episode_s=f"{P.MAX_EPISODE_STEPS * P.CONTROL_DT:g}",
        capture_cm=f"{100 * P.DOCKING_RADIUS:g}",
        guidance_hz=f"{1 / P.CONTROL_DT:g}",
        observations=len(P.OBSERVATION_NAMES),
        capture_reward=f"{P.CAPTURE_REWARD:g}",
        midway_reward=f"{P.MIDWAY_REWARD:g}",
        midway_cm=f"{100 * P.MIDWAY_RADIUS:g}",
        arm_penalty=f"{P.ARM_LIMIT_PENALTY:g}",
        joint_limit_deg=f"{math.degrees(P.JOINT_LIMIT):.0f}",
        off_table_penalty=f"{P.OFF_TABLE_PENALTY:g}",
        training_spin_deg_s=f"{math.degrees(P.TARGET_SPIN_TRAINING_RANGE):.0f}",
    )


def deg(x: float | None) -> float:
    return float("nan") if x is None else math.degrees(x)


def fmt(x: float | None, spec: str = "+.3f") -> str:
    """A number for the readouts, or an em dash for a missing value."""
    if x is None or not math.isfinite(x):
        return "—"
    return format(x, spec)


def joint_gauge(angle: float, limit: float = P.JOINT_LIMIT, width: int = 15) -> str:
    """A text gauge of a joint angle [rad] between its limits, e.g. ``−90° ├──●───┤ +90°``."""
    frac = min(max((angle + limit) / (2 * limit), 0.0), 1.0)
    k = round(frac * (width - 1))
    bar = "".join("●" if i == k else "─" for i in range(width))
    return f"`├{bar}┤`"


def rgb_hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def legend_markdown() -> str:
    """What the colours in the scene mean."""
    capture_cm = 100 * P.DOCKING_RADIUS
    items = [
        ("grid_cell", f"table grid, {GRID_CELL:g} m squares"),
        ("chaser", "chaser base"),
        ("arm", "arm links"),
        ("end_effector", "end-effector (and its trail)"),
        ("target", "target"),
        ("port", f"docking port (and its trail); the small ring is the {capture_cm:g} cm capture radius"),
        ("com", "combined centre of mass"),
        ("p_chaser", "linear momentum of the chaser"),
        ("p_target", "linear momentum of the target"),
        ("p_total", "total linear momentum (from the COM)"),
        ("pin", "the pin joint, once captured"),
        ("drag", "the spring force of a drag"),
        ("impulse", "a push or an impulse (fades out)"),
    ]
    rows = "\n".join(f"- <span style='color:{rgb_hex(COLOURS[key])}'>■</span> {text}" for key, text in items)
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


def pressed(value) -> bool:
    """The rule of a button press or a checkbox: a boolean."""
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {excerpt(value)}")
    return value


def _one_of(label: str, options: tuple[str, ...]):
    """The rule of a dropdown: one of its options."""

    def rule(value) -> str:
        if value not in options:
            raise ValueError(f"{label}: {excerpt(value)} is not one of {list(options)}")
        return value

    return rule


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
    """A plot of the Plots tab: time [s] on x, ``series`` on y, then the replay cursor."""
    return gui.add_uplot(
        data,
        (viser.uplot.Series(label="t [s]"), *series, _series(REPLAY_CURSOR, COLOURS["edge"])),
        title=title,
        scales={"x": viser.uplot.Scale(time=False, auto=True)},
        axes=(viser.uplot.Axis(stroke="#aab", label="t [s]"), viser.uplot.Axis(stroke="#aab")),
        aspect=1.6,
    )


class PlaygroundGui:
    """Builds the panel on ``server.gui`` and keeps it in step with ``session``.

    Only tabs that steer reach the callbacks (the viewer guard drops a read-only tab's input
    before viser sees it). ``on_top_view(client)`` resets a tab's camera; ``lessons`` is the lesson
    in progress (:class:`app.lessons.runner.LessonRunner`; default: one of its own). :meth:`inputs` and
    :meth:`per_tab_inputs` give the guard each control's rule. New controls go in :meth:`_build`, their actions in
    :meth:`_wire` and their rules in :meth:`inputs`.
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
    ):
        self.server = server
        self.lesson_runner = lessons or LessonRunner(session)
        self.session = session
        self.on_top_view = on_top_view
        self.presentation = presentation
        self.on_orbit = on_orbit
        self._synced: dict[str, object] = {}
        self._history_ids: tuple = ()
        self._plot_episode: int | None = None
        self._plot_dirty = False
        self._episode_notices: dict[int, viser.NotificationHandle] = {}
        self.rates = RollingSeries(PLOTS["rates"])
        self.momentum = RollingSeries(PLOTS["momentum"])
        self.distance = RollingSeries(PLOTS["distance"])
        self.lab = LabPanel(session, self._act)
        self._build(drag_force_limit)
        server.on_client_disconnect(lambda client: self._episode_notices.pop(client.client_id, None))

    # ----------------------------------------------------------------------------------
    def _act(self, event: viser.GuiEvent, fn: Callable[[], object]) -> None:
        """Run a control's action for a person's event; a refusal is shown to that person and the
        panel re-synced from the world."""
        if event.client is not None and not for_person(event, fn):
            self._synced.clear()

    def _build(self, drag_force_limit: float) -> None:
        gui = self.server.gui
        snap = self.session.snapshot()
        self.status = gui.add_markdown(self._status_line(snap))
        tabs = gui.add_tab_group()
        with tabs.add_tab("Control"):
            self.present = gui.add_button(
                "Presentation mode",
                icon=viser.Icon.PRESENTATION,
                hint="This tab only: the scene fills the window, large text and a heads-up overlay; press again to leave",
            )
            self.top_view = gui.add_button("Top view", icon=viser.Icon.CAMERA, hint="This tab only: look straight down")
            self.orbit = gui.add_button(
                "Orbit the camera",
                icon=viser.Icon.ROTATE_360,
                hint="This tab only: let a drag on empty table orbit the camera; press again to lock the top view",
            )
            with gui.add_folder("Run"):
                self.pause = gui.add_button(
                    "Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause or resume the simulation"
                )
                self.step = gui.add_button(
                    f"Step {P.CONTROL_DT:g} s",
                    icon=viser.Icon.PLAYER_TRACK_NEXT,
                    hint=f"While paused: advance one guidance step ({P.CONTROL_DT:g} s)",
                )
                self.speed = gui.add_slider(
                    "Speed (×)",
                    SPEED_RANGE[0],
                    SPEED_RANGE[1],
                    0.25,
                    snap["speed"],
                    marks=((0.25, "¼"), (1.0, "1"), (2.0, "2"), (5.0, "5"), (10.0, "10")),
                    hint="Simulated seconds per wall second",
                )
            with gui.add_folder("Episode"):
                self.initial_condition = gui.add_dropdown(
                    "Start",
                    tuple(IC_LABELS[k] for k in INITIAL_CONDITIONS),
                    initial_value=IC_LABELS[snap["initial_condition"]],
                    hint="Initial condition of the next reset",
                )
                self.seed = gui.add_number(
                    "Seed",
                    int(snap["seed"] or 0),
                    min=0,
                    step=1,
                    hint="Random start only: Reset uses a seed you typed, else draws a new one",
                )
                self.reset = gui.add_button("Reset", color="red", icon=viser.Icon.REFRESH)
                self.keep_settings = gui.add_checkbox(
                    "Keep my settings on Reset",
                    False,
                    hint="Reset starts the target at the spin slider's rate instead of the start's own",
                )
                self.auto_restart = gui.add_checkbox(
                    "Auto-restart",
                    snap["auto_restart"],
                    hint="Start a new episode after one ends (off: the result stays on screen until you act)",
                )
            with gui.add_folder("Guidance"):
                self.policy = gui.add_dropdown(
                    "Policy", tuple(self.session.policy_names()), initial_value=snap["policy"]
                )
                self.policy_notice = gui.add_markdown(self._notice(snap))
            self.manual = ManualPanel(gui, self.session)
            with gui.add_folder("Target"):
                limit = math.degrees(TARGET_SPIN_LIMIT)
                train = math.degrees(P.TARGET_SPIN_TRAINING_RANGE)
                self.spin = gui.add_slider(
                    "Spin (°/s)",
                    -limit,
                    limit,
                    0.5,
                    round(deg(snap["target_spin"]) * 2) / 2,
                    marks=(
                        (-limit, f"{-limit:.0f}"),
                        (-train, f"{-train:.0f} train"),
                        (0.0, "0"),
                        (train, f"train {train:.0f}"),
                        (limit, f"{limit:.0f}"),
                    ),
                    hint=f"Target spin rate; the policy was trained on ±{train:.0f} °/s",
                )
            with gui.add_folder("Perturb"):
                self.push = gui.add_button(
                    "Push chaser off course",
                    icon=viser.Icon.ARROW_BIG_RIGHT,
                    hint=f"Paper experiment 1: kick the base, Δv = {P.PUSH_DELTA_V.tolist()} m/s",
                )
                self.stop_target = gui.add_button(
                    "Stop target spin",
                    icon=viser.Icon.HAND_STOP,
                    hint=f"Paper experiment 2: stop and turn it {math.degrees(P.TARGET_TURN):.0f}°",
                )
                self.release = gui.add_button(
                    "Release capture", icon=viser.Icon.UNLINK, hint="Open the pin joint after a capture"
                )
                gui.add_markdown(GESTURES_HELP.format(force=drag_force_limit, grab_px=GRAB_RADIUS_PX))
        with tabs.add_tab("Readouts"):
            self.readouts = gui.add_markdown(self._readouts(snap))
            self.lab.add_readouts(gui)
            gui.add_markdown(legend_markdown())
        with tabs.add_tab("Plots"):
            self.rate_plot = _plot(
                gui,
                self.rates.data(),
                "Angular rate [°/s] (paper Fig. 6)",
                _series("target", COLOURS["target"]),
                _series("chaser base", COLOURS["chaser"]),
                _series("combined h/I", COLOURS["pin"], dash=[6, 4]),
            )
            self.momentum_plot = _plot(
                gui,
                self.momentum.data(),
                "Angular momentum about the combined COM [N·m·s]",
                _series("chaser", COLOURS["p_chaser"]),
                _series("target", COLOURS["p_target"]),
                _series("total", COLOURS["p_total"]),
            )
            self.distance_plot = _plot(
                gui,
                self.distance.data(),
                "End-effector to docking port [m]",
                _series("end-effector to port", COLOURS["end_effector"]),
                _series("capture radius", COLOURS["port"], dash=[4, 4]),
            )
        with tabs.add_tab("Lab"):
            self.lab.add_controls(gui)
        with tabs.add_tab("Episodes"):
            self.downloads = EpisodeDownloads(gui, self.session)
            self.replay = ScrubberPanel(gui, self.session, self.downloads.choice, lambda: self.downloads.ids)
            self.ghost = GhostPanel(gui, self.session, self.downloads.choice, lambda: self.downloads.ids)
            self.history = gui.add_markdown(self._history_markdown([]))
        with tabs.add_tab("Learn"):
            self.lessons = LessonPanel(gui, self.lesson_runner)
            with gui.add_folder("Background", expand_by_default=False):
                gui.add_markdown(learn_markdown())
        self._wire()

    def _wire(self) -> None:
        s = self.session

        @self.pause.on_click
        def _(event):
            self._act(event, lambda: s.set_paused(not s.snapshot()["paused"]))

        @self.step.on_click
        def _(event):
            self._act(event, s.step_once)

        @self.speed.on_update
        def _(event):
            self._act(event, lambda: s.set_speed(self.speed.value))

        @self.reset.on_click
        def _(event):
            self._act(
                event,
                lambda: s.reset(
                    IC_BY_LABEL[self.initial_condition.value],
                    self._seed_for_reset(),
                    target_spin=math.radians(self.spin.value) if self.keep_settings.value else None,
                ),
            )

        @self.initial_condition.on_update
        def _(event):
            self._act(event, lambda: s.set_initial_condition(IC_BY_LABEL[self.initial_condition.value]))

        @self.auto_restart.on_update
        def _(event):
            self._act(event, lambda: s.set_auto_restart(self.auto_restart.value))

        @self.policy.on_update
        def _(event):
            self._act(event, lambda: s.set_policy(self.policy.value))

        @self.spin.on_update
        def _(event):
            self._act(event, lambda: s.set_target_spin(math.radians(self.spin.value)))

        @self.push.on_click
        def _(event):
            self._act(event, s.push_chaser)

        @self.stop_target.on_click
        def _(event):
            self._act(event, s.stop_target_spin)

        @self.release.on_click
        def _(event):
            self._act(event, s.release_capture)

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        """Every control a tab may set, with the rule its new value must pass: the web API's
        rule for the same input (:mod:`app.session.schemas`, the session's policy catalogue)."""
        buttons = (self.pause, self.step, self.reset, self.push, self.stop_target, self.release)
        return [
            *((button, pressed) for button in buttons),
            (self.speed, lambda v: check(SpeedRequest, factor=v)),
            (self.initial_condition, _one_of("Start", tuple(IC_BY_LABEL))),
            (self.seed, lambda v: check(ResetRequest, preset="random", seed=v)),
            (self.auto_restart, pressed),
            (self.keep_settings, pressed),
            (self.policy, self.session.check_policy),
            (self.spin, lambda v: check(SpinRequest, deg_per_s=v)),
            *self.downloads.inputs(),
            *self.replay.inputs(pressed),
            *self.ghost.inputs(pressed),
            *self.lab.inputs(),
            *self.lessons.inputs(pressed),
            *self.manual.inputs(pressed, _one_of),
        ]

    def per_tab_inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object], Callable]]:
        """Controls that act on the pressing tab alone (every tab may use them), with their rule
        and their action on that tab's client."""
        return [
            (self.top_view, pressed, self.on_top_view),
            (self.present, pressed, self.presentation.toggle),
            (self.orbit, pressed, self.on_orbit),
            *self.downloads.per_tab_inputs(pressed),
            *self.lessons.per_tab_inputs(pressed),
        ]

    def _seed_for_reset(self) -> int | None:
        """The seed box's value if a person typed one, else None (a fresh Table 3 draw)."""
        typed = int(self.seed.value)
        return None if typed == self._synced.get("seed") else typed

    # ----------------------------------------------------------------------------------
    # text
    @staticmethod
    def _status_line(snap: dict) -> str:
        state = "⏸ paused" if snap["paused"] else f"▶ {snap['speed']:g}×"
        return (
            f"**t = {snap['time']:.1f} s** · {STATUS_LABELS.get(snap['status'], snap['status'])} · "
            f"return {snap['episode_return']:+.1f} · {state} · `{snap['policy']}`"
        )

    @staticmethod
    def _notice(snap: dict) -> str:
        return f"⚠️ {snap['policy_notice']}" if snap["policy_notice"] else ""

    @staticmethod
    def _readouts(snap: dict) -> str:
        h = snap["angular_momentum"]
        p = snap["linear_momentum"]
        fuel = snap["fuel"]
        joints = "<br>".join(
            f"q{i + 1} {math.degrees(a):+6.1f}° {joint_gauge(a)}" for i, a in enumerate(snap["joints"])
        )

        def vec(v):
            return f"({v[0]:+.3f}, {v[1]:+.3f})"

        measured = snap["post_capture_rate_measured"]
        rows = [
            ("Time", f"{snap['time']:.1f} s (step {snap['step']} of {P.MAX_EPISODE_STEPS})"),
            ("Status", STATUS_LABELS.get(snap["status"], snap["status"])),
            ("Return so far", f"{snap['episode_return']:+.2f} (max {P.RETURN_MAX:.0f})"),
            (
                "Angular momentum about combined COM",
                f"chaser {fmt(h['chaser'], '+.4f')}, target {fmt(h['target'], '+.4f')}, "
                f"**total {fmt(h['total'], '+.4f')}** N·m·s",
            ),
            ("Post-capture spin if captured now", f"{fmt(deg(snap['post_capture_rate_predicted']), '+.2f')} °/s"),
            ("Measured spin after capture", f"{fmt(deg(measured), '+.2f')} °/s" if measured is not None else "—"),
            ("Target spin", f"{fmt(deg(snap['target_spin']), '+.2f')} °/s"),
            (
                "Linear momentum [kg·m/s]",
                f"chaser {vec(p['chaser'])}, target {vec(p['target'])}, total {vec(p['total'])}",
            ),
            ("Kinetic energy", f"{snap['kinetic_energy'] * 1000:.2f} mJ"),
            ("Fuel used (impulse)", f"thrust {fuel['force']:.3f} N·s, torques {fuel['torque']:.4f} N·m·s"),
            ("Detumble after capture", detumble_text(snap["detumble"])),
            ("End-effector to port", f"{snap['docking_distance']:.3f} m"),
            (f"Joints (limits ±{math.degrees(P.JOINT_LIMIT):.0f}°)", joints),
            ("Real time", f"{snap['realtime_factor']:.2f} of requested {snap['speed']:g}×"),
        ]
        table = "\n".join(f"| {k} | {v} |" for k, v in rows)
        return f"| Quantity | Value |\n|---|---|\n{table}"

    @staticmethod
    def _history_markdown(episodes: list[dict]) -> str:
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
                f"| {e['id']} | {start} | {e['policy']} | {STATUS_LABELS.get(e['outcome'], e['outcome'])} "
                f"| {e['duration']:.1f} | {e['episode_return']:+.1f} | {spin} |"
            )
        lines.append(
            "\nSpin: the combined body's rate at capture, predicted (total angular momentum over the combined "
            "moment of inertia) / measured (mean after capture)."
        )
        return "\n".join(lines)

    # ----------------------------------------------------------------------------------
    # session -> panel
    def _sync(self, key: str, value, apply: Callable[[object], None]) -> None:
        """Write ``value`` into a control once it changed in the session (not on every refresh)."""
        if self._synced.get(key, object()) != value:
            self._synced[key] = value
            apply(value)

    def refresh(self) -> None:
        """Bring the readouts, the status line, the controls and the plots up to date."""
        snap = self.session.snapshot()
        self.status.content = self._status_line(snap)
        self.presentation.refresh(snap, STATUS_LABELS.get(snap["status"], snap["status"]))
        self.readouts.content = self._readouts(snap)
        self.lab.refresh()
        self.policy_notice.content = self._notice(snap)
        self.manual.refresh(snap)

        def set_pause(paused):
            self.pause.label = "Resume" if paused else "Pause"
            self.pause.icon = viser.Icon.PLAYER_PLAY if paused else viser.Icon.PLAYER_PAUSE

        self._sync("paused", snap["paused"], set_pause)
        self._sync("speed", snap["speed"], lambda v: setattr(self.speed, "value", v))
        self._sync("policy", snap["policy"], lambda v: setattr(self.policy, "value", v))
        self._sync("auto_restart", snap["auto_restart"], lambda v: setattr(self.auto_restart, "value", v))
        self._sync(
            "initial_condition",
            snap["initial_condition"],
            lambda v: setattr(self.initial_condition, "value", IC_LABELS[v]),
        )
        self._sync("seed", int(snap["seed"] or 0), lambda v: setattr(self.seed, "value", v))
        spin = min(max(round(deg(snap["target_spin"]) * 2) / 2, self.spin.min), self.spin.max)
        self._sync("spin", spin, lambda v: setattr(self.spin, "value", v))

        self.replay.refresh()
        self.ghost.refresh(snap)
        self.lessons.refresh()
        episodes = self.session.episodes()
        ids = tuple((e["id"], e["post_capture_rate_measured"]) for e in episodes)
        if ids != self._history_ids:
            self._history_ids = ids
            self.history.content = self._history_markdown(episodes)
            self.downloads.refresh(episodes)
        if self.replay.scrubber.active:
            self.replay.draw_plots(
                {"rates": self.rate_plot, "momentum": self.momentum_plot, "distance": self.distance_plot}
            )
            self._plot_dirty = True  # the live plots come back after the replay
        elif self._plot_dirty:
            self._plot_dirty = False
            self.rate_plot.data = self.rates.data()
            self.momentum_plot.data = self.momentum.data()
            self.distance_plot.data = self.distance.data()

    def on_record(self, record: dict) -> None:
        """Add one control step's telemetry to the plots (drawn at the next refresh)."""
        if record["episode_id"] != self._plot_episode:
            self._plot_episode = record["episode_id"]
            for series in (self.rates, self.momentum, self.distance):
                series.clear()
        values = plot_values(record)
        self.rates.append(**values["rates"])
        self.momentum.append(**values["momentum"])
        self.distance.append(**values["distance"])
        self._plot_dirty = True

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
    elif episode.get("detail"):
        body += f" {plain_language(str(episode['detail']))}."
    return title, body, colour
