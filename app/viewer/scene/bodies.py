"""The playground's 3-D scene in viser: the table seen from above, the chaser with its arm,
the target with its docking cone, trails, the combined centre of mass, momentum arrows,
the capture pin and the drag-force arrow.

Everything is drawn from a :class:`app.session.frame.SceneFrame` (the physical state at one instant), so
the scene knows nothing about how that state was produced. Positions are in the table
frame [m]; the scene's z axis only layers things for the top-down camera.
"""

from __future__ import annotations

import math
import time

import numpy as np
import viser

from app.session.frame import SceneFrame
from app.viewer.scene.camera import CAMERA_FOV, DEFAULT_ASPECT, TABLE_CENTRE, canvas_aspect, top_view_pose
from app.viewer.scene.trail import Trail, circle_segments, polyline_segments
from app.viewer.scene.updates import set_points, set_position, set_wxyz
from sim import params as P
from sim.kinematics import body_positions, docking_port, end_effector
from sim.momentum import combined_centre_of_mass

GRID_CELL = 0.1
"""Side of the table grid's small squares [m]."""
GRID_SECTION = 0.5
"""Side of the table grid's large squares [m]."""
MOMENTUM_ARROW_SCALE = 1.0
"""Length of a linear-momentum arrow per unit momentum [m per kg m/s]."""
MIN_ARROW_LENGTH = 0.01
"""Arrows shorter than this [m] are hidden (a zero vector has no direction)."""
GRAB_MARGIN = 0.09
"""Width of the invisible grab pad around each platform and arm link [m]: a press that
close to a body grabs it."""
IMPULSE_FADE_S = 2.5
"""Wall time a push's impulse arrow takes to fade out [s]."""
PUSH_ARROW_LENGTH = 0.5
"""Length of the arrow the paper's push (experiment 1) draws [m]."""
IMPULSE_ARROW_SCALE = PUSH_ARROW_LENGTH / float(np.linalg.norm(P.CHASER_MASS * P.PUSH_DELTA_V))
"""Length of an impulse arrow per unit impulse [m per N s]."""

SHOULDER_LOCAL = (P.SHOULDER_DISTANCE * math.cos(P.SHOULDER_ANGLE), P.SHOULDER_DISTANCE * math.sin(P.SHOULDER_ANGLE))
"""The shoulder in the base frame [m]."""
JOINT_ZERO_TURNS = np.array([math.pi / 2, 0.0, 0.0])
"""Turn of each link relative to its parent at q_i = 0 [rad] (the arm points along base +y)."""
PLATFORM_HEIGHT = 0.05
LINK_WIDTH = 0.028
"""Drawn width of an arm link [m]."""
ARM_Z = PLATFORM_HEIGHT + 0.02
MARKER_Z = PLATFORM_HEIGHT + 0.05
ARROW_Z = PLATFORM_HEIGHT + 0.08

COLOURS = {
    "table": (22, 26, 34),
    "grid_cell": (44, 52, 66),
    "grid_section": (84, 98, 122),
    "edge": (240, 196, 60),
    "chaser": (52, 118, 230),
    "target": (214, 72, 72),
    "arm": (226, 230, 236),
    "joint": (70, 76, 88),
    "end_effector": (255, 204, 51),
    "port": (72, 214, 120),
    "cone": (250, 250, 250),
    "ee_trail": (200, 160, 40),
    "port_trail": (50, 150, 90),
    "com": (250, 250, 250),
    "p_chaser": (96, 196, 255),
    "p_target": (255, 150, 120),
    "p_total": (245, 245, 245),
    "pin": (255, 72, 200),
    "drag": (255, 140, 0),
    "impulse": (255, 236, 80),
    "capture_ring": (72, 214, 120),
    "midway_ring": (110, 130, 150),
}
"""Scene colours (RGB 0-255); the GUI legend names them."""
LEGEND = (
    ("grid_cell", f"table grid, {GRID_CELL:g} m squares"),
    ("chaser", "chaser base"),
    ("arm", "arm links"),
    ("end_effector", "end-effector (and its trail)"),
    ("target", "target"),
    ("port", f"docking port (and its trail); the small ring is the {100 * P.DOCKING_RADIUS:g} cm capture radius"),
    ("com", "combined centre of mass"),
    ("p_chaser", "linear momentum of the chaser"),
    ("p_target", "linear momentum of the target"),
    ("p_total", "total linear momentum (from the COM)"),
    ("pin", "the pin joint, once captured"),
    ("drag", "the spring force of a drag"),
    ("impulse", "a push or an impulse (fades out)"),
)
"""What each colour of the scene shows (the panel's legend, the replay page's)."""


def yaw_quaternion(angle: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by ``angle`` [rad] about +z."""
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


class Bodies:
    """The chaser (base, arm links, end-effector) and the target (body, docking port) as a
    kinematic tree under ``root``, drawn at ``opacity``; the live scene and the ghost both use it.

    Each arm joint frame turns by its joint angle under its parent, so posing a frame costs five
    small messages (two platform poses and three joint turns) however many parts hang on it.
    ``shapes`` maps "chaser", "link1".."link3" and "target" to their drawn boxes.
    """

    def __init__(self, scene: viser.SceneApi, root: str = "", opacity: float = 1.0):
        def platform(name: str) -> viser.FrameHandle:
            frame = scene.add_frame(f"{root}/{name}", show_axes=False)
            self.shapes[name] = scene.add_box(
                f"{root}/{name}/body",
                color=COLOURS[name],
                dimensions=(P.PLATFORM_SIDE, P.PLATFORM_SIDE, PLATFORM_HEIGHT),
                position=(0, 0, PLATFORM_HEIGHT / 2),
                opacity=opacity,
            )
            return frame

        self.shapes: dict[str, viser.SceneNodeHandle] = {}
        self.chaser = platform("chaser")
        self.joints: list[viser.FrameHandle] = []
        """The joint frames (shoulder first); link i and what follows hang under joint i."""
        parent, origin = f"{root}/chaser", (*SHOULDER_LOCAL, ARM_Z)
        for i, length in enumerate(P.LINK_LENGTH, start=1):
            name = f"{parent}/joint{i}"
            self.joints.append(scene.add_frame(name, show_axes=False, position=origin))
            self.shapes[f"link{i}"] = scene.add_box(
                f"{name}/link{i}",
                color=COLOURS["arm"],
                dimensions=(float(length), LINK_WIDTH, 0.02),
                position=(length / 2, 0, 0),
                opacity=opacity,
            )
            parent, origin = name, (float(length), 0.0, 0.0)
        scene.add_icosphere(
            f"{parent}/end_effector",
            radius=0.018,
            color=COLOURS["end_effector"],
            position=(origin[0], 0.0, 0.01),
            opacity=opacity,
        )
        self.target = platform("target")
        scene.add_icosphere(
            f"{root}/target/port",
            radius=0.014,
            color=COLOURS["port"],
            position=(*P.DOCKING_PORT, PLATFORM_HEIGHT + 0.01),
            opacity=opacity,
        )

    def pose(self, q: np.ndarray, target_pose: np.ndarray) -> None:
        """Place the bodies: ``q`` (6,) chaser [x, y, theta, q1, q2, q3] [m, rad], ``target_pose``
        (3,) [x, y, theta] [m, rad] (inside the caller's ``server.atomic()``)."""
        set_position(self.chaser, (q[0], q[1], 0.0))
        set_wxyz(self.chaser, yaw_quaternion(q[2]))
        for joint, turn in zip(self.joints, np.asarray(q[3:6]) + JOINT_ZERO_TURNS, strict=True):
            set_wxyz(joint, yaw_quaternion(turn))
        set_position(self.target, (target_pose[0], target_pose[1], 0.0))
        set_wxyz(self.target, yaw_quaternion(target_pose[2]))


class PlaygroundScene:
    """Builds the scene once on ``server.scene`` and redraws it from frames.

    ``nodes`` maps each body name of :data:`sim.twin.scene.BODY_NAMES` to its clickable scene
    nodes (the body and its grab pad), so the viewer can attach drag gestures to them.
    """

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.scene = server.scene
        self.nodes: dict[str, list[viser.SceneNodeHandle]] = {}
        self._episode_id: int | None = None
        self._impulse: tuple[float, np.ndarray, np.ndarray] | None = None
        """(wall time, start (2,) [m], arrow (2,) [m]) of the last impulse still fading."""
        self._drawn: tuple | None = None
        """What the last :meth:`update` drew (:meth:`_key` of its frame)."""
        self._build()

    @staticmethod
    def _key(frame: SceneFrame) -> tuple:
        return (
            frame.episode_id,
            frame.time,
            frame.status,
            frame.captured,
            frame.q.tobytes(),
            frame.target_pose.tobytes(),
            frame.drag is None,
        )

    def unchanged(self, frame: SceneFrame) -> bool:
        """Whether drawing ``frame`` would send nothing new: the instant last drawn (the same
        episode, time, poses and status), no drag going on, no impulse arrow fading and every
        trail point sent; a paused or finished world's scene then costs nothing to keep."""
        return (
            frame.drag is None
            and self._impulse is None
            and self.ee_trail.sent
            and self.port_trail.sent
            and self._key(frame) == self._drawn
        )

    # ----------------------------------------------------------------------------------
    def _build(self) -> None:
        s = self.scene
        s.set_up_direction("+z")
        s.world_axes.visible = False
        s.configure_environment_map(None)
        s.configure_default_lights(enabled=True, cast_shadow=False)
        self._add_table()
        self._add_trails()
        self.bodies = Bodies(s)
        self._add_chaser()
        self._add_target()
        self._add_markers()
        self._add_arrows()

    def _add_table(self) -> None:
        """The table top, its grid and its edges."""
        s = self.scene
        cx, cy = TABLE_CENTRE
        s.add_box(
            "/table/top", color=COLOURS["table"], dimensions=(P.TABLE_X, P.TABLE_Y, 0.02), position=(cx, cy, -0.011)
        )
        s.add_grid(
            "/table/grid",
            width=P.TABLE_X,
            height=P.TABLE_Y,
            plane="xy",
            cell_size=GRID_CELL,
            section_size=GRID_SECTION,
            cell_color=COLOURS["grid_cell"],
            section_color=COLOURS["grid_section"],
            position=(cx, cy, 0.0005),
            shadow_opacity=0.0,
            fade_distance=1000.0,
        )
        corners = np.array([[0, 0], [P.TABLE_X, 0], [P.TABLE_X, P.TABLE_Y], [0, P.TABLE_Y], [0, 0]], dtype=float)
        s.add_line_segments("/table/edges", polyline_segments(corners, 0.002), COLOURS["edge"], thickness=0.02)

    def _add_trails(self) -> None:
        """The end-effector's and the docking port's trails."""
        s = self.scene
        self.ee_trail = Trail(
            s.add_line_segments(
                "/trails/end_effector", polyline_segments(np.zeros((0, 2)), 0.003), COLOURS["ee_trail"], thickness=0.008
            ),
            0.003,
        )
        self.port_trail = Trail(
            s.add_line_segments(
                "/trails/port", polyline_segments(np.zeros((0, 2)), 0.002), COLOURS["port_trail"], thickness=0.008
            ),
            0.002,
        )

    def _add_chaser(self) -> None:
        """The chaser's heading stripe, joint pins and the grab pads of its base and links."""
        s, side = self.scene, P.PLATFORM_SIDE
        pad = side + 2 * GRAB_MARGIN
        self.nodes["chaser"] = [
            self.bodies.shapes["chaser"],
            self._grab_pad("/chaser/grab_pad", (pad, pad), (0.0, 0.0)),
        ]
        # A stripe along body +x shows the base's attitude.
        s.add_box(
            "/chaser/heading",
            color=(160, 200, 255),
            dimensions=(side * 0.42, 0.02, 0.004),
            position=(side * 0.25, 0, PLATFORM_HEIGHT + 0.002),
        )
        for i, (joint, length) in enumerate(zip(self.bodies.joints, P.LINK_LENGTH, strict=True), start=1):
            s.add_cylinder(
                f"{joint.name}/pin", radius=0.02, height=0.024, color=COLOURS["joint"], position=(0, 0, 0.002)
            )
            self.nodes[f"link{i}"] = [
                self.bodies.shapes[f"link{i}"],
                self._grab_pad(
                    f"{joint.name}/grab_pad",
                    (float(length), LINK_WIDTH + 2 * GRAB_MARGIN),
                    (length / 2, 0.0),
                    0.004 - ARM_Z,
                ),
            ]

    def _add_target(self) -> None:
        """The target's grab pad, its docking cone and mount, the capture and mid-way rings."""
        s = self.scene
        pad = P.PLATFORM_SIDE + 2 * GRAB_MARGIN
        self.nodes["target"] = [
            self.bodies.shapes["target"],
            self._grab_pad("/target/grab_pad", (pad, pad), (0.0, 0.0)),
        ]
        cone = np.array([P.DOCKING_CONE_CORNERS[0], P.DOCKING_PORT, P.DOCKING_CONE_CORNERS[1]])
        s.add_line_segments(
            "/target/cone", polyline_segments(cone, PLATFORM_HEIGHT + 0.004), COLOURS["cone"], thickness=0.012
        )
        mouth = np.array(
            [
                [P.DOCKING_CONE_CORNERS[0][0], P.PLATFORM_HALF_SIDE],
                P.DOCKING_CONE_CORNERS[0],
                P.DOCKING_CONE_CORNERS[1],
                [P.DOCKING_CONE_CORNERS[1][0], P.PLATFORM_HALF_SIDE],
            ]
        )
        s.add_line_segments(
            "/target/cone_mount", polyline_segments(mouth, PLATFORM_HEIGHT + 0.004), (170, 170, 170), thickness=0.006
        )
        s.add_line_segments(
            "/target/capture_ring",
            circle_segments(P.DOCKING_RADIUS, P.DOCKING_PORT, PLATFORM_HEIGHT + 0.006),
            COLOURS["capture_ring"],
            thickness=0.004,
        )
        s.add_line_segments(
            "/target/midway_ring",
            circle_segments(P.MIDWAY_RADIUS, P.DOCKING_PORT, 0.004, 64),
            COLOURS["midway_ring"],
            thickness=0.004,
        )

    def _add_markers(self) -> None:
        """The combined centre of mass and the capture pin."""
        s = self.scene
        self.com = s.add_frame("/com", show_axes=False, position=(0, 0, MARKER_Z))
        s.add_icosphere("/com/dot", radius=0.022, color=COLOURS["com"])
        s.add_line_segments(
            "/com/cross",
            np.array([[[-0.05, 0, 0], [0.05, 0, 0]], [[0, -0.05, 0], [0, 0.05, 0]]]),
            COLOURS["com"],
            thickness=0.006,
        )
        self.pin = s.add_cylinder(
            "/pin", radius=0.03, height=0.02, color=COLOURS["pin"], position=(0, 0, MARKER_Z + 0.01), visible=False
        )

    def _add_arrows(self) -> None:
        """The momentum arrows, the impulse arrow and the drag-force arrow (hidden until drawn)."""

        def arrows(name: str, colour: str, shaft: float, head: float, head_length: float) -> viser.ArrowsHandle:
            return self.scene.add_arrows(
                name,
                np.zeros((1, 2, 3)),
                COLOURS[colour],
                shaft_radius=shaft,
                head_radius=head,
                head_length=head_length,
                visible=False,
            )

        self.momentum = {
            key: arrows(f"/momentum/{key}", f"p_{key}", 0.008, 0.022, 0.045) for key in ("chaser", "target", "total")
        }
        self.impulse_arrow = arrows("/impulse", "impulse", 0.014, 0.04, 0.07)
        self.drag_arrow = arrows("/drag_force", "drag", 0.01, 0.028, 0.05)

    def _grab_pad(self, name: str, size: tuple[float, float], centre: tuple[float, float], z: float = 0.004):
        """An invisible, clickable slab of ``size`` [m] around a body, centred at ``centre``, ``z``
        [m] in its frame (just above the table)."""
        return self.scene.add_box(
            name, color=(255, 255, 255), dimensions=(*size, 0.004), position=(*centre, z), opacity=0.0
        )

    def show_impulse(self, start, impulse, now: float) -> None:
        """Mark an impulse (2,) [N s] applied at ``start`` (2,) [m] with an arrow that fades out
        over :data:`IMPULSE_FADE_S` of wall time from ``now`` [s, monotonic]."""
        self._impulse = (now, np.asarray(start, dtype=float)[:2], IMPULSE_ARROW_SCALE * np.asarray(impulse)[:2])

    def _draw_impulse(self, now: float) -> None:
        if self._impulse is None:
            return
        born, start, vector = self._impulse
        fade = 1.0 - (now - born) / IMPULSE_FADE_S
        if fade <= 0.0:
            self._impulse = None
            self.impulse_arrow.visible = False
            return
        table, colour = np.array(COLOURS["table"]), np.array(COLOURS["impulse"])
        self.impulse_arrow.colors = np.round(table + fade * (colour - table)).astype(np.uint8)[None, :]
        self._arrow(self.impulse_arrow, start, vector, ARROW_Z + 0.02)

    # ----------------------------------------------------------------------------------
    def set_top_view(self, client: viser.ClientHandle | None = None, inset: float = 0.0) -> None:
        """Point ``client``'s camera (or every new client's initial camera) straight down at the
        table, high enough that the whole table fits the part of that client's canvas right of
        the left ``inset`` (a share of the canvas's width an overlay covers), centred there."""
        aspect = DEFAULT_ASPECT if client is None else canvas_aspect(client)
        x, y, height = top_view_pose(aspect, inset)
        cam = self.server.initial_camera if client is None else client.camera
        cam.position = (x, y - 0.001, height)
        cam.look_at = (x, y, 0.0)
        if client is None:
            cam.up = (0.0, 1.0, 0.0)
        else:
            cam.up_direction = (0.0, 1.0, 0.0)
        cam.fov = CAMERA_FOV

    @staticmethod
    def _arrow(handle: viser.ArrowsHandle, start: np.ndarray, vector: np.ndarray, z: float) -> None:
        length = math.hypot(float(vector[0]), float(vector[1]))  # not np.linalg.norm: ~20x dearer on a 2-vector
        if not math.isfinite(length) or length < MIN_ARROW_LENGTH:
            handle.visible = False
            return
        set_points(handle, np.array([[[start[0], start[1], z], [start[0] + vector[0], start[1] + vector[1], z]]]))
        handle.visible = True

    def update(self, frame: SceneFrame, now: float | None = None) -> None:
        """Redraw every moving node from ``frame`` (one atomic message batch); ``now`` [s] is the
        clock the trails are thinned by (default: wall time; a recording passes its own)."""
        q = frame.q[None, :]
        target_pose = frame.target_pose[None, :]
        ee = end_effector(q)[0]
        port = docking_port(target_pose)[0]
        com = combined_centre_of_mass(q, target_pose)[0]
        bodies = body_positions(q)[0]
        chaser_com = (P.BODY_MASSES[:, None] * bodies).sum(0) / P.BODY_MASSES.sum()
        self._drawn = self._key(frame)
        with self.server.atomic():
            if frame.episode_id != self._episode_id:
                self._episode_id = frame.episode_id
                self.ee_trail.clear()
                self.port_trail.clear()
            self.bodies.pose(frame.q, frame.target_pose)
            set_position(self.com, (com[0], com[1], MARKER_Z))
            self.pin.visible = frame.captured
            if frame.captured:
                set_position(self.pin, (ee[0], ee[1], MARKER_Z + 0.01))
            starts = {"chaser": chaser_com, "target": frame.target_pose[:2], "total": com}
            for key, handle in self.momentum.items():
                self._arrow(handle, starts[key], MOMENTUM_ARROW_SCALE * frame.linear_momentum[key], ARROW_Z)
            if frame.drag is None:
                self.drag_arrow.visible = False
            else:
                anchor, pointer = frame.drag
                self._arrow(self.drag_arrow, anchor, pointer - anchor, ARROW_Z + 0.01)
            now = time.monotonic() if now is None else now
            self._draw_impulse(now)
            self.ee_trail.add(ee, frame.time, now)
            self.port_trail.add(port, frame.time, now)
