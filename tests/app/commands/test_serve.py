"""``capturelab serve`` as a process, the way a user runs it: it serves the scene in Chromium,
stops cleanly on SIGTERM and Ctrl-C (exit 0, recording complete), runs on one CPU unless told
otherwise, and refuses settings that cannot work with one clear line and exit status 2."""

from __future__ import annotations

import csv
import os
import signal
import socket
from pathlib import Path

import httpx
import pytest
from support.browser import open_landing
from support.serve_process import ServeProcess, free_port
from support.waiting import wait_until

from app.cli import main


@pytest.mark.browser
def test_serve_shows_the_scene_and_stops_on_sigterm_with_its_recording_complete(open_page, tmp_path):
    port = free_port()
    args = ("--port", str(port), "--policy", "zero", "--record", str(tmp_path))
    with ServeProcess(*args) as server:
        url = server.wait_for_url()
        assert url == f"http://127.0.0.1:{port}/"
        page, frame = open_landing(open_page, url)
        assert frame.evaluate("() => Boolean(window.__viserMutable?.nodeRefFromName?.['/target/body'])")
        assert wait_until(lambda: page.locator("#r-status").inner_text() == "approaching", timeout=20)
        with httpx.Client(base_url=url, timeout=30) as api:

            def progress():
                state = api.get("/api/state").json()
                return state["episode_id"], state["step"]

            first = progress()
            assert wait_until(lambda: progress() != first, timeout=20)  # the world steps
            steps = api.post("/api/pause").json()["step"]
        assert server.stop(signal.SIGTERM) == 0, server.stderr
    assert "Traceback" not in server.stderr, server.stderr
    assert server.stdout.count("capturelab playground:") == 1
    (recorded,) = tmp_path.glob("*-unfinished.csv")  # the episode running at the signal, written whole
    rows = list(csv.DictReader(recorded.open()))
    assert len(rows) == steps and [int(r["step"]) for r in rows] == list(range(1, steps + 1))


@pytest.mark.slow
def test_serve_stops_on_ctrl_c():
    with ServeProcess("--port", str(free_port()), "--policy", "zero") as server:
        server.wait_for_url()
        assert server.stop(signal.SIGINT) == 0, server.stderr
    assert "Traceback" not in server.stderr and "KeyboardInterrupt" not in server.stderr


def test_a_busy_port_is_one_clear_line_and_no_url(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port), "--policy", "zero"]) == 2
    out, err = capsys.readouterr()
    assert "capturelab playground" not in out
    (line,) = err.strip().splitlines()
    assert f"port {port}" in line and "--port" in line


def test_a_policy_that_is_not_weights_is_refused_naming_the_file(tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("root:x:0:0:root:/root:/bin/bash\n")
    for bad in (str(tmp_path / "missing.pt"), str(text), "/etc/passwd", "no-such-policy"):
        assert main(["serve", "--port", str(free_port()), "--policy", bad]) == 2, bad
        out, err = capsys.readouterr()
        (line,) = err.strip().splitlines()
        assert bad in line and "Traceback" not in err, (bad, err)
        assert "capturelab playground" not in out


def cpus_of_every_thread(pid: int) -> set[str]:
    """The ``Cpus_allowed_list`` of each thread of process ``pid``."""
    lists = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        for line in (task / "status").read_text().splitlines():
            if line.startswith("Cpus_allowed_list:"):
                lists.add(line.split(":", 1)[1].strip())
    return lists


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity on this platform")
def test_serve_runs_every_thread_on_the_lowest_cpu_it_may_use():
    with ServeProcess("--port", str(free_port()), "--policy", "zero") as server:
        server.wait_for_url()
        assert cpus_of_every_thread(server.process.pid) == {str(min(os.sched_getaffinity(0)))}
        assert server.stop(signal.SIGTERM) == 0, server.stderr


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity on this platform")
def test_a_cpu_it_may_not_use_is_one_clear_line_and_the_callers_cpus_stay(capsys):
    before = os.sched_getaffinity(0)
    beyond = max(before) + 1
    assert main(["serve", "--port", str(free_port()), "--policy", "zero", "--cpu", str(beyond)]) == 2
    out, err = capsys.readouterr()
    (line,) = err.strip().splitlines()
    assert f"--cpu {beyond}" in line and "capturelab playground" not in out
    assert main(["serve", "--port", str(free_port()), "--policy", "no-such-policy", "--cpu", str(min(before))]) == 2
    assert os.sched_getaffinity(0) == before, "a serve that ended gives its caller's CPUs back"
    for bad in ("-1", "x", "1.5"):
        with pytest.raises(SystemExit) as usage:
            main(["serve", "--cpu", bad])
        assert usage.value.code == 2 and repr(bad) in capsys.readouterr().err
