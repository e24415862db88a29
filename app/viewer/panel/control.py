"""The panel's "Control" tab: this tab's view buttons, the run (pause, step, speed), the episode
(start, seed, reset), the guidance, flying by hand, the target's spin and the perturbations.

Controls call the session; :meth:`ControlPanel.refresh` writes the session's state back into
them, so a change made elsewhere (another tab, the web API) shows up everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import viser

from app.session.limits import EASY_START, INITIAL_CONDITIONS, SPEED_RANGE, TARGET_SPIN_LIMIT
from app.session.live import LiveSession
from app.session.schemas import ResetRequest, SpeedRequest, SpinRequest, check
from app.viewer.panel.common import Act, deg, one_of, pressed
from app.viewer.panel.manual import ManualPanel
from app.viewer.scene.bodies import GRAB_MARGIN
from sim import params as P

IC_LABELS = {
    "random": "Random (Table 3 draw)",
    "ic1": "Table 4 IC 1",
    "ic2": "Table 4 IC 2",
    "ic3": "Table 4 IC 3",
    EASY_START: "Easy (still target, arm at the cone)",
}
"""Dropdown labels of :data:`app.session.limits.INITIAL_CONDITIONS`."""
IC_BY_LABEL = {label: key for key, label in IC_LABELS.items()}
GESTURES_HELP = (
    "**Perturb with the mouse**\n\n"
    "- **Drag** a platform or an arm link: a spring pulls it (force capped at {force:.0f} N) "
    "while the policy keeps flying.\n"
    "- **Shift + drag** a platform: move it rigidly (its arm or a captured target comes along).\n"
    "- **Ctrl + drag** a platform: rotate it rigidly about its centre.\n"
    "- A press within {grab_cm:.0f} cm (on the table) of a body grabs it. The camera stays on the top view unless "
    "**Orbit the camera** is on; **Top view** puts it back."
)


class ControlPanel:
    """The Control tab's controls, built where it is called (inside the tab), bound to ``session``.

    ``act(event, fn)`` runs a control's action for a person; ``on_top_view``, ``on_present`` and
    ``on_orbit`` act on the pressing tab alone (:meth:`per_tab_inputs`)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        session: LiveSession,
        act: Act,
        *,
        on_top_view: Callable[[viser.ClientHandle], None],
        on_present: Callable[[viser.ClientHandle], None],
        on_orbit: Callable[[viser.ClientHandle], None],
        drag_force_limit: float,
        allow_input: Callable[[viser.GuiInputHandle, Callable[[object], object]], None],
    ):
        self.session = session
        self._act = act
        self._allow_input = allow_input
        self._overlays: dict[int, dict[str, viser.GuiInputHandle]] = {}
        """Each presenting tab's overlay controls, by client id."""
        self._per_tab = (on_top_view, on_present, on_orbit)
        self._synced: dict[str, object] = {}
        snap = session.snapshot()
        self._add_view_buttons(gui)
        self._add_run(gui, snap)
        self._add_episode(gui, snap)
        with gui.add_folder("Guidance"):
            self.policy = gui.add_dropdown("Policy", tuple(session.policy_names()), initial_value=snap["policy"])
            self.policy_notice = gui.add_markdown(self._notice(snap))
        self.manual = ManualPanel(gui, session)
        self._add_target(gui, snap)
        self._add_perturb(gui, drag_force_limit)
        self._wire()

    # ----------------------------------------------------------------------------------
    def _add_view_buttons(self, gui: viser.GuiApi) -> None:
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

    def _add_run(self, gui: viser.GuiApi, snap: dict) -> None:
        with gui.add_folder("Run"):
            self.pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause or resume the simulation")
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

    def _add_episode(self, gui: viser.GuiApi, snap: dict) -> None:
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

    def _add_target(self, gui: viser.GuiApi, snap: dict) -> None:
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

    def _add_perturb(self, gui: viser.GuiApi, drag_force_limit: float) -> None:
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
            gui.add_markdown(GESTURES_HELP.format(force=drag_force_limit, grab_cm=100 * GRAB_MARGIN))

    # ----------------------------------------------------------------------------------
    def _wire(self) -> None:
        s, act = self.session, self._act
        self.pause.on_click(lambda event: act(event, lambda: s.set_paused(not s.snapshot()["paused"])))
        self.step.on_click(lambda event: act(event, s.step_once))
        self.speed.on_update(lambda event: act(event, lambda: s.set_speed(self.speed.value)))
        self.reset.on_click(lambda event: act(event, self._reset))
        self.initial_condition.on_update(
            lambda event: act(event, lambda: s.set_initial_condition(IC_BY_LABEL[self.initial_condition.value]))
        )
        self.auto_restart.on_update(lambda event: act(event, lambda: s.set_auto_restart(self.auto_restart.value)))
        self.policy.on_update(lambda event: act(event, lambda: s.set_policy(self.policy.value)))
        self.spin.on_update(lambda event: act(event, lambda: s.set_target_spin(math.radians(self.spin.value))))
        self.push.on_click(lambda event: act(event, s.push_chaser))
        self.stop_target.on_click(lambda event: act(event, s.stop_target_spin))
        self.release.on_click(lambda event: act(event, s.release_capture))

    def add_overlay(self, client: viser.ClientHandle) -> None:
        """The essential controls, in large type, in ``client``'s presentation overlay (shared
        controls: the guard lets only a steering tab's presses through): a start to begin now,
        the policy, and the run's buttons."""
        s, gui, snap = self.session, client.gui, self.session.snapshot()
        controls: dict[str, viser.GuiInputHandle] = {
            "start": gui.add_dropdown(
                "Start",
                tuple(IC_BY_LABEL),
                initial_value=IC_LABELS[snap["initial_condition"]],
                hint="Choosing a start begins a new episode from it now",
            ),
            "policy": gui.add_dropdown("Policy", tuple(s.policy_names()), initial_value=snap["policy"]),
        }
        start, policy = controls["start"], controls["policy"]
        start.on_update(lambda event: self._act(event, lambda: s.reset(IC_BY_LABEL[start.value])))
        policy.on_update(lambda event: self._act(event, lambda: s.set_policy(policy.value)))
        self._allow_input(start, one_of("Start", tuple(IC_BY_LABEL)))
        self._allow_input(policy, s.check_policy)
        actions = {
            "again": ("Run again", viser.Icon.REFRESH, "green", lambda: s.reset()),
            "pause": ("Pause", viser.Icon.PLAYER_PAUSE, None, lambda: s.set_paused(not s.snapshot()["paused"])),
            "reset": ("Reset", viser.Icon.REFRESH, "red", self._reset),
            "push": ("Push chaser off course", viser.Icon.ARROW_BIG_RIGHT, None, s.push_chaser),
            "stop": ("Stop target spin", viser.Icon.HAND_STOP, None, s.stop_target_spin),
        }
        for key, (label, icon, colour, fn) in actions.items():
            controls[key] = gui.add_button(label, icon=icon, color=colour, visible=key != "again")
            controls[key].on_click(lambda event, fn=fn: self._act(event, fn))
            self._allow_input(controls[key], pressed)
        self._overlays[client.client_id] = controls

    def overlay(self, client_id: int) -> dict[str, viser.GuiInputHandle]:
        """Tab ``client_id``'s overlay controls by key (start, policy, again, pause, reset, push,
        stop), if it presents."""
        return dict(self._overlays.get(client_id, {}))

    def forget_overlay(self, client_id: int) -> None:
        self._overlays.pop(client_id, None)

    def _refresh_overlays(self, snap: dict) -> None:
        finished = snap["outcome"] is not None and snap["phase"] == "finished"
        start = IC_LABELS.get(snap["initial_condition"])
        for controls in list(self._overlays.values()):
            pause, again = controls["pause"], controls["again"]
            label = "Resume" if snap["paused"] else "Pause"
            if pause.label != label:
                pause.label = label
                pause.icon = viser.Icon.PLAYER_PLAY if snap["paused"] else viser.Icon.PLAYER_PAUSE
            if again.visible != finished:
                again.visible = finished
            # written from the world only when it differs (a write from here acts for nobody)
            if start is not None and controls["start"].value != start:
                controls["start"].value = start
            if controls["policy"].value != snap["policy"]:
                controls["policy"].value = snap["policy"]

    def _reset(self) -> None:
        self.session.reset(
            IC_BY_LABEL[self.initial_condition.value],
            self._seed_for_reset(),
            target_spin=math.radians(self.spin.value) if self.keep_settings.value else None,
        )

    def _seed_for_reset(self) -> int | None:
        """The seed box's value if a person typed one, else None (a fresh Table 3 draw)."""
        typed = int(self.seed.value)
        return None if typed == self._synced.get("seed") else typed

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        """Every control of the tab with the rule its new value must pass: the web API's rule for
        the same input (:mod:`app.session.schemas`, the session's policy catalogue)."""
        buttons = (self.pause, self.step, self.reset, self.push, self.stop_target, self.release)
        return [
            *((button, pressed) for button in buttons),
            (self.speed, lambda v: check(SpeedRequest, factor=v)),
            (self.initial_condition, one_of("Start", tuple(IC_BY_LABEL))),
            (self.seed, lambda v: check(ResetRequest, preset="random", seed=v)),
            (self.auto_restart, pressed),
            (self.keep_settings, pressed),
            (self.policy, self.session.check_policy),
            (self.spin, lambda v: check(SpinRequest, deg_per_s=v)),
            *self.manual.inputs(pressed, one_of),
        ]

    def per_tab_inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object], Callable]]:
        """The view buttons: every tab may press them, for itself."""
        on_top_view, on_present, on_orbit = self._per_tab
        return [
            (self.top_view, pressed, on_top_view),
            (self.present, pressed, on_present),
            (self.orbit, pressed, on_orbit),
        ]

    # ----------------------------------------------------------------------------------
    @staticmethod
    def _notice(snap: dict) -> str:
        return f"⚠️ {snap['policy_notice']}" if snap["policy_notice"] else ""

    def forget(self) -> None:
        """Write every control again at the next refresh (after a refusal put a tab's control out of step)."""
        self._synced.clear()

    def _sync(self, key: str, value, apply: Callable[[object], None]) -> None:
        """Write ``value`` into a control once it changed in the session (not on every refresh)."""
        if self._synced.get(key, object()) != value:
            self._synced[key] = value
            apply(value)

    def refresh(self, snap: dict) -> None:
        """The controls from the session's state ``snap``."""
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
        self._refresh_overlays(snap)
