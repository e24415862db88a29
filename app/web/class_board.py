"""The class board of the instructor (``/class``): every private world at a glance, as a small live
2-D picture (:mod:`app.export.scene2d`) with its pilot, status, time and return; the spotlight
(the class world's view follows one world until released); send-to-all (a start, a spin, a policy
or a lab condition for every private world at once); and collect (every world's last episode as
one CSV or as JSON, which the board draws as a table and plots; :func:`app.session.classroom.collect`). Every route needs the control token in
classroom mode: the board shows, and steers, every student's world.
"""

from __future__ import annotations

import csv
import io
import math
import threading
import time
from typing import Literal

from fastapi import APIRouter, Depends, HTTPException
from fastapi.responses import FileResponse, Response
from PIL import Image
from pydantic import Field

from app.export.frames import RecordedEpisode
from app.export.scene2d import MIN_SIZE, SceneRenderer
from app.session.classroom import COLLECT_COLUMNS, collect, send_to_all
from app.session.limits import INITIAL_CONDITIONS
from app.session.schemas import MAX_TARGET_SPIN_DEG_S, Request
from app.session.telemetry import json_safe
from app.web.context import WebContext, context, require_control
from app.web.pages import STATIC_DIR
from app.web.worlds import WorldsWeb, worlds_of

router = APIRouter(tags=["class"], dependencies=[Depends(require_control)])
page = APIRouter(include_in_schema=False)
"""The board's page (it shows nothing itself: its calls carry the token)."""

PICTURE_SIZE = (320, 180)
"""Width and height of a world's picture on the board [px] (drawn at the renderer's smallest size, halved)."""
PICTURE_MAX_AGE_S = 0.25
"""A world's picture is drawn at most this often, however many boards ask [s]."""


class SpotlightRequest(Request):
    """The world the class world's view follows (null: release the spotlight)."""

    world: str | None = Field(description="A world id from GET /api/worlds, or null.", max_length=100)


class SendRequest(Request):
    """Settings for every private world at once (any subset)."""

    start: Literal[INITIAL_CONDITIONS] | None = Field(
        None, description="A named start for a new episode in each world."
    )
    spin_deg_per_s: float | None = Field(
        None,
        ge=-MAX_TARGET_SPIN_DEG_S,
        le=MAX_TARGET_SPIN_DEG_S,
        description="Target spin [deg/s] (with start: at the start).",
    )
    policy: str | None = Field(None, min_length=1, max_length=100, description="A policy name (GET /api/policies).")
    lab_condition: str | None = Field(
        None, min_length=1, max_length=100, description="A lab condition (GET /api/realism)."
    )


class Pictures:
    """The latest picture of each world, drawn at most every :data:`PICTURE_MAX_AGE_S`."""

    def __init__(self):
        self._renderer = SceneRenderer(*MIN_SIZE)
        self._lock = threading.Lock()
        self._cache: dict[str, tuple[float, bytes]] = {}

    def of(self, world_id: str, frame, policy: str) -> bytes:
        with self._lock:
            now = time.monotonic()
            cached = self._cache.get(world_id)
            if cached is not None and now - cached[0] < PICTURE_MAX_AGE_S:
                return cached[1]
            pixels = next(self._renderer.render(RecordedEpisode([frame], 0.1, policy, "live", "twin")))
            out = io.BytesIO()
            Image.fromarray(pixels).resize(PICTURE_SIZE).save(out, "JPEG", quality=75)
            self._cache = {k: v for k, v in self._cache.items() if now - v[0] < 60.0}  # freed worlds age out
            self._cache[world_id] = (now, out.getvalue())
            return out.getvalue()


PICTURES = Pictures()


@page.get("/class")
def board_page():
    return FileResponse(STATIC_DIR / "class.html")


@router.get("/api/class/board")
def board(worlds: WorldsWeb = Depends(worlds_of)):
    """Every private world's row (as GET /api/worlds), the spotlit world's id and the named starts."""
    registry = worlds.registry
    return {
        "spotlight": registry.spotlight,
        "starts": list(INITIAL_CONDITIONS),
        "worlds": [w.row() for w in registry.worlds()],
    }


@router.get("/api/class/picture/{world}", response_class=Response, responses={200: {"content": {"image/jpeg": {}}}})
def picture(world: str, worlds: WorldsWeb = Depends(worlds_of)):
    """A small picture of a world now (JPEG, top view of the table); 404 for an unknown world."""
    try:
        found = worlds.registry.get(world, call=False)
    except KeyError:
        raise HTTPException(404, "Not Found") from None
    frame = found.session.frame()
    data = PICTURES.of(world, frame, found.session.snapshot()["policy"])
    return Response(data, media_type="image/jpeg", headers={"Cache-Control": "no-store"})


@router.post("/api/class/spotlight")
def spotlight(body: SpotlightRequest, worlds: WorldsWeb = Depends(worlds_of)):
    """Make the class world's view follow a private world (null: the class world again)."""
    if body.world is not None:
        try:
            worlds.registry.get(body.world, call=False)
        except KeyError:
            raise HTTPException(404, "Not Found") from None
    worlds.registry.spotlight = body.world
    return {"spotlight": body.world}


@router.post("/api/class/send")
def send(body: SendRequest, ctx: WebContext = Depends(context), worlds: WorldsWeb = Depends(worlds_of)):
    """Apply a start, a spin, a policy and/or a lab condition to every private world; returns how
    many worlds were told and which refused, with the reason. 422 for a policy name no world knows."""
    if body.policy is not None:
        try:
            ctx.session.check_policy(body.policy)
        except ValueError as exc:
            raise HTTPException(422, f"policy: {exc}") from None
    spin = None if body.spin_deg_per_s is None else math.radians(body.spin_deg_per_s)
    return send_to_all(
        worlds.registry, start=body.start, spin_rad_s=spin, policy=body.policy, lab_condition=body.lab_condition
    )


@router.get("/api/class/collect")
def collected_rows(worlds: WorldsWeb = Depends(worlds_of)):
    """Every world's last finished episode, one row per world, as JSON (the CSV's columns and
    rows, SI units and radians; the board's table and plots draw these)."""
    return {"columns": list(COLLECT_COLUMNS), "rows": json_safe(collect(worlds.registry))}


@router.get("/api/class/collect.csv", response_class=Response, responses={200: {"content": {"text/csv": {}}}})
def collected(worlds: WorldsWeb = Depends(worlds_of)):
    """Every world's last finished episode, one row per world (freed worlds' from the class results)."""
    out = io.StringIO()
    writer = csv.DictWriter(out, COLLECT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in collect(worlds.registry))
    return Response(
        out.getvalue(),
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": 'attachment; filename="class-results.csv"'},
    )
