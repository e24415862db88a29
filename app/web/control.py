"""Control: every call that changes the world. Each needs the control token in classroom mode
(:func:`app.web.context.require_control`), validates its body against :mod:`app.session.schemas`
(422 naming the field and its range) and returns the new snapshot; a request the world
refuses in its present state (e.g. spinning a captured target) gets a 409 with the reason."""

from __future__ import annotations

import math

from fastapi import APIRouter, Body, Depends, HTTPException
from typing_extensions import TypedDict

from app.session.live import LiveSession
from app.session.schemas import (
    ImpulsePerturbation,
    MovePerturbation,
    PerturbRequest,
    PolicyRequest,
    PushChaserPerturbation,
    ReleaseCapture,
    ResetRequest,
    SpeedRequest,
    SpinRequest,
    StepRequest,
    StopTargetPerturbation,
)
from app.session.telemetry import Snapshot, StepRecord
from app.web.context import WebContext, context, require_control

router = APIRouter(dependencies=[Depends(require_control)])


class StepReply(TypedDict):
    """What POST /api/step returns: the records of the steps run and the state after them."""

    records: list[StepRecord]
    state: Snapshot


def refused(exc: ValueError, status: int = 409) -> HTTPException:
    """A session ValueError as an HTTP error carrying its reason."""
    return HTTPException(status_code=status, detail=str(exc))


def applied(session: LiveSession, fn, *args) -> Snapshot:
    """``fn(*args)``, then the new snapshot; a ValueError (the world refuses) becomes a 409."""
    try:
        fn(*args)
    except ValueError as exc:
        raise refused(exc) from None
    return session.snapshot()


@router.post("/api/reset", tags=["episodes"], response_model=Snapshot)
def reset(body: ResetRequest = Body(default_factory=ResetRequest), ctx: WebContext = Depends(context)):
    """Start a new episode from a preset ('random' with an optional seed, or Table 4 'ic1'..'ic3')
    or explicit initial conditions; an empty body repeats the current preset. Returns the state."""
    start = body.preset if body.initial_conditions is None else body.initial_conditions.si_fields()
    try:
        return ctx.session.reset(start, body.seed)
    except ValueError as exc:
        raise refused(exc, 422) from None


@router.post("/api/spin", tags=["target"], response_model=Snapshot)
def spin(body: SpinRequest, ctx: WebContext = Depends(context)):
    """Set the free target's spin rate [deg/s]; 409 once it is captured."""
    return applied(ctx.session, ctx.session.set_target_spin, math.radians(body.deg_per_s))


@router.post("/api/speed", tags=["run"], response_model=Snapshot)
def speed(body: SpeedRequest, ctx: WebContext = Depends(context)):
    """Set the simulation speed [simulated s per wall s]."""
    return applied(ctx.session, ctx.session.set_speed, body.factor)


@router.post("/api/pause", tags=["run"], response_model=Snapshot)
def pause(ctx: WebContext = Depends(context)):
    """Pause the live loop."""
    return applied(ctx.session, ctx.session.pause)


@router.post("/api/resume", tags=["run"], response_model=Snapshot)
def resume(ctx: WebContext = Depends(context)):
    """Resume the live loop."""
    return applied(ctx.session, ctx.session.resume)


@router.post("/api/step", tags=["run"], response_model=StepReply)
def step(body: StepRequest = Body(default_factory=StepRequest), ctx: WebContext = Depends(context)):
    """Pause, then run whole 0.2 s guidance steps; returns their records (fewer if the episode
    ends) and the state; 409 when the episode is already over."""
    records: list[StepRecord] = []
    for _ in range(body.steps):
        try:
            records.append(ctx.session.step_once())
        except ValueError as exc:
            if not records:
                raise refused(exc) from None
            break
    return {"records": records, "state": ctx.session.snapshot()}


@router.post("/api/policy", tags=["guidance"], response_model=Snapshot)
def policy(body: PolicyRequest, ctx: WebContext = Depends(context)):
    """Fly another policy from the next guidance step (names from GET /api/policies)."""
    try:
        ctx.session.check_policy(body.name)
    except ValueError as exc:
        raise HTTPException(422, f"name: {exc}") from None
    return applied(ctx.session, ctx.session.set_policy, body.name)


@router.post("/api/perturb", tags=["target"], response_model=Snapshot)
def perturb(body: PerturbRequest, ctx: WebContext = Depends(context)):
    """Perturb the world while the policy flies: an impulse on a platform [N s], a rigid move
    to a pose on the table, the paper's two experiments (push the chaser, stop the target),
    or release a capture. 409 with the reason when the world refuses (e.g. an overlap)."""
    s = ctx.session
    if isinstance(body, ImpulsePerturbation):
        return applied(s, s.apply_impulse, body.body, (body.impulse_x, body.impulse_y))
    if isinstance(body, MovePerturbation):
        return applied(s, s.set_pose, body.body, body.x, body.y, math.radians(body.angle_deg))
    if isinstance(body, StopTargetPerturbation):
        return applied(s, s.stop_target_spin)
    if isinstance(body, PushChaserPerturbation):
        return applied(s, s.push_chaser)
    assert isinstance(body, ReleaseCapture)
    return applied(s, s.release_capture)
