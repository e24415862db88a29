"""What a class sees: sizes on screen in the ordinary layout and in presentation mode.

For each window size (1280x800, a projector, and 1920x1080) opens the landing page (the
ordinary layout: side column, viewer panel docked) and then presses its "Present" button, and
prints the scene canvas's width and its share of the window, a platform's side, an arm
link's width and the 4 cm capture ring's diameter [px], the smallest and the median text size
of the visible page [px], whether the heads-up overlay shows, and the share of the table's
area that the overlay covers. Real Chromium, software WebGL.

    .venv/bin/python -m bench.presentation_sizes [--sizes 1280x800,1920x1080] [--shot DIR]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from app.server import PlaygroundServer
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS, open_landing, page_opener, wait_for_still_camera
from tests.support.presentation import boxes, layout, overlap, scene_sizes, table_box
from tests.support.sessions import TEST_SESSION


def measure(page, frame) -> dict:
    """Sizes in the landing page ``page`` whose viewer is ``frame``."""
    outer = layout_outer(page)
    inner = layout(frame)
    sizes = scene_sizes(frame)
    texts = [px for _, px, _ in inner["texts"]] + outer
    table, overlay = table_box(frame), boxes(frame)["overlay"]
    area = (table[2] - table[0]) * (table[3] - table[1])
    return {
        "canvas_px": inner["canvas_width"],
        "canvas_share": inner["canvas_width"] / page.viewport_size["width"],
        **{k: v for k, v in sizes.items() if k != "pixels_per_metre"},
        "text_min_px": min(texts),
        "text_median_px": statistics.median(texts),
        "overlay": inner["hud"] is not None,
        "table_covered_share": 0.0 if overlay is None else overlap(table, overlay) / area,
    }


def layout_outer(page) -> list[float]:
    """Font sizes [px] of the landing page's own visible texts (outside the viewer)."""
    return page.evaluate(
        """() => [...document.querySelectorAll('header *, aside *')].filter(el =>
          [...el.childNodes].some(n => n.nodeType === 3 && n.textContent.trim()) &&
          el.getBoundingClientRect().width > 0).map(el => parseFloat(getComputedStyle(el).fontSize))"""
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1280x800,1920x1080")
    parser.add_argument("--shot", default=None, help="write a screenshot of each layout into this folder")
    args = parser.parse_args()
    with sync_playwright() as p, PlaygroundServer(**TEST_SESSION) as server:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        contexts: list = []
        opener = page_opener(browser, contexts)
        for size in args.sizes.split(","):
            width, height = (int(v) for v in size.split("x"))
            page, frame = open_landing(opener, f"{server.url}/", viewport={"width": width, "height": height})
            rows = {"ordinary": measure(page, frame)}
            if args.shot:
                page.screenshot(path=str(Path(args.shot) / f"landing_ordinary_{size}.png"))
            page.click("#present")
            frame.wait_for_selector(".capturelab-hud", timeout=20_000)
            time.sleep(1.0)
            wait_for_still_camera(frame)
            rows["presentation"] = measure(page, frame)
            if args.shot:
                page.screenshot(path=str(Path(args.shot) / f"landing_presentation_{size}.png"))
            for name, row in rows.items():
                cells = ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items())
                print(f"{size} {name}: {cells}", flush=True)
            for context in contexts:
                context.close()
            contexts.clear()
        browser.close()


if __name__ == "__main__":
    main()
