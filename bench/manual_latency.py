"""Manual control latency: a key press (or release) in real Chromium -> the chaser's commanded
acceleration changes at the next guidance step.

A real playground (uvicorn, the live session over the pymunk twin, viser) flies ``manual`` from
Table 4 IC 1 (the arm points away from the target, so base moves along x never reach it) at
``--speed``; headless Chromium opens the landing page and holds the base's +x
key (``KeyL``) or -x key (``KeyJ``, alternating so the chaser stays on the table) for a while,
then lets go, ``--trials`` times (each from a fresh reset) at random phases of the guidance step. The press time is the
page's own clock at the keydown (``performance.timeOrigin + performance.now()``, the system's
wall clock); the change is seen by polling the session's commanded acceleration
(``LiveSession.commanded``, set when a guidance step begins) every ``--poll`` seconds. A
press and a release are one sample each.

Goal: at most one guidance step of wall time (``CONTROL_DT / speed``, 200 ms at 1x) plus one
frame (1/60 s). Prints the median, the 90th percentile and the largest latency, and the ratio of
the median and of the largest to the goal.

    .venv/bin/python -m bench.manual_latency [--trials 20] [--speed 1.0]
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import threading
import time

from playwright.sync_api import sync_playwright

from app.server import PlaygroundServer
from app.session.live import FRAME_PERIOD
from app.session.manual import KEYS, MANUAL
from sim import params as P
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS, VIEWPORT

START = "ic1"
JS_STATE = "() => JSON.stringify({sent: window.capturelabManual.lastSent, refused: window.capturelabManual.refused})"
JS_LAST_PRESS = "() => window.capturelabManual.lastPress?.time ?? null"


class ActionWatch:
    """Polls the session's commanded base x acceleration; ``changes`` lists (wall time [s], value)."""

    def __init__(self, session, period: float):
        self.session, self.period = session, period
        self.changes: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        last = None
        while not self._stop.is_set():
            value = float(self.session.commanded[0])
            if value != last:
                self.changes.append((time.time(), value))
                last = value
            time.sleep(self.period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def first_change_to(self, value: float, after: float, timeout: float) -> float | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, v in list(self.changes):
                if t >= after and v == value:
                    return t
            time.sleep(self.period)
        return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20, help="key presses (each gives a press and a release)")
    parser.add_argument("--speed", type=float, default=1.0, help="simulation speed [sim s per wall s]")
    parser.add_argument("--poll", type=float, default=0.002, help="polling period of the commanded acceleration [s]")
    args = parser.parse_args()

    goal = P.CONTROL_DT / args.speed + FRAME_PERIOD
    bound = float(P.ACTION_BOUNDS[0])
    keys = [code for code, (axis, _) in KEYS.items() if axis == 0]  # +x and -x
    latencies: list[float] = []
    realtime: list[float] = []
    with PlaygroundServer(policy=MANUAL, initial_condition=START, auto_restart=False) as server:
        session = server.session
        session.set_speed(args.speed)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport=VIEWPORT)
            page.set_default_timeout(120_000)
            page.goto(f"{server.url}/")
            page.wait_for_function("() => Object.keys(window.capturelabManual?.keys || {}).length > 0")
            with ActionWatch(session, args.poll) as watch:
                for trial in range(args.trials):
                    session.reset(START)  # a held key leaves the base drifting: start each trial afresh
                    code = keys[trial % 2]
                    sign = KEYS[code][1]
                    time.sleep(random.uniform(0.0, 2 * P.CONTROL_DT / args.speed))  # a random phase
                    previous = page.evaluate(JS_LAST_PRESS)
                    page.keyboard.down(code)
                    page.wait_for_function(f"() => window.capturelabManual.lastPress?.time !== {previous or 'null'}")
                    pressed = page.evaluate(JS_LAST_PRESS) / 1000.0
                    changed = watch.first_change_to(sign * bound, pressed, timeout=5.0)
                    time.sleep(random.uniform(0.2, 0.6))
                    released = time.time()
                    page.keyboard.up(code)
                    back = watch.first_change_to(0.0, released, timeout=5.0)
                    realtime.append(session.snapshot()["realtime_factor"])
                    for what, start, end in (("press", pressed, changed), ("release", released, back)):
                        if end is None:
                            page_state = page.evaluate(JS_STATE)
                            held = session.manual.state()["held"][0]
                            snap = session.snapshot()
                            print(
                                f"trial {trial}: no change after the {what} within 5 s (page {page_state}, "
                                f"server holds {held}, episode {snap['phase']} {snap['outcome']}, "
                                f"paused {snap['paused']} {snap['policy_notice']})",
                                file=sys.stderr,
                            )
                        else:
                            latencies.append(end - start)
            browser.close()
    if not latencies:
        print("no latency measured", file=sys.stderr)
        return 1
    latencies.sort()
    median = statistics.median(latencies)
    p90 = latencies[min(len(latencies) - 1, int(0.9 * len(latencies)))]
    print(f"manual latency, key -> commanded acceleration at the next guidance step, speed {args.speed:g}x")
    print(f"samples {len(latencies)} (presses and releases), goal {1000 * goal:.0f} ms (one step + one frame)")
    print(f"median {1000 * median:.0f} ms, p90 {1000 * p90:.0f} ms, max {1000 * latencies[-1]:.0f} ms")
    print(f"median / goal = {median / goal:.2f}, max / goal = {latencies[-1] / goal:.2f}")
    print(f"achieved / requested speed of the live loop meanwhile: median {statistics.median(realtime):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
