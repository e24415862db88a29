"""Manual guidance ("You fly") and the leaderboard.

``POST /api/manual`` holds a person's desired accelerations and/or puts the end-effector handle
(the landing page's keys call it); ``POST /api/manual/pilot`` names the pilot. Both need the
control token in classroom mode, refuse a bad value with a 422 naming it (the rules of
:mod:`app.session.manual`, shared with the viewer) and a command while another guidance flies with a
409. ``GET /api/manual`` (the key map, the bounds, the command held) and ``GET /api/leaderboard``
need no token.
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException

from app.session.manual import AXES, KEYS, MANUAL, MANUAL_SPEED, UNITS
from app.session.schemas import ManualRequest, PilotRequest
from app.web.context import WebContext, context, require_control
from sim import params as P

router = APIRouter()


@router.get("/api/manual", tags=["manual"])
def manual_state(ctx: WebContext = Depends(context)):
    """The key map (``KeyboardEvent.code`` -> [axis, sign]), the axes and their bounds, and the
    command held now."""
    return {
        "policy": MANUAL,
        "speed": MANUAL_SPEED,
        "axes": list(AXES),
        "units": list(UNITS),
        "bounds": P.ACTION_BOUNDS.tolist(),
        "keys": {code: [axis, sign] for code, (axis, sign) in KEYS.items()},
        "state": ctx.session.manual.state(),
    }


@router.post("/api/manual", tags=["manual"], dependencies=[Depends(require_control)])
def manual_command(body: ManualRequest, ctx: WebContext = Depends(context)):
    """Hold ``acceleration`` (six desired accelerations within the policy's bounds) from the next
    guidance step and/or put the handle at ``goal`` (null lets go); returns the command held.
    409 unless the 'manual' policy flies."""
    manual = ctx.session.manual
    try:
        if body.acceleration is not None:
            manual.set_command(body.acceleration)
        if "goal" in body.model_fields_set:
            manual.set_goal(body.goal)
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
    return manual.state()


@router.post("/api/manual/pilot", tags=["manual"], dependencies=[Depends(require_control)])
def pilot(body: PilotRequest, ctx: WebContext = Depends(context)):
    """Name the pilot of the next manual runs."""
    ctx.session.manual.set_pilot(body.name)
    return ctx.session.manual.state()


@router.get("/api/leaderboard", tags=["manual"])
def leaderboard(ctx: WebContext = Depends(context)):
    """The manual runs since the server started, best return first, each beside the learned
    policy's return from the same start (``learned`` is null while it is being flown)."""
    board = ctx.session.leaderboard
    return {"learned_policy": board.learned_policy, "entries": board.entries()}
