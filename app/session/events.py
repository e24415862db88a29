"""The live session's events: queued while the session lock is held, delivered after it is
released, in the order they happened, to every listener (the panel, the telemetry stream,
the recorder). The event formats are :data:`app.session.telemetry.Event`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from app.session.telemetry import Event

log = logging.getLogger(__name__)

Listener = Callable[[Event], None]


class EventBus:
    """Listeners and the outbox of queued events.

    :meth:`emit` only queues (cheap, safe under any lock); :meth:`flush` delivers, one caller
    at a time, so listeners see events in order and never run inside the session lock.
    """

    def __init__(self):
        self._listeners: list[Listener] = []
        self._outbox: list[Event] = []
        self._lock = threading.Lock()
        self._delivering = threading.Lock()

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(event)`` for every later event; returns an unsubscribe function.

        Listeners must return quickly; an exception in one is logged and delivery goes on."""
        if not callable(listener):
            raise ValueError(f"listener must be callable, got {listener!r}")
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def emit(self, event: Event) -> None:
        """Queue ``event`` for the next :meth:`flush`."""
        with self._lock:
            self._outbox.append(event)

    def discard(self) -> None:
        """Drop the queued events (nobody has seen them yet)."""
        with self._lock:
            self._outbox.clear()

    def flush(self) -> None:
        """Deliver the queued events to the listeners subscribed now."""
        with self._delivering:
            with self._lock:
                events, self._outbox = self._outbox, []
                listeners = list(self._listeners)
            for event in events:
                for listener in listeners:
                    try:
                        listener(event)
                    except Exception:  # a listener's bug must not stop the live loop
                        log.exception("playground listener %r failed on %s", listener, event.get("type"))
