"""The web app of ``capturelab serve``: one FastAPI app on the page's port, routes by concern.

* :mod:`app.web.pages`: the landing page, the API docs, the model card, the viewer relay;
* :mod:`app.web.state`: state reads (no token needed);
* :mod:`app.web.control`: every call that changes the world (the token in classroom mode);
* :mod:`app.web.realism`: the lab's imperfections of the twin (read, and switch with the token);
* :mod:`app.web.manual`: manual guidance ("You fly") and the leaderboard;
* :mod:`app.web.episodes`: finished episodes and their telemetry;
* :mod:`app.web.ghost`: the ghost run beside the live one, and recorded runs;
* :mod:`app.web.lessons`: the lessons (any tab may answer; steering them needs the token);
* :mod:`app.web.stream`: the websocket of telemetry events;
* :mod:`app.web.worlds`: private worlds (``/api/worlds``), and every world-scoped route above
  again under ``/api/worlds/{id}/...`` for one of them;
* :mod:`app.web.class_board`: the instructor's class board (``/class``, ``/api/class/...``);
* :mod:`app.web.ladder`: the flight school's rungs, per world and for the class.

Every request passes :class:`app.web.security.RequestGuard` first (Host, Origin, body size).
The GUI and the API call the same session methods under the same lock, so each sees the
other's changes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Iterable

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute

from app.access.token import TokenRedactingFilter
from app.session.limits import MAX_BODY_BYTES
from app.session.schemas import describe_error, field_ranges
from app.web import (
    class_board,
    control,
    episodes,
    ghost,
    ladder,
    lessons,
    manual,
    pages,
    realism,
    state,
    stream,
    worlds,
)
from app.web.context import WebContext, bearer, context, require_control
from app.web.security import OneLineFrameErrors, RequestGuard, ServedNames

DESCRIPTION = (
    "Script the live capture playground: the same world every browser shows. SI units and radians "
    "in telemetry; degrees where a person types an angle. In classroom mode (served on a non-loopback "
    "interface, or with --token) every POST needs `Authorization: Bearer <token>`. Request bodies are "
    f"limited to {MAX_BODY_BYTES // 1024} KiB; a POST from a page of another site is refused unless "
    "--allow-origin names it."
)


def _needs_control(dependant) -> bool:
    return any(d.call is require_control or _needs_control(d) for d in dependant.dependencies)


async def _control_refusal(request: Request) -> JSONResponse | None:
    """The token check of a route that needs the control token, made before its body is looked at
    (FastAPI reads the body first): the 401 or 403 it gives, or None when it passes."""
    route = request.scope.get("route")
    if not isinstance(route, APIRoute) or not _needs_control(route.dependant):
        return None
    try:
        require_control(await bearer(request), context(request))
    except HTTPException as exc:
        return JSONResponse(status_code=exc.status_code, content={"detail": exc.detail}, headers=exc.headers)
    return None


def _body_ranges(request: Request) -> dict:
    """The allowed ranges of the fields of the route's own body (for its 422's messages)."""
    route = request.scope.get("route")
    if not isinstance(route, APIRoute):
        return {}
    ranges = {}
    for param in route.dependant.body_params:
        ranges.update(field_ranges(param.field_info.annotation))
    return ranges


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    """A 422 naming each bad field and its allowed range; in classroom mode a route that needs the
    token answers 401 or 403 first, whatever its body."""
    refusal = await _control_refusal(request)
    if refusal is not None:
        return refusal
    ranges = _body_ranges(request)
    errors = [describe_error(e, ranges) for e in exc.errors()]
    return JSONResponse(status_code=422, content={"detail": "; ".join(e["message"] for e in errors), "errors": errors})


def create_app(ctx: WebContext, *, served: ServedNames, allowed_origins: Iterable[str] = ()) -> FastAPI:
    """The web app for a running session and viewer (see the module docstring)."""
    redactor = TokenRedactingFilter(ctx.token)
    frame_errors = OneLineFrameErrors()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        ctx.broadcaster.loop = asyncio.get_running_loop()
        unsubscribe = ctx.session.subscribe(ctx.broadcaster.publish)
        logging.getLogger("uvicorn.access").addFilter(redactor)
        logging.getLogger("uvicorn.error").addFilter(frame_errors)
        try:
            yield
        finally:
            unsubscribe()
            ctx.broadcaster.loop = None
            logging.getLogger("uvicorn.access").removeFilter(redactor)
            logging.getLogger("uvicorn.error").removeFilter(frame_errors)

    app = FastAPI(
        title="capturelab web API",
        description=DESCRIPTION,
        version="1",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.state.context = ctx
    app.add_exception_handler(RequestValidationError, validation_error)
    for module in (pages, state, control, manual, realism, episodes, ghost, lessons, stream, worlds, ladder):
        app.include_router(module.router)
    world_scoped = (state, control, manual, realism, episodes, ghost, lessons, stream, ladder)
    app.include_router(worlds.world_routes(m.router for m in world_scoped))
    app.include_router(worlds.viewer_routes(pages.router, ("/viser/", "/viser")))
    app.include_router(class_board.router)
    app.include_router(class_board.page)
    pages.mount_files(app)
    app.add_middleware(RequestGuard, served=served, allowed_origins=allowed_origins)
    return app
