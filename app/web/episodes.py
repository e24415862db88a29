"""Episodes and their telemetry: the finished episodes kept (``--history``), one episode's
summary, and every control step of it as JSON or CSV."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Query
from fastapi.responses import Response

from ..recording import records_csv
from ..telemetry import EpisodeSummary, EpisodeTelemetry
from .context import WebContext, context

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
