"""What every route needs (the session, the token, the viewer's port) and the dependencies
that fetch it: :func:`context` and :func:`require_control` (the token check of every
mutating call).

The world a route acts on is a parameter of :func:`context`: a path with a ``{world_id}``
(``/api/worlds/{world_id}/...``, :mod:`app.web.worlds`) gets that private world's context (its
session, its viewer, an open token: the id is the key), any other path the class world's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from fastapi import Depends, HTTPException
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.requests import HTTPConnection

from app.access.token import ControlToken
from app.access.viewer_guard import ViewerGuard
from app.lessons.runner import LessonRunner
from app.session.live import LiveSession
from app.web.broadcast import Broadcaster

WORLD_PARAMETER = "world_id"
"""The path parameter naming a private world."""


class WorldContexts(Protocol):
    """What :func:`context` needs of the private worlds (:class:`app.web.worlds.WorldsWeb`): the
    context of the world an id names, or None."""

    def context(self, world_id: str) -> WebContext | None: ...


@dataclass(frozen=True)
class WebContext:
    """The running playground as the routes see it.

    ``viewer_port``: the loopback port of the viser server; ``relay_key``: the secret the
    relay shows it (:mod:`app.access.viewer_guard`); ``lessons``: the lesson in progress;
    ``worlds``: the private worlds (None in a private world's own context)."""

    session: LiveSession
    token: ControlToken
    guard: ViewerGuard
    viewer_port: int
    relay_key: str
    broadcaster: Broadcaster
    present: bool = False
    lessons: LessonRunner | None = None
    worlds: WorldContexts | None = None


def context(connection: HTTPConnection) -> WebContext:
    """The :class:`WebContext` of the world ``connection`` addresses: the private world named by
    its path's ``world_id`` (404, the body of any unknown path, for an id that names none), else
    the class world."""
    ctx: WebContext = connection.app.state.context
    world_id = connection.path_params.get(WORLD_PARAMETER)
    if world_id is None:
        return ctx
    world = None if ctx.worlds is None else ctx.worlds.context(world_id)
    if world is None:
        raise HTTPException(404, "Not Found")
    return world


bearer = HTTPBearer(auto_error=False, description="The control token printed when the server started.")


def authorization(credentials: HTTPAuthorizationCredentials | None) -> str | None:
    """The ``Authorization`` header value back from FastAPI's parsed bearer credentials."""
    return None if credentials is None else f"{credentials.scheme} {credentials.credentials}"


def require_control(
    credentials: HTTPAuthorizationCredentials | None = Depends(bearer), ctx: WebContext = Depends(context)
) -> None:
    """The token check of a mutating call: 401 without bearer credentials, 403 for a wrong token."""
    status = ctx.token.check_bearer(authorization(credentials))
    if status == 401:
        raise HTTPException(
            401,
            "this server is in classroom mode: send Authorization: Bearer <token>",
            headers={"WWW-Authenticate": "Bearer"},
        )
    if status == 403:
        raise HTTPException(403, "the control token is wrong")
