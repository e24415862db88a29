"""The lab's imperfections of the live twin (:mod:`sim.realism`, ``docs/realism.md``): read the
condition flown now and its accepted levels, or switch it (the control token in classroom mode).

A switch names a bundle (``ideal``, each imperfection alone, ``spot-lab``), changes some of the
levels, or both, and may set the controller's tracking feedback ``tracking_gain`` (k in [0, 1], 0 the
paper's controller; ``docs/realism.md``); :func:`sim.realism.configured_realism` checks it, the rule the viewer's "Lab"
panel uses too, so a negative level, NaN, infinity or an unknown name or setting gets a 422 naming
the value, and nothing reaches the physics. Levels are in SI units and radians, as listed by GET.
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import APIRouter, Body, Depends, HTTPException
from pydantic import Field

from app.session.limits import excerpt
from app.session.schemas import Request
from app.web.context import WebContext, context, require_control
from sim.controller import check_tracking_gain
from sim.realism import LEVELS, REALISM

router = APIRouter()

MAX_BUNDLE_NAME = 40
"""Longest bundle name a request may send [characters] (the longest real one is far shorter)."""


class RealismRequest(Request):
    """A bundle by name and/or changes to the levels of the condition (SI units, radians)."""

    bundle: str | None = Field(
        default=None, max_length=MAX_BUNDLE_NAME, description=f"one of {sorted(REALISM)}; omitted: the present one"
    )
    settings: dict[str, Any] = Field(
        default_factory=dict, description="setting name -> value, as GET /api/realism lists them"
    )
    tracking_gain: float | None = Field(
        default=None,
        description="the controller's tracking feedback k in [0, 1] (0: the paper's feed-forward controller); "
        "omitted: unchanged",
    )


def check_counts(settings: dict) -> None:
    """A count setting (a whole number of steps) must be a JSON integer, as every integer field of the
    API is: ``1.0`` is refused like ``"1"`` (ValueError naming the setting and its range)."""
    for name, value in settings.items():
        level = LEVELS.get(name) if isinstance(name, str) else None
        if level is not None and level.kind == "count" and (isinstance(value, bool) or not isinstance(value, int)):
            raise ValueError(
                f"settings.{name}: expected an integer (allowed range {level.low:g} to {level.high:g} {level.unit}), "
                f"got {excerpt(value)}"
            )


def levels() -> dict:
    """Every setting's accepted kind, range and unit (plain JSON: no infinities)."""
    out = {}
    for name, level in LEVELS.items():
        entry: dict = {"kind": level.kind, "unit": level.unit}
        if level.kind != "switch":
            entry.update(min=level.low, max=level.high if math.isfinite(level.high) else None)
            entry["min_exclusive"] = level.positive
        out[name] = entry
    return out


def current(ctx: WebContext) -> dict:
    """The condition flown now, the bundles, the accepted levels and the lab readout."""
    return {
        "realism": ctx.session.realism.settings(),
        "tracking_gain": ctx.session.tracking_gain,
        "bundles": {name: r.description for name, r in REALISM.items()},
        "levels": levels(),
        "readout": ctx.session.lab_readout(),
    }


@router.get("/api/realism", tags=["realism"])
def get_realism(ctx: WebContext = Depends(context)):
    """The lab imperfections flown now (``realism``: every setting), the named ``bundles``, the
    ``levels`` each setting accepts, and the ``readout``: which thrusters are open, desired and
    achieved wrench and accelerations (SI units, radians)."""
    return current(ctx)


@router.post("/api/realism", tags=["realism"], dependencies=[Depends(require_control)])
def set_realism(body: RealismRequest = Body(...), ctx: WebContext = Depends(context)):
    """Switch the twin's imperfections live: ``{"bundle": "slope"}``, ``{"settings":
    {"table_slope": 2e-4}}`` or both (the bundle, then the changes), and/or the controller's
    ``{"tracking_gain": 0.5}``. 422 naming a bad value, with nothing changed. Returns what GET returns."""
    try:
        check_counts(body.settings)
        if body.tracking_gain is not None:
            check_tracking_gain(body.tracking_gain)  # before anything changes
        if body.bundle is not None or body.settings:
            ctx.session.set_realism(body.bundle, body.settings)
        if body.tracking_gain is not None:
            ctx.session.set_tracking_gain(body.tracking_gain)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    return current(ctx)
