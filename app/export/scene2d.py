"""The playground's scene as flat 2-D pictures, for video export: the table seen from above with
its grid, the chaser base and its three arm links, the end-effector, the target with its docking
cone and port, trails of the end-effector and the port, the linear-momentum arrows, the capture
pin, and a side panel with the time, the status and the post-capture spin.

:class:`SceneRenderer` draws a :class:`app.export.frames.RecordedEpisode` frame by frame with
Pillow's ImageDraw: the table, grid and legend are drawn once; each frame copies that picture
(with the trails so far, which only grow) and draws the moving bodies over it. Colours,
the momentum-arrow scale and the shortest arrow drawn are those of the 3-D scene
(:mod:`app.viewer.scene.bodies`). Positions are in the table frame [m]; pixels have y pointing down.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from app.export.frames import RecordedEpisode
from app.session.frame import SceneFrame
from app.viewer.scene.bodies import COLOURS, MIN_ARROW_LENGTH, MOMENTUM_ARROW_SCALE
from sim import params as P
from sim.kinematics import arm_points, body_positions, docking_port
from sim.momentum import combined_centre_of_mass

DEFAULT_SIZE = (1280, 720)
"""Width and height of a frame [px]."""
MIN_SIZE = (640, 360)
"""The smallest frame [px]."""
MIN_TEXT_SCALE = 0.45
"""The panel's text is drawn at least this share of its 1280x720 size (smaller is not legible)."""
PANEL_SHARE = 0.2
"""The side panel takes at least this share of the frame width."""
PANEL_TEXT_WIDTH = 256
"""Width of the panel's widest text at the 1280x720 font sizes [px]; narrower panels get smaller text."""
BACKGROUND = (12, 14, 19)
"""Around the table and behind the panel."""
PANEL_TEXT = (226, 230, 236)
PANEL_DIM = (140, 150, 166)
HEADING = (160, 200, 255)
"""The stripe along the chaser's body +x (its attitude)."""
CONE_MOUNT = (170, 170, 170)
STATUS_COLOURS = {
    "approaching": PANEL_TEXT,
    "mid_way": COLOURS["edge"],
    "captured": COLOURS["port"],
    "collided": COLOURS["target"],
    "off_table": COLOURS["target"],
    "timeout": PANEL_DIM,
}
"""Colour of each status word in the panel."""

# Sizes in the table frame [m], as in the 3-D scene.
GRID_CELL, GRID_SECTION = 0.1, 0.5
EDGE_WIDTH = 0.02
LINK_WIDTH = 0.028
JOINT_RADIUS = 0.02
END_EFFECTOR_RADIUS = 0.018
PORT_RADIUS = 0.014
PIN_RADIUS = 0.03
TRAIL_WIDTH = 0.008
CONE_WIDTH = 0.012
RING_WIDTH = 0.004
COM_ARM, COM_RADIUS = 0.05, 0.012
ARROW_SHAFT, ARROW_HEAD_RADIUS, ARROW_HEAD_LENGTH = 0.016, 0.022, 0.045


def rectangle(centre, size) -> np.ndarray:
    """An axis-aligned rectangle's corners (4, 2) [m] from its centre (2,) and size (2,) [m]."""
    (cx, cy), (hx, hy) = centre, (size[0] / 2, size[1] / 2)
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


SQUARE = rectangle((0.0, 0.0), (P.PLATFORM_SIDE, P.PLATFORM_SIDE))
"""A platform's corners in its body frame [m], shape (4, 2)."""
STRIPE = rectangle((0.25 * P.PLATFORM_SIDE, 0.0), (0.42 * P.PLATFORM_SIDE, 0.02))
"""The heading stripe along the chaser's body +x, in its body frame [m]."""
CONE = np.array([P.DOCKING_CONE_CORNERS[0], P.DOCKING_PORT, P.DOCKING_CONE_CORNERS[1]])
MOUNT = np.array(
    [
        [P.DOCKING_CONE_CORNERS[0][0], P.PLATFORM_HALF_SIDE],
        P.DOCKING_CONE_CORNERS[0],
        P.DOCKING_CONE_CORNERS[1],
        [P.DOCKING_CONE_CORNERS[1][0], P.PLATFORM_HALF_SIDE],
    ]
)
"""The docking cone's walls and the struts holding it, in the target body frame [m]."""


def posed(pose: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Body-frame points ``local`` (K, 2) placed at poses (F, 3) = (x, y, angle): (F, K, 2) [m]."""
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    x = pose[:, None, 0] + c * local[:, 0] - s * local[:, 1]
    y = pose[:, None, 1] + s * local[:, 0] + c * local[:, 1]
    return np.stack([x, y], axis=-1)


def degrees_per_second(rate: float | None) -> str:
    """A spin [rad/s] as signed degrees per second for the panel, or a dash."""
    return "—" if rate is None or not math.isfinite(rate) else f"{math.degrees(rate):+.2f} °/s"


class SceneRenderer:
    """Draws recorded episodes into RGB frames of ``width`` x ``height`` pixels.

    The table fills the left of the frame at ``scale`` pixels per metre; the panel is on the right.
    """

    def __init__(self, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]):
        if not (isinstance(width, int) and isinstance(height, int)) or width < MIN_SIZE[0] or height < MIN_SIZE[1]:
            raise ValueError(f"frame size {width!r}x{height!r} px is smaller than {MIN_SIZE[0]}x{MIN_SIZE[1]}")
        self.width, self.height = width, height
        margin = round(0.03 * height)
        self.scale = min((height - 2 * margin) / P.TABLE_Y, (width * (1 - PANEL_SHARE) - 2 * margin) / P.TABLE_X)
        """Pixels per metre."""
        self.origin = (margin, (height - P.TABLE_Y * self.scale) / 2)
        """Pixel of the table's corner (0, TABLE_Y)."""
        self.panel_x = round(2 * margin + P.TABLE_X * self.scale)
        unit = min(height / 720, (width - self.panel_x - margin) / PANEL_TEXT_WIDTH)
        if unit < MIN_TEXT_SCALE:
            raise ValueError(
                f"frame size {width}x{height} px leaves the readout panel too narrow; "
                f"use a wider frame, e.g. {2 * round(height * 8 / 9)}x{height}"
            )
        self.fonts = {
            "title": ImageFont.load_default(size=round(22 * unit)),
            "time": ImageFont.load_default(size=round(40 * unit)),
            "text": ImageFont.load_default(size=round(19 * unit)),
            "small": ImageFont.load_default(size=round(15 * unit)),
        }
        self.line = round(27 * unit)
        """Line spacing of the panel text [px]."""
        self._background = self._draw_background()

    # ------------------------------------------------------------------ geometry
    def to_pixels(self, points) -> np.ndarray:
        """Table-frame points (..., 2) [m] as pixel coordinates (..., 2) (x right, y down)."""
        p = np.asarray(points, dtype=float)
        return np.stack(
            [self.origin[0] + p[..., 0] * self.scale, self.origin[1] + (P.TABLE_Y - p[..., 1]) * self.scale], -1
        )

    def _px(self, metres: float) -> int:
        """A length [m] in whole pixels, at least one."""
        return max(1, round(metres * self.scale))

    def _geometry(self, episode: RecordedEpisode) -> dict[str, np.ndarray]:
        """Every drawn point of every frame, in pixels, computed for all frames at once."""
        a = episode.arrays()
        q, tp = a["q"], a["target_pose"]
        arm = arm_points(q)
        bodies = body_positions(q)
        chaser_com = (P.BODY_MASSES[:, None] * bodies).sum(1) / P.BODY_MASSES.sum()
        com = combined_centre_of_mass(q, tp)
        momentum = {k: np.stack([f.linear_momentum[k] for f in episode.frames]) for k in ("chaser", "target", "total")}
        starts = {"chaser": chaser_com, "target": tp[:, :2], "total": com}
        g = {
            "chaser": posed(q[:, :3], SQUARE),
            "chaser_centre": q[:, :2],
            "stripe": posed(q[:, :3], STRIPE),
            "arm": np.stack([arm[k] for k in ("shoulder", "elbow", "wrist", "end_effector")], axis=1),
            "target": posed(tp, SQUARE),
            "cone": posed(tp, CONE),
            "mount": posed(tp, MOUNT),
            "port": docking_port(tp),
            "com": com,
        }
        g = {k: self.to_pixels(v) for k, v in g.items()}
        for k, start in starts.items():
            vector = MOMENTUM_ARROW_SCALE * momentum[k]
            shown = np.isfinite(vector).all(-1) & (np.linalg.norm(vector, axis=-1) >= MIN_ARROW_LENGTH)
            g[f"p_{k}"] = np.where(shown[:, None, None], self.to_pixels(np.stack([start, start + vector], 1)), np.nan)
        return g

    # ------------------------------------------------------------------ drawing
    def _draw_background(self) -> Image.Image:
        image = Image.new("RGB", (self.width, self.height), BACKGROUND)
        d = ImageDraw.Draw(image)
        (x0, y1), (x1, y0) = self.to_pixels([[0.0, 0.0], [P.TABLE_X, P.TABLE_Y]])
        d.rectangle([x0, y0, x1, y1], fill=COLOURS["table"])
        for step, colour in ((GRID_CELL, COLOURS["grid_cell"]), (GRID_SECTION, COLOURS["grid_section"])):
            for x in np.arange(step, P.TABLE_X - 1e-9, step):
                px = round(self.to_pixels([x, 0.0])[0])
                d.line([(px, y0), (px, y1)], fill=colour)
            for y in np.arange(step, P.TABLE_Y - 1e-9, step):
                py = round(self.to_pixels([0.0, y])[1])
                d.line([(x0, py), (x1, py)], fill=colour)
        half = self._px(EDGE_WIDTH) / 2
        d.rectangle([x0 - half, y0 - half, x1 + half, y1 + half], outline=COLOURS["edge"], width=self._px(EDGE_WIDTH))
        self._draw_legend(d)
        return image

    def _draw_legend(self, d: ImageDraw.ImageDraw) -> None:
        x, line, f = self.panel_x, self.line, self.fonts["small"]
        y = self.height - 9.5 * line
        swatch = round(0.55 * line)
        entries = [
            ("box", COLOURS["chaser"], "chaser"),
            ("box", COLOURS["target"], "target"),
            ("line", COLOURS["ee_trail"], "end-effector trail"),
            ("line", COLOURS["port_trail"], "docking-port trail"),
            ("arrow", COLOURS["p_chaser"], "momentum of chaser"),
            ("arrow", COLOURS["p_target"], "momentum of target"),
            ("arrow", COLOURS["p_total"], f"total ({MOMENTUM_ARROW_SCALE:g} m per kg·m/s)"),
            ("dot", COLOURS["pin"], "capture pin"),
        ]
        d.text((x, y), f"grid {GRID_CELL:g} m, table {P.TABLE_X:g} m x {P.TABLE_Y:g} m", font=f, fill=PANEL_DIM)
        for i, (kind, colour, label) in enumerate(entries, start=1):
            yc = y + i * line + swatch / 2
            if kind == "box":
                d.rectangle([x, yc - swatch / 2, x + swatch, yc + swatch / 2], fill=colour)
            elif kind == "dot":
                d.ellipse([x, yc - swatch / 2, x + swatch, yc + swatch / 2], fill=colour)
            else:
                d.line([(x, yc), (x + swatch, yc)], fill=colour, width=max(2, swatch // 5))
                if kind == "arrow":
                    d.polygon(
                        [(x + swatch, yc - swatch / 3), (x + swatch * 1.4, yc), (x + swatch, yc + swatch / 3)],
                        fill=colour,
                    )
            d.text((x + 1.8 * swatch, yc), label, font=f, fill=PANEL_TEXT, anchor="lm")

    def _arrow(self, d: ImageDraw.ImageDraw, points: np.ndarray, colour) -> None:
        if not np.isfinite(points).all():
            return
        start, tip = points
        direction = tip - start
        length = float(np.hypot(*direction))
        if length < 1:
            return
        u = direction / length
        n = np.array([-u[1], u[0]])
        head = min(ARROW_HEAD_LENGTH * self.scale, 0.6 * length)
        base = tip - u * head
        d.line([tuple(start), tuple(base)], fill=colour, width=self._px(ARROW_SHAFT))
        r = ARROW_HEAD_RADIUS * self.scale
        d.polygon([tuple(tip), tuple(base + n * r), tuple(base - n * r)], fill=colour)

    def _disc(self, d: ImageDraw.ImageDraw, centre, radius_m: float, fill=None, outline=None, width: int = 1) -> None:
        r = radius_m * self.scale
        d.ellipse([centre[0] - r, centre[1] - r, centre[0] + r, centre[1] + r], fill=fill, outline=outline, width=width)

    def _draw_bodies(self, d: ImageDraw.ImageDraw, g: dict[str, np.ndarray], i: int, captured: bool) -> None:
        port = g["port"][i]
        self._disc(d, port, P.MIDWAY_RADIUS, outline=COLOURS["midway_ring"], width=self._px(RING_WIDTH))
        d.polygon([tuple(p) for p in g["target"][i]], fill=COLOURS["target"])
        d.line([tuple(p) for p in g["mount"][i]], fill=CONE_MOUNT, width=self._px(RING_WIDTH * 1.5))
        d.line([tuple(p) for p in g["cone"][i]], fill=COLOURS["cone"], width=self._px(CONE_WIDTH), joint="curve")
        self._disc(d, port, P.DOCKING_RADIUS, outline=COLOURS["capture_ring"], width=self._px(RING_WIDTH))
        self._disc(d, port, PORT_RADIUS, fill=COLOURS["port"])

        arm = g["arm"][i]
        # The shoulder is SHOULDER_DISTANCE from the base's centre, outside its square: a mount joins them.
        d.line([tuple(g["chaser_centre"][i]), tuple(arm[0])], fill=COLOURS["joint"], width=self._px(LINK_WIDTH))
        d.polygon([tuple(p) for p in g["chaser"][i]], fill=COLOURS["chaser"])
        d.polygon([tuple(p) for p in g["stripe"][i]], fill=HEADING)
        d.line([tuple(p) for p in arm], fill=COLOURS["arm"], width=self._px(LINK_WIDTH), joint="curve")
        for joint in arm[:-1]:
            self._disc(d, joint, JOINT_RADIUS, fill=COLOURS["joint"])
        self._disc(d, arm[-1], END_EFFECTOR_RADIUS, fill=COLOURS["end_effector"])
        if captured:
            self._disc(d, arm[-1], PIN_RADIUS, fill=COLOURS["pin"])

        cx, cy = g["com"][i]
        arm_px = COM_ARM * self.scale
        width = self._px(RING_WIDTH * 1.5)
        d.line([(cx - arm_px, cy), (cx + arm_px, cy)], fill=COLOURS["com"], width=width)
        d.line([(cx, cy - arm_px), (cx, cy + arm_px)], fill=COLOURS["com"], width=width)
        self._disc(d, (cx, cy), COM_RADIUS, fill=COLOURS["com"])
        for key in ("chaser", "target", "total"):
            self._arrow(d, g[f"p_{key}"][i], COLOURS[f"p_{key}"])

    def _draw_panel(self, d: ImageDraw.ImageDraw, episode: RecordedEpisode, frame: SceneFrame, speed: float) -> None:
        x, line, fonts = self.panel_x, self.line, self.fonts
        y = round(0.03 * self.height)
        d.text((x, y), "capturelab", font=fonts["title"], fill=PANEL_DIM)
        y += 1.2 * line
        d.text((x, y), f"{episode.policy} · {episode.start} · {episode.sim}", font=fonts["text"], fill=PANEL_TEXT)
        y += 1.4 * line
        d.text((x, y), f"t = {frame.time:.2f} s", font=fonts["time"], fill=PANEL_TEXT)
        y += 1.9 * line
        pace = "real time" if math.isclose(speed, 1.0) else f"{speed:g} x real time"
        d.text((x, y), pace, font=fonts["small"], fill=PANEL_DIM)
        y += 1.4 * line
        d.text(
            (x, y),
            frame.status.replace("_", " "),
            font=fonts["time"],
            fill=STATUS_COLOURS.get(frame.status, PANEL_TEXT),
        )
        y += 2.1 * line
        rows = [("target spin", degrees_per_second(float(frame.target_vel[2])))]
        if frame.captured:
            measured = frame.measured_spin if frame.measured_spin is not None else frame.combined_spin
            rows += [
                ("post-capture spin", degrees_per_second(measured)),
                ("h / I at capture", degrees_per_second(episode.capture_spin)),
            ]
        else:
            rows += [("spin if captured now", degrees_per_second(frame.combined_spin))]
        for label, value in rows:
            d.text((x, y), label, font=fonts["small"], fill=PANEL_DIM)
            d.text((x, y + 0.7 * line), value, font=fonts["text"], fill=PANEL_TEXT)
            y += 1.7 * line

    def render(self, episode: RecordedEpisode, speed: float = 1.0) -> Iterator[np.ndarray]:
        """The frames of ``episode`` as (height, width, 3) uint8 RGB arrays, one per recorded frame;
        ``speed`` (simulated seconds per video second) is shown in the panel."""
        g = self._geometry(episode)
        trails = self._background.copy()
        trail_draw = ImageDraw.Draw(trails)
        trail_width = self._px(TRAIL_WIDTH)
        tracks = ((g["port"], COLOURS["port_trail"]), (g["arm"][:, -1], COLOURS["ee_trail"]))
        for i, frame in enumerate(episode.frames):
            if i:
                for points, colour in tracks:
                    trail_draw.line([tuple(points[i - 1]), tuple(points[i])], fill=colour, width=trail_width)
            image = trails.copy()
            d = ImageDraw.Draw(image)
            self._draw_bodies(d, g, i, frame.captured)
            self._draw_panel(d, episode, frame, speed)
            yield np.asarray(image)

    def palette(self) -> list[tuple[int, int, int]]:
        """The colours the frames are drawn in (for a GIF's 256-colour palette)."""
        named = [BACKGROUND, PANEL_TEXT, PANEL_DIM, HEADING, CONE_MOUNT, *COLOURS.values(), *STATUS_COLOURS.values()]
        return list(dict.fromkeys(tuple(int(c) for c in colour) for colour in named))
