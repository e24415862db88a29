"""Request bodies of the web API: every field with its unit and allowed range in the schema.

People-facing angles are in degrees here (the API's edge); the routes convert to SI radians
before anything reaches the session. Ranges come from the physics and playground limits
(:mod:`sim.params`, :class:`sim.twin.TwinConfig`, :mod:`app.session.limits`), never retyped.
Types are strict (a string or a boolean where a number belongs is refused, not converted);
non-finite numbers (``NaN``, ``Infinity``) and unknown fields are refused.

The viewer's panel is held to the same rules: :func:`check` validates a value against a
model's field and words a refusal exactly as the API's 422 does (:func:`describe_error`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from app.session.ladder import RUNG_NAMES, rung
from app.session.limits import (
    EXCERPT_CHARS,
    INITIAL_CONDITIONS,
    MAX_SEED,
    MAX_STEPS_PER_REQUEST,
    SPEED_RANGE,
    TARGET_SPIN_LIMIT,
    excerpt,
)
from app.session.manual import PILOT_NAME_CHARS, check_command, check_goal, check_pilot
from sim import params as P
from sim.twin import TwinConfig

TWIN_LIMITS = TwinConfig()
SPIN_LIMIT_DEG_S = math.degrees(TARGET_SPIN_LIMIT)
"""Largest |target spin| accepted [deg/s] (the playground's slider range)."""
MAX_TARGET_SPIN_DEG_S = min(SPIN_LIMIT_DEG_S, math.degrees(TWIN_LIMITS.max_target_spin))
JOINT_LIMIT_DEG = math.degrees(P.JOINT_LIMIT)


def quantity(unit: str, description: str, ge: float | None = None, le: float | None = None, **kw):
    """A float field documented with its unit (``x-unit`` in the schema) and range."""
    bounds = f" Allowed range {ge:g} to {le:g} {unit}." if ge is not None and le is not None else ""
    return Field(description=f"{description} [{unit}].{bounds}", ge=ge, le=le, json_schema_extra={"x-unit": unit}, **kw)


class Request(BaseModel):
    """Base of every request body: strict types; unknown fields and non-finite numbers are refused."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class SpinRequest(Request):
    """Set the free target's spin rate."""

    deg_per_s: float = quantity(
        "deg/s", "Target spin rate, counter-clockwise positive", -MAX_TARGET_SPIN_DEG_S, MAX_TARGET_SPIN_DEG_S
    )


class SpeedRequest(Request):
    """Set the simulation speed."""

    factor: float = quantity("sim s per wall s", "Simulated seconds per wall-clock second", *SPEED_RANGE)


class PolicyRequest(Request):
    """Switch the guidance policy (takes effect at the next control step)."""

    name: str = Field(
        description="A policy name listed by GET /api/policies (e.g. 'd4pg', 'zero', 'random').",
        min_length=1,
        max_length=100,
    )


class StepRequest(Request):
    """Advance a paused world by whole guidance steps."""

    steps: int = Field(
        1,
        ge=1,
        le=MAX_STEPS_PER_REQUEST,
        description=f"Guidance steps of {P.CONTROL_DT} s to run. Allowed range 1 to {MAX_STEPS_PER_REQUEST}.",
    )


class InitialConditionFields(Request):
    """An explicit start: chaser pose and arm angles, target pose and spin; the chaser starts at rest."""

    x_c: float = quantity("m", "Chaser x", 0.0, P.TABLE_X)
    y_c: float = quantity("m", "Chaser y", 0.0, P.TABLE_Y)
    q_c_deg: float = quantity("deg", "Chaser attitude", -180.0, 180.0)
    q1_deg: float = quantity("deg", "Shoulder joint angle", -JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)
    q2_deg: float = quantity("deg", "Elbow joint angle", -JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)
    q3_deg: float = quantity("deg", "Wrist joint angle", -JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)
    x_t: float = quantity("m", "Target x", 0.0, P.TABLE_X)
    y_t: float = quantity("m", "Target y", 0.0, P.TABLE_Y)
    q_t_deg: float = quantity("deg", "Target attitude", -180.0, 180.0)
    qd_t_deg_per_s: float = quantity("deg/s", "Target spin rate", -MAX_TARGET_SPIN_DEG_S, MAX_TARGET_SPIN_DEG_S)

    def si_fields(self) -> dict[str, float]:
        """The fields of :meth:`sim.initial_conditions.InitialConditions.from_fields` [m, rad, rad/s]."""
        return dict(
            x_c=self.x_c,
            y_c=self.y_c,
            q_c=math.radians(self.q_c_deg),
            q1=math.radians(self.q1_deg),
            q2=math.radians(self.q2_deg),
            q3=math.radians(self.q3_deg),
            x_t=self.x_t,
            y_t=self.y_t,
            q_t=math.radians(self.q_t_deg),
            qd_t=math.radians(self.qd_t_deg_per_s),
        )


class ResetRequest(Request):
    """Start a new episode from a named start (a seeded Table 3 draw or a Table 4 case) or explicit fields.

    Give ``preset`` (with ``seed`` for ``random``) or ``initial_conditions``, not both; an empty
    body repeats the current preset."""

    preset: Literal[INITIAL_CONDITIONS] | None = Field(
        None,
        description="'random' (a Table 3 draw, see seed), a paper Table 4 case 'ic1', 'ic2', 'ic3', "
        "or 'easy' (a still target, the arm at its cone).",
    )
    seed: int | None = Field(
        None, ge=0, le=MAX_SEED, description=f"Seed of the 'random' draw. Allowed range 0 to {MAX_SEED}."
    )
    initial_conditions: InitialConditionFields | None = None

    @model_validator(mode="after")
    def _one_source(self):
        if self.initial_conditions is not None and (self.preset is not None or self.seed is not None):
            raise ValueError("give either initial_conditions or preset/seed, not both")
        if self.seed is not None and self.preset not in (None, "random"):
            raise ValueError(f"seed applies only to preset 'random', not {self.preset!r}")
        return self


class ManualRequest(Request):
    """Manual guidance ('manual' policy): hold desired accelerations, and/or put the handle.

    Checked by the same rules as the page's keys and the viewer's handle (:mod:`app.session.manual`)."""

    acceleration: list[float] | None = Field(
        None,
        description="Desired accelerations held from the next guidance step: [x'' (m/s^2), y'' (m/s^2), "
        "q_c'', q1'', q2'', q3'' (rad/s^2)], each within the policy's bounds "
        f"{', '.join(f'±{b:g}' for b in P.ACTION_BOUNDS)}. All zeros releases them.",
    )
    goal: list[float] | None = Field(
        None, description="Where the end-effector should go, (x, y) on the table [m]; null lets go of the handle."
    )

    @field_validator("acceleration")
    @classmethod
    def _command(cls, value):
        return None if value is None else check_command(value).tolist()

    @field_validator("goal")
    @classmethod
    def _goal(cls, value):
        return None if value is None else check_goal(value).tolist()


class PilotRequest(Request):
    """The name the next manual runs are listed under on the leaderboard."""

    name: str = Field(
        description=f"1 to {PILOT_NAME_CHARS} letters, digits, spaces, '-', '.' or \"'\"",
        max_length=4 * PILOT_NAME_CHARS,
    )

    @field_validator("name")
    @classmethod
    def _name(cls, value):
        return check_pilot(value)


class RungRequest(Request):
    """Start a new episode on a rung of the flight school."""

    rung: str = Field(description=f"One of {', '.join(RUNG_NAMES)} (GET /api/ladder).", min_length=1, max_length=40)

    @field_validator("rung")
    @classmethod
    def _rung(cls, value):
        return rung(value).name


Body = Literal["chaser", "target"]


class ImpulsePerturbation(Request):
    """Push a platform: an impulse through its centre of mass."""

    kind: Literal["impulse"]
    body: Body = Field(description="The platform to push: 'chaser' (its base) or 'target'.")
    impulse_x: float = quantity("N s", "Impulse along table x", -TWIN_LIMITS.max_impulse, TWIN_LIMITS.max_impulse)
    impulse_y: float = quantity("N s", "Impulse along table y", -TWIN_LIMITS.max_impulse, TWIN_LIMITS.max_impulse)

    @model_validator(mode="after")
    def _bounded_magnitude(self):
        if math.hypot(self.impulse_x, self.impulse_y) > TWIN_LIMITS.max_impulse:
            raise ValueError(
                f"impulse magnitude {math.hypot(self.impulse_x, self.impulse_y):.3f} N s exceeds "
                f"{TWIN_LIMITS.max_impulse:g} N s"
            )
        return self


class MovePerturbation(Request):
    """Move a platform rigidly to a pose on the table (the chaser's arm moves with its base)."""

    kind: Literal["move"]
    body: Body = Field(description="The platform to move: 'chaser' (base and arm) or 'target'.")
    x: float = quantity("m", "Platform centre x", 0.0, P.TABLE_X)
    y: float = quantity("m", "Platform centre y", 0.0, P.TABLE_Y)
    angle_deg: float = quantity("deg", "Platform attitude", -180.0, 180.0)


class StopTargetPerturbation(Request):
    """The paper's second perturbation experiment: stop the free target and turn it (as the GUI's
    "Stop target spin" button); refused once the target is captured."""

    kind: Literal["stop_target"]


class PushChaserPerturbation(Request):
    """The paper's first perturbation experiment: kick the chaser off course (as the GUI's button)."""

    kind: Literal["push_chaser"]


class ReleaseCapture(Request):
    """Open the pin joint and arm locks after a capture."""

    kind: Literal["release_capture"]


PerturbRequest = Annotated[
    ImpulsePerturbation | MovePerturbation | StopTargetPerturbation | PushChaserPerturbation | ReleaseCapture,
    Field(discriminator="kind"),
]


def field_ranges(annotation) -> dict[str, tuple[float, float, str]]:
    """Field name -> (lowest, highest, unit) of every bounded field of a request body's type
    (a model, or a union of models, with the models nested in them)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        ranges = {}
        for name, field in annotation.model_fields.items():
            bounds = {k: getattr(m, k) for m in field.metadata for k in ("ge", "le") if hasattr(m, k)}
            if len(bounds) == 2:
                ranges[name] = (bounds["ge"], bounds["le"], (field.json_schema_extra or {}).get("x-unit", ""))
            ranges.update(field_ranges(field.annotation))
        return ranges
    out = {}
    for arg in get_args(annotation):
        out.update(field_ranges(arg))
    return out


RANGE_ERRORS = frozenset(
    ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "int_type", "float_type", "finite_number")
)
"""Kinds of refusal that concern a field's value, for which its allowed range is named."""


# --------------------------------------------------------------------------------------
# refusals, worded once for the API's 422 and the viewer's notices
def number(x: float) -> str:
    """A bound as a person reads it: integers in full, floats in their shortest form."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def describe_error(error: dict, ranges: dict[str, tuple[float, float, str]] | None = None) -> dict:
    """One pydantic error as ``{field, message, allowed?, got?}``: a refused value of a field in
    ``ranges`` (:func:`field_ranges` of the body's own type) names that field's allowed range; a
    short excerpt of the bad value is quoted."""
    loc = [str(p) for p in error.get("loc", ())]
    if loc[:1] == ["body"]:
        loc = loc[1:]
    field = ".".join(loc) or "body"
    message = str(error.get("msg", "invalid")).removeprefix("Value error, ")
    out = {"field": field, "message": f"{field}: {message}"}
    bounds = (ranges or {}).get(loc[-1]) if loc and error.get("type") in RANGE_ERRORS else None
    if bounds is not None:
        low, high, unit = bounds
        out["allowed"] = {"min": low, "max": high, "unit": unit}
        out["message"] += f" (allowed range {number(low)} to {number(high)}{' ' + unit if unit else ''})"
    value = error.get("input")
    if isinstance(value, float) and not math.isfinite(value):
        out["got"] = str(value)  # strict JSON has no NaN
    elif isinstance(value, (int, float, str, bool)) or value is None:
        out["got"] = value if len(repr(value)) <= EXCERPT_CHARS else excerpt(value)
    return out


def check(model: type[Request], **fields) -> Request:
    """``model`` built from ``fields``; ValueError worded as the API's 422 when a value is refused."""
    try:
        return model.model_validate(fields)
    except ValidationError as exc:
        ranges = field_ranges(model)
        raise ValueError("; ".join(describe_error(e, ranges)["message"] for e in exc.errors())) from None
