"""The flight school (:mod:`app.session.ladder`): ``GET /api/ladder`` lists the rungs with what each
teaches and this world's best manual score on each; ``POST /api/ladder`` starts a new episode on a
rung (the token in classroom mode, like every reset of the class world; a private world's own
id is enough there); ``GET /api/ladder/class`` is the class leaderboard per rung, one entry per
world (its best), the freed worlds' included. The panel's School tab shows and starts the same
(:mod:`app.viewer.panel.school`)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException

from app.session.ladder import RUNGS, best_per_rung, class_leaderboard, entry, start_rung
from app.session.schemas import RungRequest
from app.session.telemetry import Snapshot
from app.web.context import WebContext, context, require_control
from app.web.worlds import WorldsWeb, worlds_of

router = APIRouter(tags=["ladder"])


@router.get("/api/ladder")
def ladder(ctx: WebContext = Depends(context)):
    """The rungs, easiest first (name, title, what it teaches), and this world's best manual episode on each."""
    best = best_per_rung(ctx.session.episodes())
    return {
        "rungs": [{"name": r.name, "title": r.title, "teaches": r.teaches} for r in RUNGS],
        "best": {name: entry(summary) for name, summary in best.items()},
    }


@router.post("/api/ladder", response_model=Snapshot, dependencies=[Depends(require_control)])
def start_rung_route(body: RungRequest, ctx: WebContext = Depends(context)):
    """A new episode from the rung's start (fly it with the 'manual' policy for it to count)."""
    try:
        return start_rung(ctx.session, body.rung)
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None


@router.get("/api/ladder/class")
def class_ladder(worlds: WorldsWeb = Depends(worlds_of)):
    """Per rung, one entry per private world (its best manual episode there), best return first:
    the pilot, the world's number, the outcome and the return."""
    return class_leaderboard(worlds.registry)
