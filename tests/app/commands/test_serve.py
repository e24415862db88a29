"""``capturelab serve`` as a process, the way a user runs it: it serves the scene in Chromium,
stops cleanly on SIGTERM and Ctrl-C (exit 0, recording complete), and refuses settings that
cannot work with one clear line and exit status 2."""

from __future__ import annotations

import csv
import signal
import socket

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
