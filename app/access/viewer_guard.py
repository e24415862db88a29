"""What a browser tab may do to the viewer: every message a tab sends to the viser server is
checked here before any viser handler sees it.

A tab reaches viser only through the web server's relay (``/viser``), which has already
checked the tab's Origin and Host and decided its role from the control token; the relay
forwards a frame only if :func:`decode_frame` accepts it. The viser server listens on
loopback, but a page in the teacher's browser could still open a websocket to it, so it
admits only connections that carry the relay's secret key (:data:`RELAY_KEY_HEADER`).

:class:`ViewerGuard` then lets through, per tab:

* from every tab: its own camera, and replies to the server's own requests;
* from a tab that controls: a new ``value`` for a control of the panel, if the control's
  rule (the web API's rule for the same input, :mod:`app.session.schemas`) accepts it; drags on
  the scene;
* from any tab: presses of controls that act on that tab alone (Top view), which the guard
  answers itself, so that no state the tabs share changes.

Nothing else: updates that name any other field of a control (its callbacks, its removal),
share-link, upload or form messages, and every message from a connection the relay did not
make, are dropped. A refused value gets a notice in that tab and its control is put back.
The security model as a whole is in ``docs/architecture.md``.

This hooks private parts of viser 1.1.1 (pinned in pyproject): the websocket server
(``ViserServer._websock_server``), its connect callbacks, live connections and message
dispatch, a client's websocket connection, and a GUI handle's state and owner.
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import math
import threading
import time
from collections.abc import Callable

import msgspec
import viser
from viser import _messages
from viser.infra._messages import Message

from app.session.limits import excerpt

log = logging.getLogger(__name__)

RELAY_KEY_HEADER = "x-capturelab-relay"
"""Header by which the relay proves a viser connection is its own (a browser cannot set it)."""
ROLE_HEADER = "x-capturelab-role"
"""Header by which the relay tells the viewer the tab's role: :data:`CONTROL` or :data:`WATCH`."""
CONTROL, WATCH = "control", "watch"

MESSAGE_TYPES: dict[str, type[Message]] = Message._subclass_from_type_string()
"""viser's message classes by wire name."""
EVERY_TAB = (
    _messages.ViewerCameraMessage,
    _messages.GetRenderResponseMessage,
    _messages.LocalStorageGetItemResponseMessage,
)
"""Messages any admitted tab may send: its own camera, and replies to the server's requests."""
FINITE = (_messages.ViewerCameraMessage, _messages.SceneNodeDragMessage)
"""Messages whose numbers must all be finite."""

Rule = Callable[[object], object]
"""An input's rule: raises ValueError (worded for a person) for a value it refuses."""


class MalformedFrame(ValueError):
    """A websocket frame from a tab that is not a well-formed viser message."""


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    return True


def decode_frame(raw) -> Message:
    """The viser message in one frame from a tab; :class:`MalformedFrame` (saying why) unless it
    is a binary frame holding a known message whose fields have their declared types."""
    if not isinstance(raw, bytes):
        raise MalformedFrame("a text frame (the viewer speaks binary msgpack)")
    try:
        mapping = msgspec.msgpack.decode(raw)
    except msgspec.DecodeError as exc:
        raise MalformedFrame(f"not msgpack ({exc})") from None
    except RecursionError:
        raise MalformedFrame("msgpack nested too deep") from None
    if not isinstance(mapping, dict) or not isinstance(mapping.get("type"), str):
        raise MalformedFrame("no message type")
    kind = mapping.pop("type")
    cls = MESSAGE_TYPES.get(kind)
    if cls is None:
        raise MalformedFrame(f"unknown message type {excerpt(kind)}")
    try:
        message = msgspec.convert(mapping, cls)
        Message.deserialize(raw)  # what viser itself will run on the frame
    except Exception as exc:
        raise MalformedFrame(f"a bad {kind}: {excerpt(str(exc), 80)}") from None
    if isinstance(message, FINITE) and not all(_finite(v) for v in mapping.values()):
        raise MalformedFrame(f"a {kind} with a non-finite number")
    return message


def _logged(action: Callable[[viser.ClientHandle], None], client: viser.ClientHandle) -> None:
    try:
        action(client)
    except Exception:  # a per-tab control must not take the viewer down
        log.exception("per-tab control %r failed", action)


class ViewerGuard:
    """Per-tab rights on a viser server (see the module docstring).

    ``relay_key``: the secret the relay sends in :data:`RELAY_KEY_HEADER`. ``announce_roles``:
    tell each tab on connecting whether it steers or watches (classroom mode). Controls are
    registered with :meth:`allow_input` (and :meth:`allow_per_tab` for those acting on one
    tab); a GUI update for any other handle is dropped. A control viser has removed (an
    overlay's button, a closed tab's controls) is forgotten.
    """

    NOTICE_INTERVAL = 5.0
    """Least wall time between two "watching only" notices to one tab [s]."""

    def __init__(self, server: viser.ViserServer, relay_key: str, *, announce_roles: bool = False):
        self.server = server
        self._relay_key = relay_key.encode()
        self._announce = announce_roles
        self._roles: dict[int, str] = {}
        self._registry_lock = threading.Lock()
        """Held while the registered controls change (tabs register from worker threads)."""
        self._handles: dict[str, object] = {}
        """The registered controls by id (to forget those viser removed)."""
        self._rules: dict[str, Rule] = {}
        self._per_tab: dict[str, Callable[[viser.ClientHandle], None]] = {}
        self._last_notice: dict[int, float] = {}
        self.dropped_messages = 0
        """Messages from tabs dropped so far."""
        websock = server._websock_server
        self._connections = websock._live_connections
        websock._client_connect_cb.insert(0, self._admit)  # before viser builds a client for it
        websock.on_client_disconnect(self._forget)
        websock._handle_incoming_message = self._guarded(websock._handle_incoming_message, report=True)
        server.on_client_connect(self._greet)

    # ----------------------------------------------------------------------------------
    def allow_input(self, handle, rule: Rule) -> None:
        """Let tabs that control set ``handle``'s value, when ``rule`` accepts it."""
        self._register(handle, rule, None)

    def allow_per_tab(self, handle, rule: Rule, action: Callable[[viser.ClientHandle], None]) -> None:
        """Let every tab press ``handle``: ``action(client)`` runs for the pressing tab alone
        (viser's own handling, which would mark the shared handle pressed, is skipped)."""
        self._register(handle, rule, action)

    def _register(self, handle, rule: Rule, action: Callable[[viser.ClientHandle], None] | None) -> None:
        uuid = handle._impl.uuid
        with self._registry_lock:
            self._forget_removed_locked()
            self._handles[uuid] = handle
            self._rules[uuid] = rule
            if action is not None:
                self._per_tab[uuid] = action

    @property
    def allowed(self) -> frozenset[str]:
        """Ids of the controls tabs may use now (removed ones forgotten)."""
        with self._registry_lock:
            self._forget_removed_locked()
            return frozenset(self._rules)

    @property
    def per_tab(self) -> frozenset[str]:
        """Ids of the allowed controls that act on the pressing tab alone (removed ones forgotten)."""
        with self._registry_lock:
            self._forget_removed_locked()
            return frozenset(self._per_tab)

    def _gone(self, handle) -> bool:
        """Whether viser removed ``handle``, or it is a control of one tab's own and that tab closed."""
        owner = handle._impl.gui_api._owner
        return handle._impl.removed or (isinstance(owner, viser.ClientHandle) and owner.client_id not in self._roles)

    def _forget_removed_locked(self) -> None:
        for uuid in [uuid for uuid, handle in self._handles.items() if self._gone(handle)]:
            self._handles.pop(uuid, None)
            self._rules.pop(uuid, None)
            self._per_tab.pop(uuid, None)

    def steers(self, client_id: int) -> bool:
        """Whether tab ``client_id`` steers (it came with the token, or no token is required)."""
        return self._roles.get(client_id) == CONTROL

    @property
    def controllers(self) -> set[int]:
        """Ids of the connected tabs that steer."""
        return {cid for cid, role in self._roles.items() if role == CONTROL}

    # ----------------------------------------------------------------------------------
    # connections
    async def _admit(self, conn) -> None:
        # The connection's own handlers (its camera, client-scoped controls) are guarded too:
        # a refused connection's frames already received must not act either.
        conn._handle_incoming_message = self._guarded(conn._handle_incoming_message, report=False)
        connection = self._connections.get(conn.client_id)
        headers = connection.request.headers if connection is not None and connection.request else {}
        key = headers.get(RELAY_KEY_HEADER, "").encode()
        if connection is None or not hmac.compare_digest(key, self._relay_key):
            log.warning("viewer connection refused: it did not come through the capturelab server's /viser")
            if connection is not None:
                await connection.close(1008, "connect through the capturelab server")
            return
        self._roles[conn.client_id] = CONTROL if headers.get(ROLE_HEADER) == CONTROL else WATCH

    async def _forget(self, conn) -> None:
        self._roles.pop(conn.client_id, None)
        self._last_notice.pop(conn.client_id, None)
        with self._registry_lock:
            self._forget_removed_locked()

    def _greet(self, client: viser.ClientHandle) -> None:
        if not self._announce:
            return
        if self.steers(client.client_id):
            client.add_notification(
                "Instructor control", "This tab steers the playground.", auto_close_seconds=5.0, color="green"
            )
        else:
            self._notify_watcher(client)

    # ----------------------------------------------------------------------------------
    # messages
    def _guarded(self, dispatch, *, report: bool):
        """``dispatch`` (a viser message handler) behind :meth:`_refusal`; ``report``: count and
        answer refusals (viser dispatches each message twice: to the server and the connection)."""

        async def guarded(client_id, message) -> None:
            refusal = self._refusal(client_id, message)
            if refusal is not None:
                if report:
                    self.dropped_messages += 1
                    self._refuse(client_id, message, refusal)
                return
            action = self._per_tab.get(message.uuid) if isinstance(message, _messages.GuiUpdateMessage) else None
            if action is None:
                await dispatch(client_id, message)
                return
            client = self.server.get_clients().get(client_id)
            if report and client is not None:
                asyncio.get_running_loop().run_in_executor(None, _logged, action, client)

        return guarded

    def _refusal(self, client_id: int, message) -> str | None:
        """Why ``message`` from tab ``client_id`` may not reach viser, or None."""
        role = self._roles.get(client_id)
        if role is None:
            return "not admitted"
        if isinstance(message, EVERY_TAB):
            return None
        if isinstance(message, _messages.GuiUpdateMessage):
            if set(message.updates) != {"value"}:
                return "protocol: a tab may change a control's value only"
            rule = self._rules.get(message.uuid)
            if rule is None:
                return "protocol: not an input of the panel"
            if role != CONTROL and message.uuid not in self._per_tab:
                return WATCH
            try:
                rule(message.updates["value"])
            except ValueError as exc:
                return str(exc)
            return None
        if isinstance(message, _messages.SceneNodeDragMessage):
            return None if role == CONTROL else WATCH
        return f"protocol: {type(message).__name__} is not accepted"

    def _refuse(self, client_id: int, message, refusal: str) -> None:
        """Tell the tab (a watcher at most every NOTICE_INTERVAL) and put a refused control back in that tab."""
        if refusal.startswith("protocol:") or refusal == "not admitted":
            log.debug("viewer message from tab %s dropped: %s", client_id, refusal)
            return
        client = self.server.get_clients().get(client_id)
        if client is None:
            return
        if refusal == WATCH:
            self._notify_watcher(client)
        else:
            client.add_notification("Not applied", refusal, auto_close_seconds=6.0, color="red")
        if isinstance(message, _messages.GuiUpdateMessage):
            handle = self.server.gui._gui_input_handle_from_uuid.get(message.uuid)
            if handle is not None:
                current = {"value": handle._impl.value}
                client._websock_connection.queue_message(_messages.GuiUpdateMessage(message.uuid, current))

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
