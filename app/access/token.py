"""Classroom control: who may steer the shared playground.

On loopback everything is open. Served on any other interface (or started with an explicit
``--token``), a control token is required: mutating web-API calls must send
``Authorization: Bearer <token>``, and a viewer tab may steer (GUI controls, drags) only if
its websocket URL carries ``?token=<token>`` (the landing page builds that URL when it was
itself opened as ``/?token=<token>``). Every other tab watches read-only
(:mod:`app.access.viewer_guard`).

Tokens are compared in constant time (:func:`hmac.compare_digest`) and never logged: the
server prints the token once in its start banner, and :class:`TokenRedactingFilter` blanks
it out of the web server's access log. The security model as a whole is in
``docs/architecture.md``.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import re
import secrets
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

TOKEN_BYTES = 24
"""Random bytes in a generated token (32 URL-safe characters)."""
TOKEN_QUERY_PARAMETER = "token"
"""Name of the URL query parameter that carries the token to a browser tab."""

LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")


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
