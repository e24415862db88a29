"""Evaluation conditions: the laboratory's imperfections that the training model leaves out.

The paper (Discussion) lists what its simulator did not model and the hardware had. Each
condition here is a frozen :class:`Realism`, defined once, that puts a physically stated size on
some of them; ``docs/realism.md`` gives every number and where it comes from. The analytic model
(:class:`sim.env.CaptureEnv`) applies the sensing and target conditions; the pymunk twin
(:class:`sim.twin.TwinWorld`, through :mod:`sim.twin.lab.physics`) applies all of them.

Sensing and target (both simulators)
-------------------------------------
* **Sensor noise**: independent Gaussian noise on every measured quantity at every guidance
  step: the motion-capture poses of the chaser base and the target (position, attitude), the
  arm's joint encoders, and the rates derived from them. The measured state is what both the
  policy (its observation) and the feed-forward controller (gate, M(q), C(q, qd)) see, as on
  the hardware; the physics moves on the true state.
* **Actuation delay**: the action computed from the observation at step k is applied over
  step k + d (d guidance steps of 0.2 s); the first d steps of an episode apply zero.
* **Target mass and inertia errors**: per episode, the target's mass and moment of inertia
  are scaled by independent uniform factors in [1 - s, 1 + s]. In the analytic model the
  target's motion is prescribed, so this changes the momentum of the system, hence the
  capture reward's momentum term and the post-capture spin, not the approach itself; in the
  twin the target's body has the drawn mass and inertia.
* **Target spin range**: the half range of the target-spin draw of Table 3 [rad/s].

Lab physics (the twin only)
---------------------------
* **Discrete thrusters** (:mod:`sim.twin.lab.thrusters`): the base's force and torque come from eight
  on/off thrusters with a minimum impulse bit, pulse-width modulated over a period, through a
  control allocation; optionally the supply pressure drops as more thrusters open.
* **Plume impingement** (:mod:`sim.twin.lab.plume`): the chaser's jets push the target inside their cones.
* **Table slope**: a constant acceleration of every body along a direction of the table.
* **Air-bearing drag**: every body's linear and angular velocity decays at one rate [1/s].
* **Joint friction**: Coulomb and viscous torques at the arm's three joints.
* **Centre-of-mass offsets**: each platform's centre of mass sits off its geometric centre,
  which is what the motion capture tracks, the thrusters are laid out about and the
  controller takes for the centre of mass.

Bad values raise ``ValueError`` naming the field and the value (:meth:`Realism.__post_init__`,
the one rule for every way in: names, the CLI, the live world, the web API).
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import numpy as np

from sim import params as P

MAX_ACTION_DELAY_STEPS = 10
"""Longest actuation delay accepted [guidance steps] (2 s)."""
MAX_TARGET_SPIN_HALF_RANGE = math.radians(30.0)
"""Widest target-spin draw accepted [rad/s]."""
MAX_PLUME_AVOIDANCE = 10.0
"""Largest plume-avoidance weight accepted [-] (at 10 the chaser can hardly brake toward the target)."""


@dataclass(frozen=True)
class Level:
    """What a field of :class:`Realism` accepts: a kind (``number``, ``count``, ``switch`` or a
    ``vectorN``), an inclusive range [low, high] (``low`` excluded when ``positive``) and its unit."""

    kind: str
    low: float = 0.0
    high: float = math.inf
    unit: str = ""
    positive: bool = False

    @property
    def size(self) -> int | None:
        return int(self.kind[len("vector") :]) if self.kind.startswith("vector") else None


LEVELS = {
    "position_noise": Level("number", 0.0, 0.1, "m"),
    "attitude_noise": Level("number", 0.0, 0.2, "rad"),
    "joint_noise": Level("number", 0.0, 0.2, "rad"),
    "velocity_noise": Level("number", 0.0, 0.1, "m/s"),
    "attitude_rate_noise": Level("number", 0.0, 0.2, "rad/s"),
    "joint_rate_noise": Level("number", 0.0, 0.2, "rad/s"),
    "action_delay_steps": Level("count", 0, MAX_ACTION_DELAY_STEPS, "guidance steps"),
    "target_mass_spread": Level("number", 0.0, 0.99, "-"),
    "target_spin_half_range": Level("number", 0.0, MAX_TARGET_SPIN_HALF_RANGE, "rad/s"),
    "discrete_thrusters": Level("switch"),
    "thruster_force": Level("number", 0.0, 2.0, "N", positive=True),
    "minimum_impulse_bit": Level("number", 0.0, 0.05, "N s"),
    "modulation_period": Level("number", 0.0, P.CONTROL_DT, "s", positive=True),
    "pressure_drop": Level("number", 0.0, 1.0, "-"),
    "plume_efficiency": Level("number", 0.0, 1.0, "-"),
    "plume_half_angle": Level("number", 0.0, math.radians(45.0), "rad", positive=True),
    "plume_avoidance": Level("number", 0.0, MAX_PLUME_AVOIDANCE, "-"),
    "table_slope": Level("number", 0.0, 0.01, "m/s^2"),
    "table_slope_direction": Level("number", -math.pi, math.pi, "rad"),
    "bearing_drag_rate": Level("number", 0.0, 1.0, "1/s"),
    "joint_coulomb_friction": Level("vector3", 0.0, 0.05, "N m"),
    "joint_viscous_friction": Level("vector3", 0.0, 0.1, "N m s/rad"),
    "chaser_com_offset": Level("vector2", -0.05, 0.05, "m"),
    "target_com_offset": Level("vector2", -0.05, 0.05, "m"),
}
"""The accepted levels of every setting of :class:`Realism` (for validation and for interfaces)."""

TWIN_PHYSICS = (
    "discrete_thrusters",
    "pressure_drop",
    "plume_efficiency",
    "plume_avoidance",
    "table_slope",
    "bearing_drag_rate",
    "joint_coulomb_friction",
    "joint_viscous_friction",
    "chaser_com_offset",
    "target_com_offset",
)
"""Settings that switch on physics only the twin has (off at their default)."""


def _is_real(value) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)


@dataclass(frozen=True)
class Realism:
    """One evaluation condition, every imperfection off by default. Noise values are standard
    deviations, per guidance step; :data:`LEVELS` gives each field's range and unit.

    Attributes
    ----------
    name, description: how the condition is called and what a person reads about it.
    position_noise: on x, y of the chaser base and the target [m].
    attitude_noise: on the chaser's and the target's attitudes [rad].
    joint_noise: on q1, q2, q3 [rad].
    velocity_noise: on the base's linear velocity [m/s] (the target's is not observed).
    attitude_rate_noise: on the chaser's and the target's angular rates [rad/s].
    joint_rate_noise: on the joint rates [rad/s].
    action_delay_steps: actuation delay [guidance steps of 0.2 s].
    target_mass_spread: s, target mass and inertia factors drawn in [1 - s, 1 + s] [-].
    target_spin_half_range: half range of the target-spin draw [rad/s].
    discrete_thrusters: the base's force and torque come from the on/off thrusters.
    thruster_force: thrust of one open thruster at full supply pressure [N].
    minimum_impulse_bit: smallest impulse of one thruster pulse [N s].
    modulation_period: pulse-width modulation period [s]; divides the 0.2 s guidance step.
    pressure_drop: kappa: with n thrusters open each gives F (1 + kappa) / (1 + kappa n) [-]
        (acts on discrete thrusters only).
    plume_efficiency: eta, the share of the intercepted jet momentum the target takes up [-]
        (0: no plume). The jets are the allocated thrusters' (continuous duties without
        discrete_thrusters).
    plume_half_angle: half angle of a jet's cone [rad].
    plume_avoidance: lambda, the allocation's weight against the duties of the jets whose cone
        can meet the target [-] (0: off; a controller setting, not an imperfection; the twin's
        allocation, :class:`sim.twin.lab.thrusters.Allocator`; docs/realism.md, "Plume avoidance").
    table_slope: g sin(slope), the acceleration of every body down the table [m/s^2].
    table_slope_direction: direction of that acceleration in the table frame, from +x [rad].
    bearing_drag_rate: k, every body's linear and angular velocity decays as exp(-k t) [1/s].
    joint_coulomb_friction: Coulomb friction torque at joints 1..3 (3,) [N m].
    joint_viscous_friction: viscous friction at joints 1..3 (3,) [N m s/rad].
    chaser_com_offset, target_com_offset: each platform's centre of mass in its body frame,
        from its geometric centre (2,) [m].
    """

    name: str
    description: str
    position_noise: float = 0.0
    attitude_noise: float = 0.0
    joint_noise: float = 0.0
    velocity_noise: float = 0.0
    attitude_rate_noise: float = 0.0
    joint_rate_noise: float = 0.0
    action_delay_steps: int = 0
    target_mass_spread: float = 0.0
    target_spin_half_range: float = P.RESET_HALF_RANGE["qd_t"]
    discrete_thrusters: bool = False
    thruster_force: float = P.THRUSTER_FORCE
    minimum_impulse_bit: float = P.MINIMUM_IMPULSE_BIT
    modulation_period: float = P.THRUSTER_MODULATION_PERIOD
    pressure_drop: float = 0.0
    plume_efficiency: float = 0.0
    plume_half_angle: float = P.PLUME_HALF_ANGLE
    plume_avoidance: float = 0.0
    table_slope: float = 0.0
    table_slope_direction: float = 0.0
    bearing_drag_rate: float = 0.0
    joint_coulomb_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    joint_viscous_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    chaser_com_offset: tuple[float, float] = (0.0, 0.0)
    target_com_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if not isinstance(self.name, str) or not isinstance(self.description, str):
            raise ValueError(f"realism name and description must be text, got {self.name!r}, {self.description!r}")
        for f in fields(self):
            if f.name in LEVELS:
                object.__setattr__(self, f.name, self._checked(f.name, getattr(self, f.name), LEVELS[f.name]))
        ratio = P.CONTROL_DT / self.modulation_period
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            self._refuse("modulation_period", self.modulation_period, f"a whole fraction of the {P.CONTROL_DT} s step")
        if self.minimum_impulse_bit / self.thruster_force > self.modulation_period:
            self._refuse(
                "minimum_impulse_bit",
                self.minimum_impulse_bit,
                f"at most thruster_force x modulation_period = {self.thruster_force * self.modulation_period:g} N s",
            )

    def _refuse(self, field: str, value, requirement: str):
        raise ValueError(f"realism {self.name!r}: {field} must be {requirement}, got {reprlib.repr(value)}")

    def _checked(self, field: str, value, level: Level):
        if level.kind == "switch":
            if not isinstance(value, bool | np.bool_):
                self._refuse(field, value, "true or false")
            return bool(value)
        span = f"in {'(' if level.positive else '['}{level.low:g}, {level.high:g}] {level.unit}"
        if level.size is not None:
            items = tuple(value) if isinstance(value, list | tuple | np.ndarray) else None
            if items is None or len(items) != level.size or not all(_is_real(v) for v in items):
                self._refuse(field, value, f"{level.size} numbers {span}")
            for v in items:
                if not (math.isfinite(v) and level.low <= v <= level.high):
                    self._refuse(field, value, f"{level.size} finite numbers each {span}")
            return tuple(float(v) for v in items)
        if not _is_real(value) or not math.isfinite(value):
            self._refuse(field, value, f"a finite number {span}")
        if level.kind == "count" and int(value) != value:
            self._refuse(field, value, f"an integer {span}")
        if not (level.low <= value <= level.high) or (level.positive and value <= level.low):
            self._refuse(field, value, f"{span}")
        return int(value) if level.kind == "count" else float(value)

    # ------------------------------------------------------------------ reading it
    def with_changes(self, **changes) -> Realism:
        """A validated copy with some settings changed (``name``/``description`` included; a changed
        copy not given a name is called ``"custom"``); an unknown setting raises ValueError naming it."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError(f"unknown realism setting(s) {unknown}; expected some of {sorted(known)}")
        if changes and "name" not in changes:
            changes["name"] = "custom"
        return replace(self, **changes)

    def settings(self) -> dict:
        """Every setting (JSON-ready: tuples as lists), name and description included."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

    @property
    def twin_physics(self) -> tuple[str, ...]:
        """The settings switched on here that only the pymunk twin applies."""
        ideal = REALISM["ideal"]
        on = tuple(f for f in TWIN_PHYSICS if getattr(self, f) != getattr(ideal, f))
        return on if self.discrete_thrusters else tuple(f for f in on if f != "pressure_drop")

    @property
    def thrusters_used(self) -> bool:
        """The allocation runs: discrete thrusters, or jets for the plume."""
        return self.discrete_thrusters or self.plume_efficiency > 0

    @property
    def slope_acceleration(self) -> tuple[float, float]:
        """The table slope's acceleration of every body (2,) [m/s^2]."""
        if self.table_slope == 0:
            return (0.0, 0.0)
        a, d = self.table_slope, self.table_slope_direction
        return (a * math.cos(d), a * math.sin(d))

    @property
    def noisy(self) -> bool:
        """Whether any measurement carries noise."""
        return any(
            getattr(self, k) > 0
            for k in (
                "position_noise",
                "attitude_noise",
                "joint_noise",
                "velocity_noise",
                "attitude_rate_noise",
                "joint_rate_noise",
            )
        )

    def state_noise_std(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Standard deviations of the noise on ``q`` (6,), ``qd`` (6,), ``target_pose`` (3,) and
        ``target_vel`` (3,), in their units."""
        pos, att, joint = self.position_noise, self.attitude_noise, self.joint_noise
        vel, rate, joint_rate = self.velocity_noise, self.attitude_rate_noise, self.joint_rate_noise
        return (
            np.array([pos, pos, att, joint, joint, joint]),
            np.array([vel, vel, rate, joint_rate, joint_rate, joint_rate]),
            np.array([pos, pos, att]),
            np.array([0.0, 0.0, rate]),
        )

    def measure(self, rng: np.random.Generator, q, qd, target_pose, target_vel):
        """The measured state: each of ``q``, ``qd`` (N, 6), ``target_pose``, ``target_vel`` (N, 3)
        plus its noise draw (new arrays; the inputs are returned as they are without noise)."""
        if not self.noisy:
            return q, qd, target_pose, target_vel
        stds = self.state_noise_std()
        return tuple(
            x + rng.normal(size=x.shape) * std for x, std in zip((q, qd, target_pose, target_vel), stds, strict=True)
        )

    def draw_target_scales(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Per-episode factors (n, 2) on the target's mass and inertia (ones without spread)."""
        if self.target_mass_spread == 0:
            return np.ones((n, 2))
        s = self.target_mass_spread
        return rng.uniform(1.0 - s, 1.0 + s, size=(n, 2))


def realism_generator(seed: int | None) -> np.random.Generator:
    """The generator of a condition's random draws (noise, target factors) for a simulator seeded
    with ``seed``: its own stream, so a seed gives the same starts under every condition."""
    return np.random.default_rng(None if seed is None else [seed, 1])


class ActionDelay:
    """The actuation delay line of N environments: actions wait ``steps`` guidance steps.

    ``pending`` (steps, N, 6) holds the waiting actions, oldest first (zeros at the start).
    """

    def __init__(self, steps: int, n: int):
        self.pending = np.zeros((steps, n, 6))

    def __call__(self, actions: np.ndarray) -> np.ndarray:
        """Queue ``actions`` (N, 6); return the ones to apply now (themselves without delay)."""
        if not len(self.pending):
            return actions
        applied = self.pending[0].copy()
        self.pending[:-1] = self.pending[1:]
        self.pending[-1] = actions
        return applied

    def clear(self, mask=slice(None)) -> None:
        """Forget the waiting actions of the environments in ``mask``."""
        self.pending[:, mask] = 0.0


# The laboratory's values, each defined once (docs/realism.md gives their sources).
LAB_SENSOR_NOISE = dict(
    position_noise=0.005,
    attitude_noise=math.radians(0.5),
    joint_noise=math.radians(0.2),
    velocity_noise=0.005,
    attitude_rate_noise=math.radians(0.5),
    joint_rate_noise=math.radians(0.2),
)
LAB_DELAY = dict(action_delay_steps=1)
LAB_TARGET_MASS = dict(target_mass_spread=0.2)
LAB_THRUSTERS = dict(discrete_thrusters=True)
LAB_PRESSURE_DROP = dict(discrete_thrusters=True, pressure_drop=0.1)
LAB_PLUME = dict(plume_efficiency=0.5)
LAB_SLOPE = dict(table_slope=1e-4, table_slope_direction=math.radians(-135.0))
LAB_BEARING_DRAG = dict(bearing_drag_rate=1e-3)
LAB_JOINT_FRICTION = dict(
    joint_coulomb_friction=tuple(0.05 * P.EFFORT_LIMITS[3:]),
    joint_viscous_friction=tuple(0.05 * P.EFFORT_LIMITS[3:] / P.VELOCITY_LIMITS[3:]),
)
LAB_COM_OFFSET = dict(chaser_com_offset=(0.004, -0.003), target_com_offset=(-0.003, 0.004))

_ms = 1e3 * P.MINIMUM_IMPULSE_BIT
REALISM = {
    r.name: r
    for r in (
        Realism("ideal", "the training model as it is"),
        Realism(
            "sensor_noise",
            "motion-capture and encoder noise: 5 mm and 0.5 deg on poses, 0.2 deg on joints, "
            "5 mm/s, 0.5 deg/s and 0.2 deg/s on the rates",
            **LAB_SENSOR_NOISE,
        ),
        Realism("delay", "a 0.2 s actuation delay (one guidance step)", **LAB_DELAY),
        Realism(
            "target_mass",
            f"target mass and inertia each off by up to {100 * LAB_TARGET_MASS['target_mass_spread']:.0f} %",
            **LAB_TARGET_MASS,
        ),
        Realism(
            "wide_spin",
            "target spin drawn in +/-15 deg/s, beyond the +/-10 deg/s of training",
            target_spin_half_range=math.radians(15.0),
        ),
        Realism(
            "thrusters",
            f"eight on/off thrusters of {P.THRUSTER_FORCE} N per platform, {_ms:.2f} mN s minimum impulse bit, "
            f"{P.THRUSTER_MODULATION_PERIOD} s modulation, allocated by bounded least squares",
            **LAB_THRUSTERS,
        ),
        Realism(
            "pressure_drop",
            f"the thrusters, with the supply pressure dropping as more open (kappa {LAB_PRESSURE_DROP['pressure_drop']})",
            **LAB_PRESSURE_DROP,
        ),
        Realism(
            "plume",
            f"the chaser's jets push the target inside {math.degrees(P.PLUME_HALF_ANGLE):.0f} deg cones "
            f"(efficiency {LAB_PLUME['plume_efficiency']})",
            **LAB_PLUME,
        ),
        Realism("slope", f"the table slopes: {LAB_SLOPE['table_slope']:g} m/s^2 on every body", **LAB_SLOPE),
        Realism(
            "bearing_drag",
            f"air-bearing drag: velocities decay at {LAB_BEARING_DRAG['bearing_drag_rate']:g} 1/s",
            **LAB_BEARING_DRAG,
        ),
        Realism(
            "joint_friction",
            "Coulomb and viscous friction at the arm's joints, 5 % of their torques",
            **LAB_JOINT_FRICTION,
        ),
        Realism("com_offset", "each platform's centre of mass 5 mm off its geometric centre", **LAB_COM_OFFSET),
        Realism(
            "spot-lab",
            "all of the laboratory's imperfections at once: sensor noise, delay, thrusters with pressure drop, "
            "plume, slope, bearing drag, joint friction, centre-of-mass offsets",
            **LAB_SENSOR_NOISE,
            **LAB_DELAY,
            **LAB_PRESSURE_DROP,
            **LAB_PLUME,
            **LAB_SLOPE,
            **LAB_BEARING_DRAG,
            **LAB_JOINT_FRICTION,
            **LAB_COM_OFFSET,
        ),
    )
}
"""The named evaluation conditions: ``ideal``, each imperfection alone, and ``spot-lab`` (all of the lab's)."""

LAB_IMPERFECTIONS = (
    "sensor_noise",
    "delay",
    "thrusters",
    "pressure_drop",
    "plume",
    "slope",
    "bearing_drag",
    "joint_friction",
    "com_offset",
)
"""The single conditions that ``spot-lab`` combines."""


def get_realism(realism: str | Realism) -> Realism:
    """A condition by name (or itself); unknown names raise ValueError listing the known ones."""
    if isinstance(realism, Realism):
        return realism
    try:
        return REALISM[realism]
    except (KeyError, TypeError):
        raise ValueError(f"unknown realism condition {realism!r}; expected one of {sorted(REALISM)}") from None


def configured_realism(current: Realism, bundle: str | None = None, changes: Mapping | None = None) -> Realism:
    """The condition a person or a script asks for: the named ``bundle`` (``current`` without one)
    with ``changes`` to its levels (names of :data:`LEVELS`, values in their units), validated.

    The one rule of every live way in (the web API, the viewer's panel): ValueError naming the bad
    bundle, setting or value, and nothing is built. A result whose imperfections equal a named
    condition's carries that name (switching everything off is ``ideal`` again; the plume avoidance, a
    controller setting, may differ), any other is ``custom``."""
    base = current if bundle is None else get_realism(bundle)
    if not isinstance(base, Realism):
        raise ValueError(f"expected a realism condition, got {base!r}")
    changes = {} if changes is None else changes
    if not isinstance(changes, Mapping):
        raise ValueError(f"realism settings must map setting names to values, got {reprlib.repr(changes)}")
    unknown = sorted(str(k) for k in changes if k not in LEVELS)
    if unknown:
        raise ValueError(f"unknown realism setting(s) {reprlib.repr(unknown)}; expected some of {sorted(LEVELS)}")
    if not changes:
        return base
    condition = base.with_changes(**changes)

    def imperfections(r: Realism) -> dict:
        return {k: v for k, v in r.settings().items() if k in LEVELS and k != "plume_avoidance"}

    wanted = imperfections(condition)
    for named in REALISM.values():
        if imperfections(named) == wanted:
            if named.plume_avoidance == condition.plume_avoidance:
                return named
            return named.with_changes(name=named.name, plume_avoidance=condition.plume_avoidance)
    return condition
