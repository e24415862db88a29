"""Manual guidance ("You fly"): a person's commands become the policy's six desired accelerations.

:class:`ManualGuidance` is a guidance policy like the others (``policy(obs (N, 16)) -> actions
(N, 6)`` [m/s^2, rad/s^2]): the live session calls it once per 0.2 s guidance step, clips its
output to :data:`sim.params.ACTION_BOUNDS` and hands it to the same feed-forward controller, so
a student faces exactly the policy's problem. What it returns is made of three inputs:

* the **held command** (keyboard, or ``POST /api/manual``): six desired accelerations, each
  within its bound (:func:`check_command`, the one rule for the page and the API); a key gives
  its axis the full bound while it is held, zero once released;
* the **handle** (a drag in the scene, or a ``goal`` through the API): where the end-effector
  should go, keeping the heading it had when the drag began. A damped least-squares
  resolved-rate law on the end-effector Jacobian (:func:`sim.kinematics.link_jacobians`) turns
  the error into joint rates, and a rate loop into joint accelerations; the base gets no command
  from it (it holds its position unless told otherwise). A key held for a joint overrides the
  handle on that joint (the wrist's keys turn the heading the handle then keeps);
* the **pad** (buttons of the panel, for touch screens): a press gives its base axis the full
  bound for :data:`PAD_PULSE_STEPS` guidance steps; "Brake" nulls the base's velocity.

The command state has its own lock: the live loop reads it while a request or the viewer
writes it. Commands are accepted only while ``manual`` flies (:attr:`ManualGuidance.active`).
"""

from __future__ import annotations

import math
import threading
import unicodedata

import numpy as np

from app.session.limits import excerpt
from policies.base import Policy
from sim import params as P
from sim.geometry import wrap_angle
from sim.kinematics import POINT_LEVERS, end_effector, end_effector_angle, link_jacobians
from sim.task import state_from_observation
from sim.validation import finite_scalar

MANUAL = "manual"
"""The guidance choice of a person flying by hand."""
MANUAL_SPEED = 0.5
"""Simulation speed set when ``manual`` is chosen (simulated s per wall s; the speed slider changes it)."""

AXES = ("base x", "base y", "base rotation", "shoulder q1", "elbow q2", "wrist q3")
"""The six commanded axes, in :data:`sim.params.ACTION_BOUNDS` order."""
UNITS = ("m/s²", "m/s²", "rad/s²", "rad/s²", "rad/s²", "rad/s²")
KEYS = {
    "KeyL": (0, +1.0),
    "KeyJ": (0, -1.0),
    "KeyI": (1, +1.0),
    "KeyK": (1, -1.0),
    "KeyU": (2, +1.0),
    "KeyO": (2, -1.0),
    "KeyR": (3, +1.0),
    "KeyF": (3, -1.0),
    "KeyT": (4, +1.0),
    "KeyG": (4, -1.0),
    "KeyY": (5, +1.0),
    "KeyH": (5, -1.0),
}
"""Physical key (``KeyboardEvent.code``) -> (axis, sign): held, it commands that axis's full bound.
None of them is one of viser's camera keys (W A S D Q E and the arrows)."""

PAD_PULSE_STEPS = 5
"""Guidance steps a pad press commands its base axis for (1 s)."""
PAD_BUTTONS = {
    "◀ −x": (0, -1.0),
    "▶ +x": (0, +1.0),
    "▲ +y": (1, +1.0),
    "▼ −y": (1, -1.0),
    "⟲ turn left": (2, +1.0),
    "⟳ turn right": (2, -1.0),
}
"""Pad button label -> (base axis, sign)."""
BRAKE = "■ Brake"
"""The pad button that nulls the base's velocity (for :data:`PAD_PULSE_STEPS` steps)."""

# the handle's resolved-rate law
K_EE = 1.0
"""End-effector speed per metre of error to the handle [1/s] ..."""
EE_SPEED = 0.05
"""... up to this speed [m/s]."""
DAMPING = 0.05
"""Damping of the least-squares inverse of the arm Jacobian [m]."""
RATE_FRACTION = 0.8
"""Commanded joint rates stay within this fraction of the controller's velocity gate."""
LIMIT_BAND = math.radians(5.0)
"""A joint this close to its limit is not driven further out [rad]."""
K_JOINT_RATE = 1.0
"""Joint acceleration per rad/s of joint-rate error [1/s]."""
K_HEADING = 1.0
"""End-effector turn rate per radian of heading error [1/s]."""
HEADING_LENGTH = 0.05
"""Length that weighs the heading against position in the handle's task [m/rad]."""

PILOT_NAME_CHARS = 24
"""Longest pilot name on the leaderboard [characters]."""
PILOT_PUNCTUATION = " -.'"
"""Characters a pilot name may hold besides letters and digits (nothing a page could read as markup)."""
DEFAULT_PILOT = "student"


def check_command(value) -> np.ndarray:
    """Six desired accelerations (6,) [m/s^2, rad/s^2], each finite and within its bound
    (:data:`sim.params.ACTION_BOUNDS`); else ValueError naming the bad value and the range."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise ValueError(f"acceleration must be a list of {len(AXES)} numbers, got {excerpt(value)}")
    if len(value) != len(AXES):
        raise ValueError(f"acceleration must have {len(AXES)} numbers ({', '.join(AXES)}), got {len(value)}")
    out = np.zeros(len(AXES))
    for i, (x, bound) in enumerate(zip(value, P.ACTION_BOUNDS, strict=True)):
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            raise ValueError(f"acceleration[{i}] ({AXES[i]}) must be a number, got {excerpt(x)}")
        v = finite_scalar(f"acceleration[{i}] ({AXES[i]})", x)
        if abs(v) > bound:
            raise ValueError(f"acceleration[{i}] ({AXES[i]}) = {v:g} is beyond ±{bound:g} {UNITS[i]}")
        out[i] = v
    return out


def check_goal(value) -> np.ndarray:
    """Where the handle puts the end-effector: a finite point (2,) [m] on the table, else
    ValueError naming it."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"goal must be an (x, y) pair in metres, got {excerpt(value)}")
    point = np.array([finite_scalar(f"goal[{i}]", v) for i, v in enumerate(value)])
    if not (0.0 <= point[0] <= P.TABLE_X and 0.0 <= point[1] <= P.TABLE_Y):
        raise ValueError(
            f"goal ({point[0]:g}, {point[1]:g}) m is off the table (0..{P.TABLE_X:g} m by 0..{P.TABLE_Y:g} m)"
        )
    return point


def check_pilot(value) -> str:
    """A pilot name for the leaderboard: 1 to :data:`PILOT_NAME_CHARS` letters, digits and
    :data:`PILOT_PUNCTUATION` (leading and trailing spaces dropped); else ValueError naming it."""
    if not isinstance(value, str):
        raise ValueError(f"name must be text, got {excerpt(value)}")
    name = value.strip()
    if not 1 <= len(name) <= PILOT_NAME_CHARS:
        raise ValueError(f"name must have 1 to {PILOT_NAME_CHARS} characters, got {len(name)}")
    for ch in name:
        if not (ch in PILOT_PUNCTUATION or unicodedata.category(ch)[0] in "LN"):
            raise ValueError(f"name may hold letters, digits and {PILOT_PUNCTUATION!r} only, not {ch!r}")
    return name


def resolved_rate(q: np.ndarray, qd: np.ndarray, goal: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Joint accelerations (N, 3) [rad/s^2] that drive the end-effector to ``goal`` (2,) [m]
    pointing along ``heading`` (N,) [rad].

    ``q``, ``qd`` (N, 6). The end-effector velocity asked for is ``K_EE (goal - ee)`` capped at
    :data:`EE_SPEED` and its turn rate ``K_HEADING (heading - alpha3)``, less what the base's own
    motion gives them; joint rates come from the damped least-squares inverse of the arm's part of
    the end-effector Jacobian (position rows from :func:`sim.kinematics.link_jacobians`, the
    heading row weighed by :data:`HEADING_LENGTH`), capped at :data:`RATE_FRACTION` of the
    velocity gate and never pushing a joint past its limit band; the accelerations close the
    rate error in 1 / :data:`K_JOINT_RATE` s (not yet clipped to the bounds)."""
    jv, _ = link_jacobians(q, POINT_LEVERS["end_effector"][None])
    jacobian = np.concatenate([jv[:, 0], HEADING_LENGTH * np.ones((len(q), 1, 6))], axis=1)  # (N, 3, 6)
    jacobian[:, 2, :2] = 0.0  # the heading does not depend on the base's position
    j_base, j_arm = jacobian[..., :3], jacobian[..., 3:]
    error = goal - end_effector(q)
    speed = np.linalg.norm(error, axis=-1, keepdims=True)
    wanted = np.zeros((len(q), 3))
    wanted[:, :2] = K_EE * error * np.minimum(1.0, EE_SPEED / np.maximum(K_EE * speed, 1e-12))
    wanted[:, 2] = HEADING_LENGTH * K_HEADING * wrap_angle(heading - end_effector_angle(q))
    wanted -= np.einsum("nij,nj->ni", j_base, qd[:, :3])
    gram = j_arm @ np.swapaxes(j_arm, 1, 2) + DAMPING**2 * np.eye(3)
    rates = np.einsum("nji,nj->ni", j_arm, np.linalg.solve(gram, wanted[..., None])[..., 0])
    limit = RATE_FRACTION * P.VELOCITY_LIMITS[3:]
    rates *= np.minimum(1.0, 1.0 / np.max(np.abs(rates) / limit, axis=-1, keepdims=True).clip(1e-12))
    joints = q[:, 3:]
    outward = (np.abs(joints) >= P.JOINT_LIMIT - LIMIT_BAND) & (np.sign(rates) == np.sign(joints))
    rates = np.where(outward, 0.0, rates)
    return K_JOINT_RATE * (rates - qd[:, 3:])


class ManualGuidance(Policy):
    """The manual command state and the law that turns it into actions (module docstring)."""

    name = MANUAL

    def __init__(self):
        self._lock = threading.Lock()
        self.active = False
        """``manual`` is the guidance flying: only then are commands accepted."""
        self._held = np.zeros(len(AXES))
        self._goal: np.ndarray | None = None
        self._heading: np.ndarray | None = None
        """The end-effector heading the handle holds [rad], latched when a drag starts (None: not yet)."""
        self._pad = np.zeros(3)
        self._pad_steps = 0
        self._brake_steps = 0
        self.pilot = DEFAULT_PILOT

    def _require_active(self) -> None:
        if not self.active:
            raise ValueError(f"manual commands need the '{MANUAL}' guidance: choose it as the policy first")

    def set_command(self, acceleration) -> np.ndarray:
        """Hold the desired accelerations ``acceleration`` (6,) from the next guidance step
        (:func:`check_command`); a joint commanded here lets go of the handle. Returns them."""
        a = check_command(acceleration)
        self._require_active()
        with self._lock:
            self._held = a
            if a[3:].any():
                self._goal = None
        return a.copy()

    def set_goal(self, point) -> None:
        """Put the handle at ``point`` (2,) [m] (:func:`check_goal`), or let go of it (None)."""
        goal = None if point is None else check_goal(point)
        self._require_active()
        with self._lock:
            if goal is None or self._goal is None:
                self._heading = None
            self._goal = goal

    def press_pad(self, button: str) -> None:
        """A press of pad button ``button`` (a key of :data:`PAD_BUTTONS`, or :data:`BRAKE`)."""
        if button != BRAKE and button not in PAD_BUTTONS:
            raise ValueError(f"unknown pad button {excerpt(button)}; expected one of {[*PAD_BUTTONS, BRAKE]}")
        self._require_active()
        with self._lock:
            if button == BRAKE:
                self._pad[:], self._pad_steps, self._brake_steps = 0.0, 0, PAD_PULSE_STEPS
            else:
                axis, sign = PAD_BUTTONS[button]
                self._pad[:] = 0.0
                self._pad[axis] = sign * P.ACTION_BOUNDS[axis]
                self._pad_steps, self._brake_steps = PAD_PULSE_STEPS, 0

    def set_pilot(self, name) -> str:
        """The name the next manual episodes are listed under (:func:`check_pilot`)."""
        self.pilot = check_pilot(name)
        return self.pilot

    def clear(self) -> None:
        """Let go of everything (a new episode, or another guidance chosen); the pilot stays."""
        with self._lock:
            self._held = np.zeros(len(AXES))
            self._goal = self._heading = None
            self._pad[:], self._pad_steps, self._brake_steps = 0.0, 0, 0

    def state(self) -> dict:
        """The command as plain data: ``active``, ``held`` (6,), ``goal`` (2,) or None, ``pad``
        and ``brake`` steps left, ``pilot``."""
        with self._lock:
            return {
                "active": self.active,
                "held": self._held.tolist(),
                "goal": None if self._goal is None else self._goal.tolist(),
                "pad_steps": self._pad_steps,
                "brake_steps": self._brake_steps,
                "pilot": self.pilot,
            }

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The actions (N, 6) for one guidance step from observations (N, 16); a pad press or a
        brake counts down one step per call."""
        q, qd, _, _ = state_from_observation(obs)
        with self._lock:
            if self._heading is None or self._held[5] != 0.0:  # a turned wrist re-latches the heading
                self._heading = end_effector_angle(q)
            held, goal, heading = self._held.copy(), self._goal, self._heading
            pad = self._pad.copy() if self._pad_steps else np.zeros(3)
            brake = self._brake_steps > 0
            self._pad_steps = max(self._pad_steps - 1, 0)
            self._brake_steps = max(self._brake_steps - 1, 0)
        action = np.zeros((len(q), len(AXES)))
        base = np.where(pad != 0.0, pad, -qd[:, :3] / P.CONTROL_DT if brake else 0.0)
        action[:, :3] = np.where(held[:3] != 0.0, held[:3], base)
        if goal is not None:
            action[:, 3:] = resolved_rate(q, qd, goal, heading)
        action[:, 3:] = np.where(held[3:] != 0.0, held[3:], action[:, 3:])
        return np.clip(action, -P.ACTION_BOUNDS, P.ACTION_BOUNDS)


class ManualSpeed:
    """The speed of a run flown by hand: choosing ``manual`` slows it to :data:`MANUAL_SPEED`;
    choosing another policy gives back the speed it had before, unless a person changed it since."""

    def __init__(self):
        self.before: float | None = None

    def switch(self, clock, was: str, name: str) -> float | None:
        """Set ``clock``'s speed for a switch from policy ``was`` to ``name``: the new speed, or None (unchanged)."""
        if name == MANUAL and was != MANUAL:
            self.before = clock.speed
            return clock.set_speed(MANUAL_SPEED)
        before, self.before = self.before, (self.before if name == MANUAL else None)
        if was == MANUAL and name != MANUAL and before is not None and clock.speed == MANUAL_SPEED:
            return clock.set_speed(before)
        return None


def keys_markdown() -> str:
    """The key map for a person, built from :data:`KEYS` and the bounds."""
    rows = []
    for axis, label in enumerate(AXES):
        plus = next(code for code, (a, s) in KEYS.items() if a == axis and s > 0)
        minus = next(code for code, (a, s) in KEYS.items() if a == axis and s < 0)
        rows.append(
            f"| {label} | **{plus.removeprefix('Key')}** + / **{minus.removeprefix('Key')}** − "
            f"| ±{P.ACTION_BOUNDS[axis]:g} {UNITS[axis]} |"
        )
    return "| axis | keys | held key commands |\n|---|---|---|\n" + "\n".join(rows)
