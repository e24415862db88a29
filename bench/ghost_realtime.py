"""Does the playground stay real-time at 10x with a ghost run beside the live one?

A real :class:`app.server.PlaygroundServer` (live loop, viewer render thread, web server; no
browser attached) flies the classical guidance from Table 4 IC 1, holding the captured body for
60 s so that every window is flying. After one finished episode, each repeat runs the live world
at ``--speed`` for ``--window`` wall seconds twice: alone (a plain reset), and with a ghost (the
session call behind ``POST /api/ghost``: a second twin world flying ``--ghost`` from the same
start, in step). Both cover the approach, the capture, the detumble and the coast.

Printed per case, medians over the repeats:

* CPU time per simulated second, of the live loop's thread and of the whole process (the viewer's
  render thread and the web server included), and what the process needs at ``--speed``:
  ``speed x CPU per simulated s`` cores; below 1, one free core keeps it real-time. CPU time is
  robust to other jobs sharing the machine;
* the achieved speed (simulated s per wall s) and the session's real-time factor (achieved /
  requested over about the last second, the Readouts tab's figure); both are wall-clock
  figures and fall when other jobs take the core.

    .venv/bin/python -m bench.ghost_realtime [--speed 10] [--repeats 3] [--window 4] [--ghost d4pg]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

from app.server import PlaygroundServer

WARM_UP_S = 1.0
"""Wall time before a window: the session's real-time window (about one second) fills first [s]."""
SAMPLE_PERIOD_S = 0.25
HOLD_AFTER_CAPTURE_S = 60.0
"""Simulated time the captured body is shown: long enough that no window ends the episode [s]."""


def loop_cpu_clock() -> int:
    """The CPU-time clock of the live loop's thread."""
    (thread,) = (t for t in threading.enumerate() if t.name == "capturelab-live")
    return time.pthread_getcpuclockid(thread.ident)


def window(session, seconds: float) -> dict[str, float]:
    """Resume, warm up, then measure ``seconds`` of wall time; pause again."""
    session.resume()
    time.sleep(WARM_UP_S)
    clock = loop_cpu_clock()
    wall, sim = time.monotonic(), session.time
    loop_cpu, process_cpu = time.clock_gettime(clock), time.process_time()
    factors = []
    while time.monotonic() < wall + seconds:
        time.sleep(SAMPLE_PERIOD_S)
        factors.append(session.snapshot()["realtime_factor"])
    simulated = session.time - sim
    out = {
        "loop_cpu": (time.clock_gettime(clock) - loop_cpu) / simulated,
        "process_cpu": (time.process_time() - process_cpu) / simulated,
        "achieved": simulated / (time.monotonic() - wall),
        "factor": statistics.median(factors),
    }
    session.pause()
    if session.snapshot()["phase"] == "finished":
        raise RuntimeError("the episode ended inside a window; lengthen HOLD_AFTER_CAPTURE_S")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--window", type=float, default=4.0, help="wall seconds measured per run")
    parser.add_argument("--ghost", default="d4pg", help="the ghost's guidance (d4pg, classical, zero, recorded)")
    args = parser.parse_args()
    options = dict(policy="classical", initial_condition="ic1", auto_restart=False, post_capture_s=HOLD_AFTER_CAPTURE_S)
    with PlaygroundServer(**options) as server:
        session = server.session
        session.pause()
        while session.snapshot()["outcome"] is None:
            session.step_once()
        episode_id = session.snapshot()["episode_id"]
        session.set_speed(args.speed)
        runs: dict[str, list[dict]] = {"without ghost": [], "with ghost": []}
        for _ in range(args.repeats):
            session.reset("ic1")
            runs["without ghost"].append(window(session, args.window))
            session.start_ghost(episode_id, args.ghost)
            runs["with ghost"].append(window(session, args.window))
            snap = session.snapshot()
            if snap["ghost"] is None or snap["ghost"]["time"] != snap["time"]:
                raise RuntimeError("the ghost did not run in step with the live world")
    print(
        f"live classical from IC 1 at {args.speed:g}x, {args.repeats} repeats of {args.window:g} wall s each way; "
        f"ghost flies {args.ghost!r}; medians"
    )
    for label, measured in runs.items():

        def median(key, measured=measured):
            return statistics.median(m[key] for m in measured)

        print(
            f"  {label:13s} CPU per simulated s: loop {median('loop_cpu') * 1e3:5.1f} ms, process "
            f"{median('process_cpu') * 1e3:5.1f} ms -> {args.speed * median('process_cpu'):.2f} cores at "
            f"{args.speed:g}x | on this machine: {median('achieved'):.2f} simulated s per wall s, "
            f"real-time factor {median('factor'):.3f}"
        )


if __name__ == "__main__":
    main()
