"""The web server's front door: every request and websocket passes :class:`RequestGuard`
before any route, the token check included.

In order:

1. ``Host`` must be a name this server is served under (loopback names always, the
   ``--host`` value, ``--allow-host`` values; when bound to every interface, this machine's
   name and any IP address). This stops DNS rebinding: a page on another site whose name
   was pointed at this machine still sends its own name.
2. ``Origin``, on every request that changes something (anything but GET, HEAD, OPTIONS)
   and on every websocket, must be absent (a script, curl), this server's own origin, or an
   ``--allow-origin`` value. This stops a page on another site, open in the same browser,
   from steering the playground.
3. A request body is read, up to :data:`app.session.limits.MAX_BODY_BYTES`, before anything parses
   it: a longer one is refused with 413 without being read.
4. A body that is not valid UTF-8, or whose JSON holds a string that no UTF-8 text can carry (a
   lone surrogate such as ``"\\ud800"``), is refused with 422 and a short ``detail`` before any
   route sees it (the connection stays open for the next request).

A refusal is 403 (or 413, 422) with a short JSON ``detail`` that names the flag allowing it.
A websocket text frame that is not UTF-8 is closed by uvicorn (code 1007); :class:`OneLineFrameErrors`
makes its log record one line, without the traceback.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import re
import socket
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from app.access.token import LOOPBACK_NAMES
from app.session.limits import MAX_BODY_BYTES, short

READ_ONLY_METHODS = ("GET", "HEAD", "OPTIONS")
SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F][0-9a-fA-F]{2}")
"""A JSON escape of a UTF-16 surrogate (paired, it is one character; alone, no text can hold it)."""
WILDCARD_HOSTS = ("0.0.0.0", "::", "")


def split_host(value: str) -> str:
    """The name in a ``Host`` header value (port and brackets removed, lower case)."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    name, sep, port = value.rpartition(":")
    return name if sep and port.isdigit() and ":" not in name else value.rstrip(".")


def _ip(name: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(name)
    except ValueError:
        return None


class ServedNames:
    """The host names a server answers to (see the module docstring)."""

    def __init__(self, bind_host: str, extra: Iterable[str] = ()):
        self.any_interface = bind_host.strip("[]") in WILDCARD_HOSTS
        names = {*LOOPBACK_NAMES, *(split_host(h) for h in extra)}
        if self.any_interface:
            hostname = socket.gethostname().lower()
            names |= {hostname, hostname.split(".")[0]}
        else:
            names.add(split_host(bind_host))
        self.names = frozenset(names)

    def allows(self, host_header: str) -> bool:
        name = split_host(host_header)
        if name in self.names:
            return True
        ip = _ip(name)
        return ip is not None and (ip.is_loopback or self.any_interface)


def _unencodable(value) -> bool:
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            return True
        return False
    if isinstance(value, dict):
        return any(_unencodable(k) or _unencodable(v) for k, v in value.items())
    if isinstance(value, list):
        return any(_unencodable(v) for v in value)
    return False


def text_problem(body: bytes) -> str | None:
    """Why a request body cannot be read as text (not UTF-8, or a JSON string with a lone
    surrogate), or None; a body that is not JSON at all is left to the route's own 422."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        return "the request body is not valid UTF-8 text"
    if not SURROGATE_ESCAPE.search(text):
        return None
    try:
        parsed = json.loads(text)
    except ValueError:
        return None
    if _unencodable(parsed):
        return "the request body holds a string with a lone surrogate escape (such as \\ud800), which is not text"
    return None


def normal_origin(origin: str) -> str:
    """``scheme://host[:port]`` in lower case, as browsers send ``Origin``."""
    return origin.strip().rstrip("/").lower()


class RequestGuard:
    """ASGI middleware applying the Host, Origin and body-size checks (module docstring)."""

    def __init__(
        self,
        app: ASGIApp,
        *,
        served: ServedNames,
        allowed_origins: Iterable[str] = (),
        max_body: int = MAX_BODY_BYTES,
    ):
        self.app = app
        self.served = served
        self.allowed_origins = frozenset(normal_origin(o) for o in allowed_origins)
        self.max_body = max_body

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        host = headers.get("host", "")
        refusal = None
        if not self.served.allows(host):
            name = short(split_host(host) or "(no Host header)")
            refusal = (
                f"this server is not served as {name}; start capturelab serve with --allow-host {name} to allow it"
            )
        elif scope["type"] == "websocket" or scope["method"] not in READ_ONLY_METHODS:
            origin = headers.get("origin")
            if origin is not None and not self._origin_allowed(origin, host):
                shown = short(normal_origin(origin))
                refusal = (
                    f"pages at {shown} may not control this server; "
                    f"start capturelab serve with --allow-origin {shown} to allow them"
                )
        if refusal is not None:
            await self._refuse(scope, receive, send, 403, refusal)
            return
        if scope["type"] == "websocket":
            await self.app(scope, receive, send)
            return
        await self._with_capped_body(scope, receive, send, headers)

    def _origin_allowed(self, origin: str, host: str) -> bool:
        origin = normal_origin(origin)
        if origin in self.allowed_origins:
            return True
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and parts.netloc == host.strip().lower()

    async def _with_capped_body(self, scope: Scope, receive: Receive, send: Send, headers: Headers) -> None:
        too_long = f"the request body is over {self.max_body} bytes, the limit of every endpoint"
        length = headers.get("content-length")
        if length is not None and (not length.strip().isdigit() or int(length) > self.max_body):
            await self._refuse(scope, receive, send, 413, too_long)
            return
        body = bytearray()
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body += message.get("body", b"")
            if len(body) > self.max_body:
                await self._refuse(scope, receive, send, 413, too_long)
                return
            if not message.get("more_body", False):
                break
        problem = text_problem(bytes(body))
        if problem is not None:
            await self._refuse(scope, receive, send, 422, problem, close=False)
            return
        replayed = False

        async def replay():
            nonlocal replayed
            if replayed:
                return await receive()
            replayed = True
            return {"type": "http.request", "body": bytes(body), "more_body": False}

        await self.app(scope, replay, send)

    @staticmethod
    async def _refuse(
        scope: Scope, receive: Receive, send: Send, status: int, detail: str, *, close: bool = True
    ) -> None:
        """Answer ``status`` with ``detail``; ``close``: end the connection (a body left unread)."""
        body = json.dumps({"detail": detail}).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
        if scope["type"] == "http":
            closing = [(b"connection", b"close")] if close else []
            await send({"type": "http.response.start", "status": status, "headers": [*headers, *closing]})
            await send({"type": "http.response.body", "body": body})
            return
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
            await send({"type": "websocket.http.response.body", "body": body})
        else:
            await send({"type": "websocket.close", "code": 1008, "reason": detail[:120]})


class OneLineFrameErrors(logging.Filter):
    """On uvicorn's error log: the record of a websocket text frame that is not UTF-8 (uvicorn
    closes that connection with 1007) as one line, without its traceback; other records pass as
    they are."""

    MESSAGE = "Invalid UTF-8 sequence received from client."

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() == self.MESSAGE:
            record.msg, record.args = "a websocket text frame that is not UTF-8 was refused (closed with 1007)", ()
            record.exc_info = record.exc_text = None
            record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True
