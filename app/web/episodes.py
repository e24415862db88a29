"""Episodes and their telemetry: the finished episodes kept (``--history``), one episode's
summary, every control step of it as JSON or CSV, and the episode as an mp4 video or an
interactive 3-D replay page (:mod:`app.export.files`).

A download is made once and kept (:data:`app.export.files.EXPORTS`): asking again is answered
from memory. One is made at a time; while one is made, the holder of the control token (anyone,
outside classroom mode) waits for it, and any other caller gets 503 instead of a queue."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Query
from fastapi.responses import Response
from fastapi.security import HTTPAuthorizationCredentials

from app.export.files import EXPORTS, MEDIA_TYPES, ExportBusy, episode_key, export_bytes
from app.export.frames import episode_from_records
from app.export.recording import records_csv
from app.session.telemetry import EpisodeSummary, EpisodeTelemetry
from app.web.context import WebContext, authorization, bearer, context

router = APIRouter(tags=["episodes"])


def kept(ctx: WebContext, episode_id: int) -> EpisodeTelemetry:
    try:
        return ctx.session.episode(episode_id)
    except KeyError:
        raise HTTPException(404, f"no finished episode {episode_id} is kept; GET /api/episodes lists them") from None


@router.get("/api/episodes", response_model=list[EpisodeSummary])
def episodes(ctx: WebContext = Depends(context)):
    """Finished episodes kept (oldest first, bounded by --history): outcome and figures [SI]."""
    return ctx.session.episodes()


@router.get("/api/episodes/{episode_id}", response_model=EpisodeSummary)
def episode(episode_id: int, ctx: WebContext = Depends(context)):
    """One finished episode's summary; 404 when it is not (or no longer) kept."""
    return kept(ctx, episode_id)["episode"]


@router.get(
    "/api/episodes/{episode_id}/telemetry",
    response_model=EpisodeTelemetry,
    responses={200: {"content": {"text/csv": {}, "application/json": {}}}},
)
def telemetry(
    episode_id: int,
    format: str = Query("json", pattern="^(json|csv)$", description="'json' (summary and records) or 'csv'"),
    ctx: WebContext = Depends(context),
):
    """Every control step of a finished episode: time, state, action, effort, momentum, status.

    JSON: ``{"episode": summary, "records": [...]}``; CSV: one row per step, a header of the
    record keys (SI units, radians; empty cell = none)."""
    data = kept(ctx, episode_id)
    if format == "csv":
        name = f"episode-{episode_id}-{data['episode']['outcome']}.csv"
        return Response(
            records_csv(data["records"]),
            media_type="text/csv; charset=utf-8",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )
    return data


def exported(
    ctx: WebContext, episode_id: int, suffix: str, credentials: HTTPAuthorizationCredentials | None
) -> Response:
    """A kept episode as a download of format ``suffix``, made once (see the module docstring)."""
    data = kept(ctx, episode_id)
    summary, records = data["episode"], data["records"]
    steers = ctx.token.check_bearer(authorization(credentials)) is None
    try:
        content = EXPORTS.get_or_make(
            episode_key(summary, records, suffix),
            lambda: export_bytes(episode_from_records(summary, records), suffix),
            wait=steers,
        )
    except ExportBusy as exc:
        raise HTTPException(503, str(exc)) from None
    name = f"episode-{episode_id}-{data['episode']['outcome']}{suffix}"
    return Response(
        content, media_type=MEDIA_TYPES[suffix], headers={"Content-Disposition": f'attachment; filename="{name}"'}
    )


@router.get("/api/episodes/{episode_id}/video.mp4", responses={200: {"content": {"video/mp4": {}}}})
def video(
    episode_id: int,
    ctx: WebContext = Depends(context),
    credentials: HTTPAuthorizationCredentials | None = Depends(bearer),
):
    """A finished episode as an mp4 video of the 2-D scene with its readouts (1280x720, 30 fps,
    real time; made on the first request, up to a minute for a long episode, then kept)."""
    return exported(ctx, episode_id, ".mp4", credentials)


@router.get("/api/episodes/{episode_id}/replay.html", responses={200: {"content": {"text/html": {}}}})
def replay(
    episode_id: int,
    ctx: WebContext = Depends(context),
    credentials: HTTPAuthorizationCredentials | None = Depends(bearer),
):
    """A finished episode as one self-contained page that plays it in 3-D offline (play/pause,
    time slider, speed, orbit); made once, then kept."""
    return exported(ctx, episode_id, ".html", credentials)
