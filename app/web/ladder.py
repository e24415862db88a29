"""The flight school (:mod:`app.session.ladder`): ``GET /api/ladder`` lists the rungs with what each
teaches and this world's best manual score on each; ``POST /api/ladder`` starts a new episode on a
rung (the token in classroom mode, like every reset of the class world; a private world's own
id is enough there); ``GET /api/ladder/class`` is the class leaderboard per rung, one entry per
world (its best), the freed worlds' included."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException
from pydantic import Field

from app.session.ladder import RUNG_NAMES, RUNGS, best_per_rung, rung, rung_of
from app.session.schemas import Request
from app.session.telemetry import Snapshot
from app.web.context import WebContext, context, require_control
from app.web.worlds import WorldsWeb, worlds_of

router = APIRouter(tags=["ladder"])


class RungRequest(Request):
    """Start a new episode on a rung of the flight school."""

    rung: str = Field(description=f"One of {', '.join(RUNG_NAMES)} (GET /api/ladder).", min_length=1, max_length=40)


def entry(summary: dict | None) -> dict | None:
    if summary is None:
        return None
    keys = ("id", "outcome", "episode_return", "duration", "capture_time")
    return {k: summary.get(k) for k in keys}


@router.get("/api/ladder")
def ladder(ctx: WebContext = Depends(context)):
    """The rungs, easiest first (name, title, what it teaches), and this world's best manual episode on each."""
    best = best_per_rung(ctx.session.episodes())
    return {
        "rungs": [{"name": r.name, "title": r.title, "teaches": r.teaches} for r in RUNGS],
        "best": {name: entry(summary) for name, summary in best.items()},
    }


@router.post("/api/ladder", response_model=Snapshot, dependencies=[Depends(require_control)])
def start_rung(body: RungRequest, ctx: WebContext = Depends(context)):
    """A new episode from the rung's start (fly it with the 'manual' policy for it to count)."""
    try:
        return ctx.session.reset(rung(body.rung).start)
    except ValueError as exc:
        raise HTTPException(422, f"rung: {exc}") from None


@router.get("/api/ladder/class")
def class_ladder(worlds: WorldsWeb = Depends(worlds_of)):
    """Per rung, one entry per private world (its best manual episode there), best return first:
    the pilot, the world's number, the outcome and the return."""
    board: dict[str, dict] = {name: {} for name in RUNG_NAMES}
    registry = worlds.registry
    tagged = list(registry.results)  # freed worlds first, then the running ones (newer names win)
    for world in registry.worlds():
        tagged += [registry.tagged(world, s) for s in world.session.episodes()]
    for summary in tagged:
        name = rung_of(summary)
        if name is None:
            continue
        held = board[name].get(summary["world"])
        if held is None or summary["episode_return"] > held["episode_return"]:
            board[name][summary["world"]] = summary
    return {
        name: [
            {"pilot": s["pilot"], "world": s["world"], **entry(s)}
            for s in sorted(entries.values(), key=lambda s: -s["episode_return"])
        ]
        for name, entries in board.items()
    }
