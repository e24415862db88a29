"""The playground viewer: a viser server showing a :class:`app.session.live.LiveSession` in every
browser tab, with the mouse gestures that perturb it.

Gestures on a platform or an arm link (the camera looks straight down, so a drag moves in the
table plane):

* plain drag: pull that body with the twin's force-capped spring while the policy flies;
* Shift + drag: move the platform's whole assembly rigidly (``LiveSession.set_pose``);
* Ctrl/Cmd + drag: rotate it rigidly about its centre.

A press on a body's grab pad (:data:`app.viewer.scene.bodies.GRAB_MARGIN` around it on the
table; its size on screen follows the layout) grabs it; a press off the body itself pulls at its
centre of mass. The camera stays on the top view unless the tab turned orbiting on ("Orbit the
camera"); then a drag on empty table orbits it.

Drags are kept on the table (and a moved platform wholly on it); a rigid move the physics
refuses (overlap with the other body) is skipped and the next pointer position is tried.
Gesture events are applied in arrival order by one worker thread, so viser's event loop never
waits for the simulation lock.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import queue
import threading
import time
from collections.abc import Callable

import numpy as np
import viser

from app.access.viewer_guard import ViewerGuard
from app.lessons.runner import LessonRunner
from app.session.live import LiveSession
from app.viewer.panel.common import pressed
from app.viewer.panel.gui import PlaygroundGui
from app.viewer.presentation import Presentation
from app.viewer.scene.bodies import PlaygroundScene
from app.viewer.scene.camera import canvas_aspect, clamp_platform_to_table, clamp_to_table, is_top_view
from app.viewer.scene.ghost import GhostScene
from app.viewer.scene.lab import ThrusterJets
from app.viewer.scene.manual import ManualHandle
from sim.kinematics import body_positions

log = logging.getLogger(__name__)

RENDER_RATE = 45.0
"""Scene redraws per second [Hz] (viser sends at most 60 message batches per second)."""
PANEL_RATE = 5.0
"""Readout, control and plot refreshes per second [Hz] (the class world's; a private world's is
``app.server.WORLD_PANEL_RATE``)."""
PANEL_WIDTH = 420
"""Width of the docked control panel [px]; the scene's canvas is the rest of the window."""
ASSEMBLY_OF = {"chaser": "chaser", "link1": "chaser", "link2": "chaser", "link3": "chaser", "target": "target"}
"""Which rigid assembly a Shift/Ctrl drag on a body moves."""
BODY_INDEX = {"chaser": 0, "link1": 1, "link2": 2, "link3": 3}
"""Row of each chaser-side body in :func:`sim.kinematics.body_positions`."""


class Playground:
    """A viser server on a free loopback port showing ``session`` (started by :meth:`start`).

    Browser tabs reach it through the web server's relay, which sends ``relay_key``; every
    message a tab sends is checked by :attr:`guard` (:class:`app.access.viewer_guard.ViewerGuard`).
    ``announce_roles``: tell each tab whether it steers or watches (classroom mode).
    ``present``: every new tab starts in presentation mode (:mod:`app.viewer.presentation`).
    ``first_tab_starts``: the world waits, paused at the first episode's t = 0, until the first tab
    connects (nobody opens the page on a result already over). ``port`` is the bound port. ``render_rate``: scene redraws per second; ``panel_rate``: panel refreshes per second; ``draw_unwatched``:
    redraw while no tab is connected (a private world's viewer does not: nobody would see it).
    :attr:`follow`, when set, gives the world to show instead of the session's (a spotlight).
    ``lessons``: the lesson runner its Learn tab shows (a class lesson's, see :mod:`app.lessons.classwide`);
    ``class_ladder``: the class leaderboard per rung its School tab shows (:func:`app.session.ladder.class_leaderboard`).
    """

    def __init__(
        self,
        session: LiveSession,
        *,
        relay_key: str,
        announce_roles: bool = False,
        present: bool = False,
        render_rate: float = RENDER_RATE,
        panel_rate: float = PANEL_RATE,
        draw_unwatched: bool = True,
        first_tab_starts: bool = False,
        lessons: LessonRunner | None = None,
        class_ladder: Callable[[], dict] | None = None,
    ):
        self.render_rate, self.panel_rate, self.draw_unwatched = render_rate, panel_rate, draw_unwatched
        self.follow: Callable[[], tuple[str, LiveSession] | None] | None = None
        """A callable giving the world to show instead of the session, as (its label, its session), or
        None: the scene draws its frames, the status line and the overlay its figures, naming it."""
        self.lessons = lessons or LessonRunner(session)
        """The lesson in progress, shared by the panel and the web API (default: one of its own)."""
        self.session = session
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own URL banner; serve prints one URL
            self.server = viser.ViserServer(host="127.0.0.1", port=0, label="capturelab", verbose=False)
        try:
            self.guard = ViewerGuard(self.server, relay_key, announce_roles=announce_roles)
            self.server.gui.configure_theme(
                dark_mode=True,
                show_logo=False,
                show_share_button=False,
                brand_color=(52, 118, 230),
                control_width="large",
            )
            self.server.gui.main_panel.dock_right()
            self.server.gui.main_panel.set_width(PANEL_WIDTH)
            self.scene = PlaygroundScene(self.server)
            self.ghost = GhostScene(self.server)
            self.scene.set_top_view()
            self.jets = ThrusterJets(self.server)
            self.handle = ManualHandle(self.server.scene, session)
            self.presentation = Presentation(
                self.server,
                lambda button, action: self.guard.allow_per_tab(button, pressed, action),
                default=present,
                on_layout=self.fit_top_view,
            )
            self.gui = PlaygroundGui(
                self.server,
                session,
                self.fit_top_view,
                drag_force_limit=session.drag_force_limit,
                presentation=self.presentation,
                on_orbit=self._toggle_orbit,
                lessons=self.lessons,
                allow_input=self.guard.allow_input,
                class_ladder=class_ladder,
            )
            for handle, rule in self.gui.inputs():
                self.guard.allow_input(handle, rule)
            for handle, rule, action in self.gui.per_tab_inputs():
                self.guard.allow_per_tab(handle, rule, action)
        except BaseException:
            self.server.stop()
            raise
        self._gestures: queue.Queue = queue.Queue()
        self._rigid: dict[int, dict] = {}
        self._orbiting: set[int] = set()
        """Tabs that turned orbiting on."""
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._unsubscribe = session.subscribe(self._on_event)
        self._bind_gestures()
        self._waiting_for_a_tab = first_tab_starts
        if first_tab_starts:
            session.pause()

        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(lambda client: self._orbiting.discard(client.client_id))

    def _on_connect(self, client: viser.ClientHandle) -> None:
        """A new tab: keep its camera fitted, present it if every tab presents, mark a watching tab,
        start the first episode."""
        fitted = []  # the (aspect, inset) last fitted

        @client.camera.on_update
        def _(camera) -> None:  # fit the table to the free canvas whenever its shape changes (panel, resize)
            aspect, inset = canvas_aspect(client), self.presentation.inset(client.client_id)
            moved = client.client_id not in self._orbiting and not is_top_view(client, aspect, inset)
            if moved or not fitted or abs(aspect - fitted[-1][0]) > 0.02 or inset != fitted[-1][1]:
                fitted[:] = [(aspect, inset)]
                self.fit_top_view(client)

        if self.presentation.default:
            self.presentation.enter(client)
        if not self.guard.steers(client.client_id):  # the landing page hides what this tab cannot press
            client.gui.add_html(self.gui.watching_marker())
        if self._waiting_for_a_tab:  # the first tab: the first episode starts now
            self._waiting_for_a_tab = False
            self.session.resume()

    @property
    def port(self) -> int:
        return self.server.get_port()

    # ----------------------------------------------------------------------------------
    def start(self) -> Playground:
        """Start the render and gesture threads (the session's loop is started separately)."""
        for target, name in ((self._render_loop, "capturelab-render"), (self._gesture_loop, "capturelab-gestures")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def stop(self) -> None:
        """Stop the threads and the viser server (stop the session's loop first)."""
        self._stop.set()
        self._gestures.put(None)
        for thread in self._threads:
            thread.join(5.0)
        self._unsubscribe()
        with contextlib.redirect_stdout(io.StringIO()):  # viser announces its stop on stdout
            self.server.stop()

    # ----------------------------------------------------------------------------------
    def _on_event(self, event: dict) -> None:
        if event["type"] == "step":
            self.gui.on_record(event["record"])
        elif event["type"] == "episode_end":
            self.gui.notify_episode_end(event["episode"])
        elif event["type"] == "perturbation" and event["kind"] == "release_capture":
            self.gui.notify_release()
        elif event["type"] == "perturbation" and "impulse" in event:
            body = event.get("body", "chaser")
            self.scene.show_impulse(self._centre_of(body), event["impulse"], time.monotonic())

    def fit_top_view(self, client: viser.ClientHandle) -> None:
        """Put ``client``'s camera on the top view of the part of its canvas no overlay covers."""
        self.scene.set_top_view(client, self.presentation.inset(client.client_id))

    def _toggle_orbit(self, client: viser.ClientHandle) -> None:
        """Let ``client``'s tab orbit the camera, or lock it to the top view again."""
        if client.client_id in self._orbiting:
            self._orbiting.discard(client.client_id)
            self.fit_top_view(client)
            client.add_notification("Camera locked", "The camera stays on the top view.", auto_close_seconds=4.0)
        else:
            self._orbiting.add(client.client_id)
            client.add_notification(
                "Orbiting on", "Drag empty table to orbit the camera; press again to lock it.", auto_close_seconds=4.0
            )

    def _render_loop(self) -> None:
        period, panel_every = 1.0 / self.render_rate, max(1, round(self.render_rate / self.panel_rate))
        k = 0
        next_time = time.monotonic()
        while not self._stop.is_set():
            try:
                if not self.draw_unwatched and not self.server.get_clients():
                    self._stop.wait(period)
                    continue
                replayed = self.gui.episodes.replay.scrubber.frame()
                followed = None if replayed or self.follow is None else self.follow()
                shown = followed[1] if followed else self.session  # a spotlit world's ghost and jets too
                frame = replayed or shown.frame()
                # One message batch per frame: each batch wakes viser's event loop once, the GUI's included.
                with self.server.atomic():
                    self.handle.update(frame.q)  # follows the manual guidance's own state
                    if not self.scene.unchanged(frame):  # a paused or finished world is drawn once
                        self.scene.update(frame)
                        self.ghost.update(None if replayed else shown.ghost_frame())
                        self.jets.update(None if self.gui.episodes.replay.scrubber.active else shown.jets())
                    if k % panel_every == 0:
                        self.ghost.name(self.gui.refresh(followed)["ghost"])
            except Exception:  # drawing must never take the server down
                log.exception("playground redraw failed")
            k += 1
            next_time += period
            self._stop.wait(max(0.0, next_time - time.monotonic()))
            next_time = max(next_time, time.monotonic() - period)

    # ----------------------------------------------------------------------------------
    # gestures
    def _bind_gestures(self) -> None:
        for body, nodes in self.scene.nodes.items():
            for node in nodes:
                for modifier, kind in ((None, "pull"), ("shift", "move"), ("cmd/ctrl", "rotate")):
                    node.on_drag("left", modifier=modifier)(self._gesture_handler(body, kind))

    def _gesture_handler(self, body: str, kind: str):
        async def handler(event: viser.SceneNodeDragEvent) -> None:
            self._gestures.put(
                (
                    body,
                    kind,
                    event.phase,
                    event.client,
                    event.client_id,
                    np.array(event.start_position[:2]),
                    np.array(event.end_position[:2]),
                )
            )

        return handler

    def _gesture_loop(self) -> None:
        while not self._stop.is_set():
            item = self._gestures.get()
            if item is None:
                return
            body, kind, phase, client, client_id, start, pointer = item
            try:
                if kind == "pull":
                    self._pull(body, phase, start, pointer)
                else:
                    self._rigid_gesture(ASSEMBLY_OF[body], kind, phase, client_id, start, pointer)
            except ValueError as exc:
                log.debug("gesture %s %s %s refused: %s", kind, body, phase, exc)
                if phase == "start" and client is not None:
                    client.add_notification("Not applied", str(exc), auto_close_seconds=5.0, color="red")
            except Exception:
                log.exception("gesture %s on %s failed", kind, body)

    def _pull(self, body: str, phase: str, start: np.ndarray, pointer: np.ndarray) -> None:
        if phase == "start":
            try:
                self.session.grab(body, start)
            except ValueError:  # pressed on the grab pad, off the body: pull at its centre of mass
                self.session.grab(body, self._centre_of(body))
            self.session.drag_to(clamp_to_table(pointer))
        elif phase == "update":
            self.session.drag_to(clamp_to_table(pointer))
        else:
            self.session.release_grab()

    def _centre_of(self, body: str) -> np.ndarray:
        """Centre of mass of ``body`` now (x, y) [m]."""
        frame = self.session.frame()
        if body == "target":
            return np.array(frame.target_pose[:2])
        return body_positions(frame.q[None, :])[0][BODY_INDEX[body]]

    def _rigid_gesture(
        self, assembly: str, kind: str, phase: str, client_id: int, start: np.ndarray, pointer: np.ndarray
    ) -> None:
        """Shift-drag moves, Ctrl-drag rotates the assembly, relative to the pose at drag start."""
        if phase == "start":
            snap = self.session.snapshot()[assembly]
            self._rigid[client_id] = {"pose": np.array([snap["x"], snap["y"], snap["angle"]]), "grab": start}
        state = self._rigid.get(client_id)
        if state is None:
            return
        if phase == "end":
            self._rigid.pop(client_id, None)
        x0, y0, a0 = state["pose"]
        if kind == "move":
            x, y, angle = x0 + pointer[0] - state["grab"][0], y0 + pointer[1] - state["grab"][1], a0
        else:
            before = math.atan2(state["grab"][1] - y0, state["grab"][0] - x0)
            after = math.atan2(pointer[1] - y0, pointer[0] - x0)
            x, y, angle = x0, y0, a0 + (after - before)
        x, y = clamp_platform_to_table(x, y, angle)
        try:
            self.session.set_pose(assembly, x, y, angle)
        except ValueError:
            if phase == "start":
                raise
