"""Training-time randomisation of the lab's imperfections in the analytic model.

An evaluation condition of :mod:`sim.realism` applies one fixed strength to every episode. For
training, :class:`Randomisation` instead gives each imperfection a range of strengths: at every
reset each environment draws, per imperfection, a factor f ~ U(0, f_max) on the laboratory's
value of it (the ``LAB_*`` dicts of :mod:`sim.realism`, defined once there), so that the policy
sees the ideal model, the lab and everything in between and beyond (``docs/training.md``, "v3").
With ``fixed`` every environment gets f = f_max exactly (a strength sweep, or a test).

Imperfections (each a field of :class:`Randomisation`, its f_max; 0 = off):

* ``sensor_noise``: every standard deviation of ``LAB_SENSOR_NOISE`` times f.
* ``action_delay``: ``round(f * LAB_DELAY['action_delay_steps'])`` guidance steps of delay.
* ``target_mass``: target mass and inertia factors in [1 - s, 1 + s], s = f *
  ``LAB_TARGET_MASS['target_mass_spread']``.
* ``joint_friction``: Coulomb and viscous torques at the three joints, f times
  ``LAB_JOINT_FRICTION``, as a generalised force inside the RK4 integration
  (:func:`external_force`); the Coulomb term is smoothed as c tanh(qd / v_s) with v_s =
  :data:`sim.params.COULOMB_SMOOTHING_SPEED` (the twin's motor holds a joint exactly; here one
  held below its Coulomb torque creeps at a fraction of v_s).
* ``table_slope``: every body, the target's included, accelerates at f x ``LAB_SLOPE['table_slope']``
  along a direction drawn per episode uniformly in [-pi, pi) (``LAB_SLOPE``'s own with ``fixed``).
* ``bearing_drag``: every body's velocities decay at f x ``LAB_BEARING_DRAG['bearing_drag_rate']``.
* ``thruster_quantisation``: the base's force and torque come from the eight on/off thrusters,
  allocated per modulation period with a minimum impulse bit of f x
  :data:`sim.params.MINIMUM_IMPULSE_BIT` (:mod:`sim.thruster_allocation`).
* ``plume``: the jets push the target with an efficiency of f x ``LAB_PLUME['plume_efficiency']``;
  the target, prescribed without it, becomes a free body pushed along them (:mod:`sim.thrust_effects`).
* ``com_offset``: each platform's centre of mass f x ``LAB_COM_OFFSET``'s distance off its geometric
  centre, in a direction drawn per episode and per platform uniformly (the lab's own with ``fixed``):
  the target spins about it, so its geometric centre circles it, and the base's force acts
  through it.

A uniform acceleration g of every body is the generalised force M(q) [g, 0, 0, 0, 0] on the
chaser, and a drag -k m v, -k I w on each body is -k M(q) qd (``docs/realism.md``, "In the analytic
model"); the target, whose motion the analytic model prescribes, then moves under both exactly.

The draws use their own generator (:func:`randomisation_generator`), so with every f_max at
zero nothing is drawn and the environment is the unrandomised one bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from sim import params as P
from sim.dynamics import mass_times
from sim.kinematics import rotate
from sim.realism import (
    LAB_BEARING_DRAG,
    LAB_COM_OFFSET,
    LAB_DELAY,
    LAB_JOINT_FRICTION,
    LAB_PLUME,
    LAB_SENSOR_NOISE,
    LAB_SLOPE,
    LAB_TARGET_MASS,
    LEVELS,
    Realism,
)

MAX_FACTOR = 5.0
"""Largest accepted f_max [-] (and never past the level range of :data:`sim.realism.LEVELS`)."""
MAX_FRICTION_FACTOR = 3.0
"""Largest accepted ``joint_friction`` f_max [-]: the smoothed Coulomb term's stiffness c / v_s
stays inside RK4's stability bound at the env's default 0.1 s sub-step (h c / (v_s I) <= 2.6 on
joint 2, the stiffest)."""

_LAB_VALUES = {
    "sensor_noise": LAB_SENSOR_NOISE,
    "action_delay": LAB_DELAY,
    "target_mass": LAB_TARGET_MASS,
    "joint_friction": LAB_JOINT_FRICTION,
    "table_slope": {"table_slope": LAB_SLOPE["table_slope"]},
    "bearing_drag": LAB_BEARING_DRAG,
    "thruster_quantisation": {"minimum_impulse_bit": P.MINIMUM_IMPULSE_BIT},
    "plume": LAB_PLUME,
    "com_offset": LAB_COM_OFFSET,
}
"""For every field of :class:`Randomisation`, the lab values of :mod:`sim.realism` it scales."""

LAB_NOISE_STD = Realism("lab noise", "the lab's sensor noise", **LAB_SENSOR_NOISE).state_noise_std()
"""The lab's noise standard deviations on ``q`` (6,), ``qd`` (6,), ``target_pose`` (3,) and
``target_vel`` (3,), in their units (:meth:`sim.realism.Realism.state_noise_std` of ``LAB_SENSOR_NOISE``)."""
LAB_COULOMB = np.array(LAB_JOINT_FRICTION["joint_coulomb_friction"])
"""The lab's Coulomb torques at joints 1..3 (3,) [N m]."""
LAB_VISCOUS = np.array(LAB_JOINT_FRICTION["joint_viscous_friction"])
"""The lab's viscous coefficients at joints 1..3 (3,) [N m s/rad]."""


@dataclass(frozen=True)
class Randomisation:
    """Per-episode strength ranges: each number is f_max [-], factors drawn in U(0, f_max) on the
    lab's value of that imperfection (module docstring); ``fixed``: f = f_max in every episode.
    All zero: no randomisation."""

    sensor_noise: float = 0.0
    action_delay: float = 0.0
    target_mass: float = 0.0
    joint_friction: float = 0.0
    table_slope: float = 0.0
    bearing_drag: float = 0.0
    thruster_quantisation: float = 0.0
    plume: float = 0.0
    com_offset: float = 0.0
    fixed: bool = False

    def __post_init__(self):
        if not isinstance(self.fixed, bool | np.bool_):
            raise ValueError(f"randomisation fixed must be true or false, got {self.fixed!r}")
        for name in FACTORS:
            value = getattr(self, name)
            top = MAX_FRICTION_FACTOR if name == "joint_friction" else MAX_FACTOR
            if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
                raise ValueError(f"randomisation {name} must be a number in [0, {top:g}], got {value!r}")
            if not (math.isfinite(value) and 0.0 <= value <= top):
                raise ValueError(f"randomisation {name} must be in [0, {top:g}], got {value!r}")
            for setting, lab in _LAB_VALUES[name].items():
                level, largest = LEVELS[setting], float(np.max(np.abs(lab)))
                if value * largest > level.high:
                    raise ValueError(
                        f"randomisation {name} = {value!r} puts {setting} at {value * largest:g} {level.unit}, "
                        f"past its largest accepted {level.high:g}"
                    )
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, "fixed", bool(self.fixed))

    @property
    def active(self) -> bool:
        """Whether anything is randomised."""
        return any(getattr(self, name) > 0 for name in FACTORS)

    @property
    def forces(self) -> bool:
        """Whether a generalised force acts inside the integration (friction, slope or drag)."""
        return self.joint_friction > 0 or self.table_slope > 0 or self.bearing_drag > 0

    @property
    def in_periods(self) -> bool:
        """Whether a guidance step is flown in modulation periods (thrusters, plume or offsets)."""
        return self.thruster_quantisation > 0 or self.plume > 0 or self.com_offset > 0

    @property
    def max_delay_steps(self) -> int:
        """The longest delay a draw can give [guidance steps]."""
        return int(np.rint(self.action_delay * LAB_DELAY["action_delay_steps"]))

    def as_dict(self) -> dict:
        return asdict(self)

    def check_compatible(self, realism: Realism) -> None:
        """Refuse (ValueError) a condition that fixes an imperfection randomised here."""
        clashes = [
            name
            for name, on in (
                ("sensor_noise", realism.noisy),
                ("action_delay", realism.action_delay_steps > 0),
                ("target_mass", realism.target_mass_spread > 0),
            )
            if on and getattr(self, name) > 0
        ]
        if clashes:
            raise ValueError(
                f"realism {realism.name!r} fixes {', '.join(clashes)}, which the randomisation also draws; "
                "use one or the other"
            )

    def draw(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Factors (n, 9) in :data:`FACTORS` order, each U(0, f_max) (f_max itself when ``fixed``; a
        field at zero gives zeros, no draw), and the slope directions (n,) [rad]."""
        out = np.zeros((n, len(FACTORS)))
        for j, name in enumerate(FACTORS):
            if (top := getattr(self, name)) > 0:
                out[:, j] = top if self.fixed else rng.uniform(0.0, top, size=n)
        direction = np.full(n, LAB_SLOPE["table_slope_direction"])
        if self.table_slope > 0 and not self.fixed:
            direction = rng.uniform(-math.pi, math.pi, size=n)
        return out, direction

    def draw_offsets(self, rng: np.random.Generator, factors: np.ndarray) -> np.ndarray:
        """Centre-of-mass offsets (n, 2, 2) [m]: the chaser's and the target's, each in its body frame,
        ``LAB_COM_OFFSET``'s vectors times the factor and turned by an angle drawn in [-pi, pi) per
        platform (not turned with ``fixed``)."""
        lab = np.array([LAB_COM_OFFSET["chaser_com_offset"], LAB_COM_OFFSET["target_com_offset"]])
        f = factors[:, FACTORS.index("com_offset"), None, None]
        if self.fixed or self.com_offset == 0:
            return f * lab[None]
        turn = rng.uniform(-math.pi, math.pi, size=(len(factors), 2))
        return f * rotate(turn, lab)


FACTORS = tuple(f.name for f in fields(Randomisation) if f.name != "fixed")
"""The randomised imperfections, in the column order of the drawn factors."""
NO_RANDOMISATION = Randomisation()
"""Nothing randomised (the default of :class:`sim.env.CaptureEnv`)."""


def randomisation_generator(seed: int | None) -> np.random.Generator:
    """The generator of the randomisation's draws for a simulator seeded with ``seed``: its own
    stream, apart from the starts' and the realism condition's."""
    return np.random.default_rng(None if seed is None else [seed, 2])


def slope_accelerations(factors: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Every body's slope acceleration (N, 2) [m/s^2] from the factors (N, 9) and directions (N,)."""
    a = factors[:, FACTORS.index("table_slope")] * LAB_SLOPE["table_slope"]
    return a[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)


def drag_rates(factors: np.ndarray) -> np.ndarray:
    """Every body's drag rate k (N,) [1/s] from the factors (N, 9)."""
    return factors[:, FACTORS.index("bearing_drag")] * LAB_BEARING_DRAG["bearing_drag_rate"]


def impulse_bits(factors: np.ndarray) -> np.ndarray:
    """Each env's minimum impulse bit (N,) [N s] from the factors (N, 9) (0: the ideal base force)."""
    return factors[:, FACTORS.index("thruster_quantisation")] * P.MINIMUM_IMPULSE_BIT


def plume_efficiencies(factors: np.ndarray) -> np.ndarray:
    """Each env's plume efficiency (N,) [-] from the factors (N, 9) (0: no plume)."""
    return factors[:, FACTORS.index("plume")] * LAB_PLUME["plume_efficiency"]


def external_force(factors: np.ndarray, direction: np.ndarray):
    """The generalised force (q, qd) -> (N, 6) [N, N m] of the friction, slope and drag of the
    factors (N, 9) and slope directions (N,), for :func:`sim.dynamics.integrate`."""
    friction = factors[:, FACTORS.index("joint_friction"), None]
    coulomb, viscous = friction * LAB_COULOMB, friction * LAB_VISCOUS
    uniform = np.zeros((len(factors), 6))
    uniform[:, :2] = slope_accelerations(factors, direction)
    k = drag_rates(factors)[:, None]

    def force(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        out = mass_times(q, uniform - k * qd)
        out[:, 3:] -= coulomb * np.tanh(qd[:, 3:] / P.COULOMB_SMOOTHING_SPEED) + viscous * qd[:, 3:]
        return out

    return force


def advance_target(
    target_pose: np.ndarray,
    target_vel: np.ndarray,
    g: np.ndarray,
    k: np.ndarray,
    dt: float,
    angular: np.ndarray | None = None,
) -> None:
    """Move the free target (pose and velocity (N, 3), in place) over ``dt`` [s] under the slope
    acceleration ``g`` (N, 2) [m/s^2] (and any other constant one of its centre of mass), the
    angular acceleration ``angular`` (N,) [rad/s^2] if given and the drag rate ``k`` (N,) [1/s],
    exactly: v' = g - k v. The pose is its centre of mass' (:func:`advance_offset_target`)."""
    decay = np.exp(-k * dt)
    # (1 - e^(-k dt)) / k, and its k -> 0 limit dt
    span = np.divide(-np.expm1(-k * dt), k, out=np.full_like(k, dt), where=k > 0)
    # integral of the slope's velocity gain over the step: (dt - span) / k, limit dt^2 / 2
    ramp = np.divide(dt - span, k, out=np.full_like(k, 0.5 * dt * dt), where=k > 0)
    accel = np.zeros_like(target_vel)
    accel[:, :2] = g
    if angular is not None:
        accel[:, 2] = angular
    target_pose += target_vel * span[:, None] + accel * ramp[:, None]
    target_vel *= decay[:, None]
    target_vel += accel * span[:, None]


def advance_offset_target(target_pose, target_vel, g, k, dt, angular, offset) -> None:
    """:func:`advance_target` for a target whose centre of mass sits at ``offset`` (N, 2) [m] in its
    body frame: ``target_pose`` (N, 3) is its geometric centre's (the docking port's frame), which
    circles the centre of mass as it spins; ``target_vel`` (N, 3) is the centre of mass'."""
    target_pose[:, :2] += rotate(target_pose[:, 2], offset)
    advance_target(target_pose, target_vel, g, k, dt, angular)
    target_pose[:, :2] -= rotate(target_pose[:, 2], offset)


class VariableDelay:
    """Actuation delay lines of N environments, each with its own delay d_i in 0..``max_steps``.

    ``history`` (max_steps + 1, N, 6): row k holds the action queued k steps ago (zeros at an
    episode's start), so env i applies ``history[d_i, i]``; with d_i = 0 that is its own action.
    """

    def __init__(self, max_steps: int, n: int):
        self.history = np.zeros((max_steps + 1, n, 6))
        self.steps = np.zeros(n, dtype=np.int64)
        self._rows = np.arange(n)

    def __call__(self, actions: np.ndarray) -> np.ndarray:
        """Queue ``actions`` (N, 6); return the ones to apply now (N, 6)."""
        self.history[1:] = self.history[:-1].copy()
        self.history[0] = actions
        return self.history[self.steps, self._rows]

    def set(self, mask, steps: np.ndarray) -> None:
        """Give the environments in ``mask`` the delays ``steps`` and forget their waiting actions."""
        self.steps[mask] = steps
        self.history[:, mask] = 0.0
