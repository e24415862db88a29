"""Classroom control: who may steer the shared playground.

On loopback everything is open. Served on any other interface (or started with an explicit
``--token``), a control token is required: mutating web-API calls must send
``Authorization: Bearer <token>``, and a viser tab may steer (GUI controls, drags, clicks)
only if its websocket URL carries ``?token=<token>`` — the landing page builds that URL
when it was itself opened as ``/?token=<token>``. Every other tab watches read-only.

Tokens are compared in constant time (:func:`hmac.compare_digest`) and never logged: the
server prints the token once in its start banner, and :class:`TokenRedactingFilter` blanks
it out of the web server's access log.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import math
import re
import secrets
import time
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

import viser
from viser import _messages

TOKEN_BYTES = 24
"""Random bytes in a generated token (32 URL-safe characters)."""
TOKEN_QUERY_PARAMETER = "token"
"""Name of the URL query parameter that carries the token to a browser tab."""

LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")

WATCHER_MESSAGES = (
    _messages.ViewerCameraMessage,
    _messages.GetRenderResponseMessage,
    _messages.LocalStorageGetItemResponseMessage,
)
"""The viser client->server messages a read-only tab may send: its own camera and replies
to the server's requests. Everything else (GUI input, drags, clicks, gizmo moves, uploads,
share requests) is dropped before any handler sees it."""


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` exposes the server to this machine only."""
    name = host.strip("[]").lower()
    if name in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to any interface


@dataclass(frozen=True)
class ControlToken:
    """The control token of one server (``value`` None: open, everyone may steer)."""

    value: str | None

    @classmethod
    def for_host(cls, host: str, token: str | None = None) -> ControlToken:
        """Open on loopback unless ``token`` is given; otherwise ``token`` or a fresh random one.

        Raises ``ValueError`` for an empty or non-URL-safe ``token``."""
        if token is not None:
            if not re.fullmatch(r"[A-Za-z0-9_\-.~]{8,}", token):
                raise ValueError("--token must be at least 8 URL-safe characters (letters, digits, '-', '_', '.', '~')")
            return cls(token)
        if is_loopback(host):
            return cls(None)
        return cls(secrets.token_urlsafe(TOKEN_BYTES))

    @property
    def required(self) -> bool:
        return self.value is not None

    def matches(self, candidate: str | None) -> bool:
        """Constant-time comparison; True for anything when no token is required."""
        if self.value is None:
            return True
        if not candidate:
            return False
        return hmac.compare_digest(candidate.encode(), self.value.encode())

    def check_bearer(self, authorization: str | None) -> int | None:
        """HTTP status refusing an ``Authorization`` header value: None (allowed), 401
        (no bearer credentials) or 403 (a wrong token)."""
        if self.value is None:
            return None
        scheme, _, credentials = (authorization or "").partition(" ")
        if scheme.lower() != "bearer" or not credentials.strip():
            return 401
        return None if self.matches(credentials.strip()) else 403

    def matches_url(self, url_or_path: str) -> bool:
        """Whether the ``?token=`` query parameter of ``url_or_path`` is the token."""
        values = parse_qs(urlsplit(url_or_path).query).get(TOKEN_QUERY_PARAMETER, [])
        return len(values) == 1 and self.matches(values[0])

    def redact(self, text: str) -> str:
        """``text`` with every occurrence of the token replaced by ``***``."""
        return text if self.value is None else text.replace(self.value, "***")


class TokenRedactingFilter(logging.Filter):
    """Blanks the token out of log records (attach to ``uvicorn.access``)."""

    def __init__(self, token: ControlToken):
        super().__init__()
        self.token = token

    def filter(self, record: logging.LogRecord) -> bool:
        if self.token.value is not None:
            if isinstance(record.args, tuple):
                record.args = tuple(self.token.redact(a) if isinstance(a, str) else a for a in record.args)
            record.msg = self.token.redact(str(record.msg))
        return True


class ViewerAccess:
    """Per-tab control rights on a viser server.

    A tab controls if its websocket request path carries the token; :meth:`can_control` (the
    viewer's hook) and :meth:`may_control` answer for a client. Once installed, messages of
    read-only tabs other than :data:`WATCHER_MESSAGES` (and presses of ``watcher_controls``,
    GUI elements that only act on the pressing tab, such as a camera reset) never reach
    viser's handlers, so the viewer's callbacks see controlling clients only and the shared
    panel never shows a watcher's edit; a dropped GUI edit is undone in that tab alone.

    This reads private attributes of viser 1.1.1 (pinned in pyproject): the websocket server
    (``ViserServer._websock_server``), its live connections and message dispatch, and the GUI
    handles by id.
    """

    NOTICE_INTERVAL = 5.0
    """Least wall time between two "watching only" notices to one tab [s]."""

    def __init__(self, server: viser.ViserServer, token: ControlToken, watcher_controls=()):
        self.server = server
        self.token = token
        self._controllers: set[int] = set()
        self._watcher_uuids = {handle._impl.uuid for handle in watcher_controls}
        self._last_notice: dict[int, float] = {}
        self.dropped_messages = 0
        """Messages from read-only tabs dropped so far."""
        if not token.required:
            return
        websock = server._websock_server
        self._connections = websock._live_connections
        dispatch = websock._handle_incoming_message

        async def guarded(client_id, message):
            if self.may_control(client_id) or self._watcher_may_send(message):
                await dispatch(client_id, message)
                return
            self.dropped_messages += 1
            self._refuse(client_id, message)

        websock._handle_incoming_message = guarded
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    def may_control(self, client_id: int | None) -> bool:
        """Whether the tab ``client_id`` may steer (``None``: Python itself, always)."""
        return client_id is None or not self.token.required or client_id in self._controllers

    def can_control(self, client: viser.ClientHandle | None) -> bool:
        """:meth:`may_control` for a viser client handle (the viewer's ``can_control`` hook)."""
        return self.may_control(None if client is None else client.client_id)

    def _watcher_may_send(self, message) -> bool:
        if isinstance(message, WATCHER_MESSAGES):
            return True
        return isinstance(message, _messages.GuiUpdateMessage) and message.uuid in self._watcher_uuids

    def _on_connect(self, client: viser.ClientHandle) -> None:
        connection = self._connections.get(client.client_id)
        request = getattr(connection, "request", None)
        if request is not None and self.token.matches_url(request.path):
            self._controllers.add(client.client_id)
            client.add_notification(
                "Instructor control", "This tab steers the playground.", auto_close_seconds=5.0, color="green"
            )
        else:
            self._notify_watcher(client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._controllers.discard(client.client_id)
        self._last_notice.pop(client.client_id, None)

    def _notify_watcher(self, client: viser.ClientHandle) -> None:
        now = time.monotonic()
        if now - self._last_notice.get(client.client_id, -math.inf) < self.NOTICE_INTERVAL:
            return
        self._last_notice[client.client_id] = now
        client.add_notification(
            "Watching (read-only)",
            "Controls and drags are off in this tab: open the link with the control token to steer.",
            auto_close_seconds=6.0,
            color="gray",
        )

    def _refuse(self, client_id: int, message) -> None:
        """Tell a watcher its input was ignored; put a GUI edit back in that tab alone."""
        client = self.server.get_clients().get(client_id)
        if client is None:
            return
        self._notify_watcher(client)
        if isinstance(message, _messages.GuiUpdateMessage):
            handle = self.server.gui._gui_input_handle_from_uuid.get(message.uuid)
            if handle is None:
                return
            current = {k: getattr(handle._impl, k) for k in message.updates if hasattr(handle._impl, k)}
            if current:
                client._websock_connection.queue_message(_messages.GuiUpdateMessage(message.uuid, current))
