"""The real-time thread of a live session: wakes every :data:`FRAME_PERIOD`, runs one tick under
the session's lock with the wall time since the last one, then delivers the events it queued
(outside the lock). A tick that raises is handed to ``on_error`` (the session pauses and says
so) instead of killing the thread: a bug must not stop the shared world's server.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

log = logging.getLogger(__name__)

FRAME_PERIOD = 1.0 / 60.0
"""Wall period of the real-time loop [s]."""


class RealTimeLoop:
    """``tick(elapsed, now)`` every :data:`FRAME_PERIOD` under ``lock``, then ``flush()``."""

    def __init__(
        self,
        lock: threading.RLock,
        tick: Callable[[float, float], None],
        on_error: Callable[[Exception], None],
        flush: Callable[[], None],
        name: str = "capturelab-live",
    ):
        self._lock, self._tick, self._on_error, self._flush, self._name = lock, tick, on_error, flush, name
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    @property
    def running(self) -> bool:
        """The thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start the thread (idempotent)."""
        with self._lock:
            if not self.running:
                self._stop.clear()
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread and wait for it (not from inside it)."""
        self._stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)
        self._thread = None

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            elapsed, last = now - last, now
            with self._lock:
                try:
                    self._tick(elapsed, now)
                except Exception as exc:
                    log.exception("live loop failed; pausing")
                    self._on_error(exc)
            self._flush()
            self._stop.wait(max(0.0, last + FRAME_PERIOD - time.monotonic()))
