"""``capturelab serve`` as a user runs it: a separate process on a free port."""

from __future__ import annotations

import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

CAPTURELAB = Path(sys.executable).with_name("capturelab")
URL_LINE = re.compile(r"capturelab playground: (http://\S+)")


def free_port() -> int:
    """A TCP port nobody listens on right now (the OS's choice)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class ServeProcess:
    """``capturelab serve ARGS`` in its own process; stdout and stderr are collected.

    ``command`` replaces the ``capturelab`` executable (e.g. a Python running ``app.cli`` from an
    installed wheel); ``env`` adds environment variables; ``cwd`` is its working directory.
    """

    def __init__(self, *args: str, command: list[str] | None = None, env: dict | None = None, cwd=None):
        self.process = subprocess.Popen(
            [*(command or [str(CAPTURELAB)]), "serve", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1", **(env or {})),
            cwd=cwd,
        )
        self.stdout = ""
        self.stderr = ""

    def _read(self, timeout: float) -> None:
        """Collect what the process printed within ``timeout`` [s]."""
        selector = selectors.DefaultSelector()
        for stream in (self.process.stdout, self.process.stderr):
            selector.register(stream, selectors.EVENT_READ)
        for key, _ in selector.select(timeout):
            line = key.fileobj.readline()
            if key.fileobj is self.process.stdout:
                self.stdout += line
            else:
                self.stderr += line
        selector.close()

    def wait_for_url(self, timeout: float = 60.0) -> str:
        """The URL the server printed once it served the page (AssertionError if it exited first)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = URL_LINE.search(self.stdout)
            if match:
                return match.group(1)
            if self.process.poll() is not None:
                self.finish(0)
                raise AssertionError(f"capturelab serve exited with {self.process.returncode}:\n{self.stderr}")
            self._read(0.2)
        raise AssertionError(f"no URL within {timeout} s:\n{self.stdout}\n{self.stderr}")

    def finish(self, timeout: float = 30.0) -> int:
        """Wait for the exit; returns the status (what was printed is in ``stdout``/``stderr``)."""
        out, err = self.process.communicate(timeout=timeout)
        self.stdout += out
        self.stderr += err
        return self.process.returncode

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        """Send ``sig``, then :meth:`finish`."""
        self.process.send_signal(sig)
        return self.finish(timeout)

    def __enter__(self) -> ServeProcess:
        return self

    def __exit__(self, *exc) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()
