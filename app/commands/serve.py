"""``capturelab serve``: the live playground in one process (:class:`app.server.PlaygroundServer`).

The URL is printed once the page is served. Ctrl-C (SIGINT) or SIGTERM stops the loop, then
the servers, and the process exits 0 with every recording complete. A setting that cannot
work (an unknown policy or a file that is not weights, a busy port, an unusable folder)
is one line on stderr naming it, and exit status 2.

The server runs on one CPU (``--cpu``; the lowest it may run on unless told): every world is a
thread of one interpreter, and spread over several cores those threads hand the interpreter's
lock back and forth between them, which costs more than the other cores give (README, *A class
of students*). ``--cpu all`` leaves it to the operating system.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import socket
import sys
import threading

from app.access.token import ControlToken
from app.server import DEFAULT_HOST, DEFAULT_PORT, PlaygroundServer, PortInUse, ServerOptions
from app.session.guidance import DEFAULT_POLICY
from app.session.limits import DEMO_START, HISTORY_LIMIT, INITIAL_CONDITIONS, SPEED_RANGE
from app.session.worlds import MAX_WORLDS, WORLD_IDLE_S, WORLDS_PER_CLIENT
from app.web.security import WILDCARD_HOSTS


def port_number(value: str) -> int:
    """``--port``'s argparse type."""
    try:
        port = int(value)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{value!r} is not a port number (0 to 65535)")
    return port


def checked_token(value: str) -> str:
    """``--token``'s argparse type: a usable token, else the reason."""
    try:
        return ControlToken.for_host("0.0.0.0", value).value
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def whole_number(value: str) -> int:
    """A count >= 0 (``--max-worlds``, ``--worlds-per-client``)."""
    try:
        n = int(value)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"{value!r} is not a whole number >= 0")
    return n


def seconds(value: str) -> float:
    """A finite time > 0 [s] (``--world-idle``)."""
    try:
        t = float(value)
    except ValueError:
        t = float("nan")
    if not 0 < t < float("inf"):
        raise argparse.ArgumentTypeError(f"{value!r} is not a time in seconds > 0")
    return t


ALL_CPUS = "all"
"""``--cpu all``: leave the server's threads to the operating system."""


def cpu_choice(value: str) -> int | str:
    """``--cpu``'s argparse type: a CPU number (0, 1, ...) or ``all``."""
    if value == ALL_CPUS:
        return ALL_CPUS
    try:
        return whole_number(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a CPU number (0, 1, ...) or {ALL_CPUS!r}") from None


def chosen_cpu(choice: int | str | None) -> int | None:
    """The CPU to run on for ``--cpu choice`` (None: the lowest this process may run on), or None to
    leave the server to the operating system (``all``, or a platform without CPU affinity);
    ValueError naming a CPU this process may not run on."""
    if choice == ALL_CPUS or not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if choice is None:
        return allowed[0]
    if choice not in allowed:
        raise ValueError(f"--cpu {choice}: this process may run on CPU {', '.join(map(str, allowed))} only")
    return choice


@contextlib.contextmanager
def pinned_to(cpu: int | None):
    """Run this process's threads, and those started inside, on ``cpu`` alone (None: no change);
    each thread still alive gets its CPUs back afterwards."""
    if cpu is None:
        yield
        return
    before = {}
    for thread in _thread_ids():
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            before[thread] = os.sched_getaffinity(thread)
            os.sched_setaffinity(thread, {cpu})
    try:
        yield
    finally:
        for thread, cpus in before.items():
            with contextlib.suppress(OSError):
                os.sched_setaffinity(thread, cpus)


def _thread_ids() -> list[int]:
    """The ids of this process's threads (Linux), else the calling thread's (0)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand to the capturelab command line."""
    parser = subparsers.add_parser(
        "serve",
        help="run the live playground in the browser",
        description="Run the live capture playground; prints the URL to open.",
    )
    parser.add_argument(
        "--host", default=DEFAULT_HOST, help=f"interface to bind (default {DEFAULT_HOST}, this machine only)"
    )
    parser.add_argument(
        "--port", type=port_number, default=DEFAULT_PORT, help=f"port of the page (default {DEFAULT_PORT})"
    )
    parser.add_argument(
        "--policy",
        default=DEFAULT_POLICY,
        help=f"policy name (d4pg, classical, zero, random, manual) or weights file (default {DEFAULT_POLICY})",
    )
    parser.add_argument(
        "--initial-condition",
        default=DEMO_START,
        choices=INITIAL_CONDITIONS,
        help=f"start of the first episode (default {DEMO_START}: Table 4 IC 2)",
    )
    parser.add_argument(
        "--auto-restart",
        action="store_true",
        help="start a new episode by itself after one ends (default: hold the result until the next action)",
    )
    parser.add_argument(
        "--present",
        action="store_true",
        help="open every tab in presentation mode: the scene fills the window, large text, a heads-up overlay",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help=f"simulation speed, {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g} (default 1)",
    )
    parser.add_argument(
        "--token",
        default=None,
        type=checked_token,
        help="control token for classroom mode (default: a random one when --host is not "
        "loopback; open on loopback unless given)",
    )
    parser.add_argument(
        "--allow-origin",
        metavar="ORIGIN",
        action="append",
        default=[],
        help="let pages at ORIGIN (scheme://host[:port]) send control calls too (repeatable; default: none)",
    )
    parser.add_argument(
        "--allow-host",
        metavar="NAME",
        action="append",
        default=[],
        help="also answer requests for host name NAME, e.g. behind a proxy (repeatable)",
    )
    parser.add_argument(
        "--record", metavar="DIR", default=None, help="also write every finished episode's telemetry to DIR as CSV"
    )
    parser.add_argument(
        "--history",
        metavar="N",
        type=int,
        default=HISTORY_LIMIT,
        help=f"finished episodes kept for download, oldest dropped (default {HISTORY_LIMIT})",
    )
    parser.add_argument(
        "--cpu",
        metavar="K|all",
        type=cpu_choice,
        default=None,
        help="run the server on CPU K alone (default: the lowest CPU it may run on; all: leave it to the "
        "operating system): its worlds are threads of one interpreter, which run best on one core",
    )
    add_world_options(parser)
    parser.set_defaults(func=serve)


def add_world_options(parser: argparse.ArgumentParser) -> None:
    """The private worlds' flags (:class:`app.session.worlds.WorldRegistry`)."""
    parser.add_argument(
        "--max-worlds",
        metavar="N",
        type=whole_number,
        default=MAX_WORLDS,
        help=f"private worlds (one per student's tab) running at once, beside the class world (default {MAX_WORLDS}; 0: none)",
    )
    parser.add_argument(
        "--worlds-per-client",
        metavar="N",
        type=whole_number,
        default=WORLDS_PER_CLIENT,
        help=f"private worlds one client address may hold at once (default {WORLDS_PER_CLIENT})",
    )
    parser.add_argument(
        "--world-idle",
        metavar="SECONDS",
        type=seconds,
        default=WORLD_IDLE_S,
        help=f"free a private world no tab has shown for this long (default {WORLD_IDLE_S:g} s)",
    )


def page_urls(server: PlaygroundServer) -> list[str]:
    """The page's URL as people will open it: another machine's first, when it is served to them."""
    host = server.options.host.strip("[]")
    if host in WILDCARD_HOSTS:
        return [f"http://{socket.gethostname()}:{server.port}/", f"http://localhost:{server.port}/"]
    return [f"{server.url}/"]


def banner(server: PlaygroundServer) -> str:
    """What ``serve`` prints once the page is served: the URL, and the token in classroom mode."""
    urls = page_urls(server)
    lines = [f"capturelab playground: {urls[0]}" + (f" (on this machine: {urls[1]})" if len(urls) > 1 else "")]
    token = server.token.value
    if token is not None:
        lines += [
            f"classroom mode: control token {token}",
            f"  steer from  {urls[0]}?token={token}",
            f"  API calls:  Authorization: Bearer {token}",
            f"  every other tab ({urls[0]}) watches read-only. The token is not shown again.",
        ]
    return "\n".join(lines)


def serve(args: argparse.Namespace) -> int:
    """Run until Ctrl-C or SIGTERM, on the CPU ``--cpu`` chose; returns the exit status."""
    try:
        cpu = chosen_cpu(args.cpu)
    except ValueError as exc:
        print(f"capturelab serve: {exc}", file=sys.stderr)
        return 2
    if cpu is None and args.cpu not in (None, ALL_CPUS):
        print(
            f"capturelab serve: --cpu {args.cpu} ignored: this platform cannot pin a process to a CPU", file=sys.stderr
        )
    with pinned_to(cpu):
        return _serve(args)


def _serve(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(1)  # one small actor forward pass per 0.2 s: threads only add contention
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    options = ServerOptions(
        host=args.host,
        port=args.port,
        token=args.token,
        allow_origins=tuple(args.allow_origin),
        allow_hosts=tuple(args.allow_host),
        record_dir=args.record,
        max_worlds=args.max_worlds,
        worlds_per_client=args.worlds_per_client,
        world_idle=args.world_idle,
    )
    try:
        try:
            server = PlaygroundServer(
                options,
                policy=args.policy,
                initial_condition=args.initial_condition,
                present=args.present,
                first_tab_starts=True,
                speed=args.speed,
                auto_restart=args.auto_restart,
                history_limit=args.history,
            )
        except PortInUse as exc:
            print(
                f"capturelab serve: port {exc.port} is in use on {exc.host} (another server?); "
                f"choose another with --port N",
                file=sys.stderr,
            )
            return 2
        except (ValueError, OSError) as exc:
            print(f"capturelab serve: {exc}", file=sys.stderr)
            return 2
        try:
            server.start()
            print(banner(server), flush=True)
            notice = server.session.snapshot()["policy_notice"]
            if notice:
                print(notice, file=sys.stderr, flush=True)
            while not stop.wait(0.5) and server.alive:
                pass
        finally:
            server.stop()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if not stop.is_set():
        print("capturelab serve: the server stopped on an error (see above)", file=sys.stderr)
        return 1
    return 0
