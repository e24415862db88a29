"""Lessons: the list, the step every tab follows, answers and steering
(:class:`app.lessons.runner.LessonRunner`, the same one the Learn tab shows).

Reading and answering need no token: in a classroom every student may answer (counted per
choice, no names), at most once per connected viewer tab: a script answers with the answer key a
tab shows its own person (Learn tab, *Answer key for scripts*), and a key no connected tab holds is
refused with 403. Starting, advancing and ending a lesson change the shared world, so they
need the control token like every other mutating call (:func:`app.web.context.require_control`).
An answer that is not a choice index of the question being asked gets a 422; one given while no
question is asked, or a step the lesson cannot take yet, gets a 409 with the reason.

The class world's lesson runs in every world by default (:mod:`app.lessons.classwide`): each
private world flies the runs itself and follows the class's step, and the class's reveal gives
the spread of the figures over the worlds. A private world's own start, advance and stop
(``/api/worlds/{id}/lessons/...``) are a 409 while the class lesson leads it; its tabs answer there."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends, HTTPException
from pydantic import Field

from app.lessons.classwide import WHERE
from app.lessons.content import LETTERS
from app.lessons.runner import LessonRunner, NotAsking
from app.session.schemas import Request
from app.web.context import WebContext, context, require_control

router = APIRouter(tags=["lessons"])


class LessonStartRequest(Request):
    """Start a lesson at its set-up (the world is reset to its start and paused)."""

    lesson: str = Field(description="A lesson key listed by GET /api/lessons.", min_length=1, max_length=100)
    worlds: Literal[tuple(WHERE)] = Field(
        "every",
        description="Where the runs fly (the class world's lesson): 'every' world, each private world its own "
        "runs beside the class world's, the reveal giving the spread of the figures over the worlds; or the "
        "'class' world only. A private world's own lesson runs in it alone, whichever is sent.",
    )


class AnswerRequest(Request):
    """One prediction for the question being asked."""

    choice: int = Field(description="Index of the chosen answer (0 is A).", ge=0, le=len(LETTERS) - 1)
    key: str = Field(
        description="The answer key of the viewer tab this answer is for (its Learn tab shows it); "
        "a tab's later answer replaces its earlier one.",
        min_length=1,
        max_length=64,
    )


def runner(ctx: WebContext = Depends(context)) -> LessonRunner:
    if ctx.lessons is None:
        raise HTTPException(503, "this server runs no lessons")
    return ctx.lessons


@router.get("/api/lessons")
def lessons(r: LessonRunner = Depends(runner)):
    """The lessons: key, title, number of runs."""
    return r.catalogue()


@router.get("/api/lessons/current")
def current(r: LessonRunner = Depends(runner)):
    """The lesson in progress: its step and text, the choices, the number of answers (per choice
    from the reveal on), the runs, and from the reveal on the measured figures [SI] and the
    choice they bore out. ``{"lesson": null, ...}`` when none runs.

    In the class world: ``where`` the runs fly, ``answers_total`` and ``answers`` counting every
    world's tabs together, ``worlds`` (each following private world's number, step and whether its
    runs are done) and from the reveal ``spread``: ``rows`` (each world that finished its runs:
    ``world``, its number or null for the class world, ``judged``, ``figures`` [SI]), ``figures``
    (per figure the lesson judges by: ``name``, ``n``, ``median``, ``min``, ``max``), ``bore_out``
    (worlds per choice), ``not_done`` (worlds whose runs were not done at the reveal). In a private
    world: ``led`` (the class lesson steps it), ``runs_done_at_reveal``, and from the reveal the
    class's ``class_answers`` and ``spread``."""
    return r.state()


@router.post("/api/lessons/answer")
def answer(body: AnswerRequest, r: LessonRunner = Depends(runner)):
    """Count one answer to the question being asked for the tab holding ``key`` (no token needed;
    no name is stored); 403 for a key no connected tab holds."""
    try:
        voter = r.voter_of(body.key)
    except ValueError as exc:
        raise HTTPException(403, f"key: {exc}") from None
    try:
        return r.answer(body.choice, voter=voter)
    except NotAsking as exc:
        raise HTTPException(409, str(exc)) from None
    except ValueError as exc:
        raise HTTPException(422, f"choice: {exc}") from None


@router.post("/api/lessons/start", dependencies=[Depends(require_control)])
def start(body: LessonStartRequest, r: LessonRunner = Depends(runner)):
    """Start a lesson (control token in classroom mode); in the class world, in every world or the
    class world only (``worlds``). 409 in a private world the class lesson leads."""
    try:
        r.check_lesson(body.lesson)
    except ValueError as exc:
        raise HTTPException(422, f"lesson: {exc}") from None
    try:
        return r.start(body.lesson, body.worlds)
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None


@router.post("/api/lessons/advance", dependencies=[Depends(require_control)])
def advance(r: LessonRunner = Depends(runner)):
    """Go to the lesson's next step (control token in classroom mode); 409 with the reason when
    it cannot yet (no lesson, or the run is still going, or the class lesson leads this world). In
    the class world every following private world steps with it; the reveal waits for the class
    world's runs only."""
    try:
        return r.advance()
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None


@router.post("/api/lessons/stop", dependencies=[Depends(require_control)])
def stop(r: LessonRunner = Depends(runner)):
    """End the lesson (control token in classroom mode); the world stays as it is. In the class world
    every following private world's lesson ends too; 409 in a private world the class lesson leads."""
    try:
        return r.stop()
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
