"""Does the playground stay real-time at 10x with a ghost run beside the live one?

A real :class:`app.server.PlaygroundServer` (live loop, viewer render thread, web server; no
browser attached) flies the classical guidance from Table 4 IC 1. After one finished episode,
each repeat runs the live world at ``--speed`` for ``--window`` wall seconds twice: alone (a
plain reset), and with a ghost (``POST /api/ghost``'s session call: a second twin world flying
``--ghost`` from the same start, in step). Both cover the approach, the capture, the detumble
and the coast. The session's own real-time factor (achieved / requested simulated speed over
about the last second) is sampled every 0.25 s after a warm-up; the medians and the 10th
percentiles over all samples are printed, with and without the ghost. The factor stays 1 as long
as the loop keeps up, so the CPU time the live loop's thread used per wall second of each window
(its share of one core: the headroom left) is printed beside it.

    .venv/bin/python bench/ghost_realtime.py [--speed 10] [--repeats 3] [--window 4] [--ghost d4pg]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

import numpy as np

from app.server import PlaygroundServer

WARM_UP_S = 1.2
"""Wall time before sampling: the real-time window (about one second) fills first [s]."""
SAMPLE_PERIOD_S = 0.25


def loop_cpu_clock() -> int:
    """The CPU-time clock of the live loop's thread."""
    (thread,) = (t for t in threading.enumerate() if t.name == "capturelab-live")
    return time.pthread_getcpuclockid(thread.ident)


def sample_realtime(session, window: float) -> tuple[list[float], float]:
    """Resume, then the session's real-time factor every SAMPLE_PERIOD_S for ``window`` wall
    seconds; returns the samples and the loop thread's CPU seconds per wall second."""
    session.resume()
    time.sleep(WARM_UP_S)
    clock = loop_cpu_clock()
    samples, start, cpu = [], time.monotonic(), time.clock_gettime(clock)
    while time.monotonic() < start + window:
        time.sleep(SAMPLE_PERIOD_S)
        samples.append(session.snapshot()["realtime_factor"])
    busy = (time.clock_gettime(clock) - cpu) / (time.monotonic() - start)
    session.pause()
    return samples, busy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--window", type=float, default=4.0, help="wall seconds sampled per run")
    parser.add_argument("--ghost", default="d4pg", help="the ghost's guidance (d4pg, classical, zero, recorded)")
    args = parser.parse_args()
    with PlaygroundServer(policy="classical", initial_condition="ic1", auto_restart=False) as server:
        session = server.session
        session.pause()
        while session.snapshot()["outcome"] is None:
            session.step_once()
        episode_id = session.snapshot()["episode_id"]
        session.set_speed(args.speed)
        alone, beside, busy = [], [], {"alone": [], "beside": []}
        for _ in range(args.repeats):
            session.reset("ic1")
            samples, load = sample_realtime(session, args.window)
            alone += samples
            busy["alone"].append(load)
            session.start_ghost(episode_id, args.ghost)
            samples, load = sample_realtime(session, args.window)
            beside += samples
            busy["beside"].append(load)
            ghost = session.snapshot()["ghost"]
            if ghost is None or ghost["time"] != session.snapshot()["time"]:
                raise RuntimeError("the ghost did not run in step with the live world")
    print(
        f"live classical from IC 1 at {args.speed:g}x, {args.repeats} repeats of {args.window:g} s "
        f"({len(alone)} samples each way); ghost flies {args.ghost!r}"
    )
    for label, samples, load in (("without ghost", alone, busy["alone"]), ("with ghost", beside, busy["beside"])):
        print(
            f"  {label:14s} real-time factor median {statistics.median(samples):.3f}, "
            f"p10 {np.percentile(samples, 10):.3f}, min {min(samples):.3f}; "
            f"live loop CPU {statistics.median(load):.2f} s per wall s (median)"
        )


if __name__ == "__main__":
    main()
