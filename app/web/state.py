"""State reads: what the landing page, a script or a dashboard may look at without a token."""

from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi.responses import PlainTextResponse
from fastapi.security import HTTPAuthorizationCredentials

from app.session.telemetry import Snapshot
from app.web.context import WebContext, authorization, bearer, context
from app.web.model_card import loaded_model_card, model_card_path

router = APIRouter()


@router.get("/api/info", tags=["server"])
def info(ctx: WebContext = Depends(context)):
    """What the landing page needs: where the scene is, whether a token is required, the policy."""
    policy = ctx.session.snapshot()["policy"]
    return {
        "viser": {"path": "/viser/"},
        "token_required": ctx.token.required,
        "policy": policy,
        "model_card": "/model-card/" if model_card_path(policy) else None,
        "present": ctx.present,
    }


@router.get("/api/access", tags=["server"])
def check_access(
    credentials: HTTPAuthorizationCredentials | None = Depends(bearer), ctx: WebContext = Depends(context)
):
    """Whether these credentials may steer (``control``) and whether a token is required at all."""
    return {"token_required": ctx.token.required, "control": ctx.token.check_bearer(authorization(credentials)) is None}


@router.get("/api/state", tags=["state"], response_model=Snapshot)
def get_state(ctx: WebContext = Depends(context)):
    """The telemetry snapshot the readouts show (SI units, radians)."""
    return ctx.session.snapshot()


@router.get("/api/policies", tags=["guidance"])
def policies(ctx: WebContext = Depends(context)):
    """The loaded policy and the names POST /api/policy accepts."""
    return {"current": ctx.session.snapshot()["policy"], "available": ctx.session.policy_names()}


@router.get("/api/model-card", tags=["guidance"], response_class=PlainTextResponse)
def model_card(ctx: WebContext = Depends(context)):
    """The loaded policy's model card (Markdown); 404 for a policy without one (the baselines)."""
    _, path = loaded_model_card(ctx)
    return PlainTextResponse(path.read_text(encoding="utf-8"), media_type="text/markdown; charset=utf-8")
