"""The ghost run ("Replay beside", :mod:`app.session.ghost`) and recorded runs (:mod:`app.session.runs`).

``POST /api/ghost`` starts a new live episode from a finished episode's start with a ghost
flying another guidance beside it; ``DELETE /api/ghost`` clears the ghost. Both change the
world, so they need the control token in classroom mode. ``GET /api/episodes/{id}/run`` gives
an episode's start and guidance commands, the data a replay needs."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException
from pydantic import Field

from app.session.schemas import Request
from app.session.telemetry import Snapshot
from app.web.context import WebContext, context, require_control

router = APIRouter(tags=["ghost"])


class GhostRequest(Request):
    """Replay beside: fly ``guidance`` from finished episode ``episode_id``'s start as a ghost."""

    episode_id: int = Field(ge=1, description="A finished episode kept (GET /api/episodes lists them).")
    guidance: str = Field(
        max_length=32, description="'d4pg' (learned), 'classical', 'zero', or 'recorded' (the episode's own commands)."
    )


@router.post("/api/ghost", response_model=Snapshot, dependencies=[Depends(require_control)])
def start_ghost(body: GhostRequest, ctx: WebContext = Depends(context)):
    """Start a new live episode from the episode's start and a translucent ghost flying ``guidance``
    from the same start, in step with it; 404 for an episode not kept, 422 for an unknown guidance,
    409 when the guidance cannot be flown (e.g. no trained weights)."""
    try:
        ctx.session.check_ghost_guidance(body.guidance)
    except ValueError as exc:
        raise HTTPException(422, f"guidance: {exc}") from None
    try:
        return ctx.session.start_ghost(body.episode_id, body.guidance)
    except KeyError:
        raise HTTPException(
            404, f"no finished episode {body.episode_id} is kept; GET /api/episodes lists them"
        ) from None
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None


@router.delete("/api/ghost", response_model=Snapshot, dependencies=[Depends(require_control)])
def clear_ghost(ctx: WebContext = Depends(context)):
    """Remove the ghost run."""
    ctx.session.clear_ghost()
    return ctx.session.snapshot()


@router.get("/api/episodes/{episode_id}/run", tags=["episodes"])
def recorded_run(episode_id: int, ctx: WebContext = Depends(context)):
    """A finished episode's start and the command of each 0.2 s guidance step:
    ``{"start": {label, fields, seed, target_spin}, "steps": [{"kind": "act" | "post_capture", "values"}]}``
    (desired accelerations [m/s^2, rad/s^2] or base effort [N, N m]); replaying them from the
    start in a fresh twin gives the same episode."""
    try:
        return ctx.session.recorded_run(episode_id).as_dict()
    except KeyError:
        raise HTTPException(404, f"no finished episode {episode_id} is kept; GET /api/episodes lists them") from None
