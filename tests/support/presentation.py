"""Measuring what a class sees in a tab: the scene canvas's share of the window, the size of
every visible text, the heads-up overlay's text, the pixel size of scene parts, where the
table lies against the canvas, the overlay and the notifications."""

from __future__ import annotations

import math

from app.viewer.scene.bodies import LINK_WIDTH
from sim import params as P

from .browser import node_screen_point

JS_LAYOUT = """() => {
  const canvas = window.__viserMutable.canvas.getBoundingClientRect();
  const texts = [];
  for (const el of document.querySelectorAll('body *')) {
    const own = [...el.childNodes].some(n => n.nodeType === 3 && n.textContent.trim());
    const r = el.getBoundingClientRect();
    const style = getComputedStyle(el);
    if (!own || r.width === 0 || r.height === 0 || style.visibility === 'hidden') continue;
    if (r.right < 0 || r.bottom < 0 || r.left > innerWidth || r.top > innerHeight) continue;
    texts.push([el.textContent.trim().slice(0, 40), parseFloat(style.fontSize), style.color]);
  }
  const hud = document.querySelector('.capturelab-hud');
  return {canvas_width: canvas.width, canvas_height: canvas.height, window_width: innerWidth,
          texts, hud: hud ? hud.innerText : null};
}"""


def layout(page) -> dict:
    """``canvas_width``, ``canvas_height``, ``window_width`` [px], ``texts`` (text, font size [px],
    colour) of every visible element with text of its own, ``hud`` (the overlay's text or None)."""
    return page.evaluate(JS_LAYOUT)


def pixels_per_metre(page) -> float:
    """Screen pixels per table metre in the current view (from the chaser body's frame)."""
    a = node_screen_point(page, "/chaser/body")
    b = node_screen_point(page, "/chaser/body", (0.5, 0.0))
    return math.dist(a, b) / 0.5


def scene_sizes(page) -> dict:
    """Pixel sizes a class would look for: a platform's side, an arm link's width, the capture ring's diameter."""
    scale = pixels_per_metre(page)
    return {
        "platform_px": P.PLATFORM_SIDE * scale,
        "link_width_px": LINK_WIDTH * scale,
        "capture_ring_px": 2 * P.DOCKING_RADIUS * scale,
        "pixels_per_metre": scale,
    }


JS_BOXES = """() => {
  const box = (el) => { const r = el.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
  const hud = document.querySelector('.capturelab-hud');
  const visible = (el) => { const r = el.getBoundingClientRect(); return r.width > 0 && r.height > 0; };
  return {canvas: box(window.__viserMutable.canvas),
          overlay: hud ? box(hud.closest('.mantine-Paper-root')) : null,
          notifications: [...document.querySelectorAll('.mantine-Notification-root')].filter(visible).map(box),
          panel: [...document.querySelectorAll('.mantine-Paper-root')].filter(
            (el) => visible(el) && !el.querySelector('.capturelab-hud') && el.querySelector('button')).map(box)};
}"""


def table_box(page) -> tuple[float, float, float, float]:
    """The table top's (left, top, right, bottom) on the page [px]."""
    corners = [
        node_screen_point(page, "/table/top", (sx * P.TABLE_X / 2, sy * P.TABLE_Y / 2))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    return min(xs), min(ys), max(xs), max(ys)


def boxes(page) -> dict:
    """(left, top, right, bottom) [px] of the scene ``canvas``, the heads-up ``overlay`` (or None),
    each visible ``notifications`` card and each visible ``panel`` holding buttons (the control
    panel when it floats)."""
    return page.evaluate(JS_BOXES)


def free_area(page) -> tuple[float, float, float, float]:
    """The part of the canvas right of the heads-up overlay (all of it when there is none) [px]."""
    seen = boxes(page)
    left, top, right, bottom = seen["canvas"]
    if seen["overlay"] is not None:
        left = max(left, seen["overlay"][2])
    return left, top, right, bottom


def overlap(a, b) -> float:
    """Area [px²] two (left, top, right, bottom) boxes share."""
    return max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
