"""The panel's "Lab" tab: switch the lab's imperfections of the live twin on and off in front of a
class (:mod:`sim.realism`, ``docs/realism.md``), and the Readouts tab's tracking-error table.

A bundle dropdown (``ideal``, each imperfection alone, ``spot-lab``) and, per imperfection, a
checkbox and its levels. A checkbox switches its imperfection on at the lab's values with the levels
shown, or off (the ideal twin's values); a level moves the condition while its imperfection is on.
Every change goes through :meth:`app.session.live.LiveSession.set_realism`, whose rule
(:func:`sim.realism.configured_realism`) is also what the viewer guard checks a tab's value with
and what the web API checks ``POST /api/realism`` with. Levels are shown in the units a person
reads (mm/s², degrees, multiples of the lab's values); inside they are SI and radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import viser

from app.session.limits import excerpt
from app.session.live import LiveSession
from sim import params as P
from sim.controller import MAX_TRACKING_GAIN, check_tracking_gain
from sim.realism import LAB_SENSOR_NOISE, LEVELS, REALISM, Realism, configured_realism

IDEAL = REALISM["ideal"]
TRACKING_LABEL = "Tracking feedback k"
TRACKING_STEP = 0.1
"""Step of the Lab tab's tracking-feedback slider (docs/realism.md measured k = 0.2, 0.3, 0.5 and 0.8)."""
RELATIVE_LEVEL_MAX = 20.0
"""Largest multiple of the lab's values a "× the lab's" level offers (below every setting's own bound)."""


def _flat(value) -> tuple:
    return value if isinstance(value, tuple) else (value,)


def _number(label: str, value) -> float:
    """The rule of a level's box: a real number (the condition's rule checks its range)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{label}: expected a number, got {excerpt(value)}")
    return float(value)


@dataclass(frozen=True)
class Dial:
    """One level of an imperfection as a person sets it.

    ``fields``: the :class:`sim.realism.Realism` settings it moves; ``unit``: the SI value of one
    shown unit; ``relative``: shown as a multiple of the lab's values of ``fields`` (of ``lab``, a
    bundle of :data:`sim.realism.REALISM`); ``low``, ``step``: the slider's start and step [shown
    units] (its end comes from :data:`sim.realism.LEVELS`)."""

    label: str
    fields: tuple[str, ...]
    lab: str
    unit: float = 1.0
    relative: bool = False
    low: float | None = None
    step: float = 0.05
    hint: str | None = None
    ceiling: float = math.inf
    """An upper bound [SI] below the setting's own (:data:`sim.realism.LEVELS`)."""

    def _lab(self, field: str):
        return getattr(REALISM[self.lab], field)

    @property
    def high(self) -> float:
        if not self.relative:
            return round(min(LEVELS[self.fields[0]].high, self.ceiling) / self.unit, 9)
        ratios = [
            max(abs(LEVELS[f].low), LEVELS[f].high) / abs(v) for f in self.fields for v in _flat(self._lab(f)) if v
        ]
        return min([RELATIVE_LEVEL_MAX, *ratios])

    @property
    def start(self) -> float:
        return round(LEVELS[self.fields[0]].low / self.unit, 9) if self.low is None else self.low

    @property
    def initial(self) -> float:
        """The lab's value [shown units]."""
        return 1.0 if self.relative else round(self._lab(self.fields[0]) / self.unit, 9)

    def changes(self, shown) -> dict:
        """The settings for the value ``shown`` (a person's number; ValueError for anything else)."""
        x = _number(self.label, shown)
        if not self.relative:
            return {self.fields[0]: x * self.unit}
        out = {}
        for f in self.fields:
            lab = self._lab(f)
            out[f] = tuple(x * v for v in lab) if isinstance(lab, tuple) else x * lab
        return out

    def shown(self, realism: Realism) -> float:
        """What the level shows for ``realism`` (clamped to the slider)."""
        if self.relative:
            f = self.fields[0]
            value = next(n / v for v, n in zip(_flat(self._lab(f)), _flat(getattr(realism, f)), strict=True) if v)
        else:
            value = getattr(realism, self.fields[0]) / self.unit
        return min(max(round(value / self.step) * self.step, self.start), self.high)


@dataclass(frozen=True)
class Imperfection:
    """One imperfection of the panel: ``bundle`` (its name in :data:`sim.realism.REALISM`, whose
    lab values it switches on), the checkbox's ``label``, the settings whose non-ideal values mean
    it is on (``switches``) and its levels."""

    bundle: str
    label: str
    switches: tuple[str, ...]
    dials: tuple[Dial, ...] = ()

    @property
    def fields(self) -> tuple[str, ...]:
        lab = REALISM[self.bundle]
        own = [f for f in LEVELS if getattr(lab, f) != getattr(IDEAL, f)]
        return tuple(dict.fromkeys([*self.switches, *own, *(f for d in self.dials for f in d.fields)]))

    def is_on(self, realism: Realism) -> bool:
        return any(getattr(realism, f) != getattr(IDEAL, f) for f in self.switches)

    def changes(self, on: bool, levels: dict[str, float]) -> dict:
        """The settings that switch it ``on`` (the lab's values, then the ``levels`` shown by dial
        label) or off (the ideal twin's values)."""
        if not on:
            return {f: getattr(IDEAL, f) for f in self.fields}
        lab = REALISM[self.bundle]
        out = {f: getattr(lab, f) for f in self.fields}
        for dial in self.dials:
            out.update(dial.changes(levels[dial.label]))
        return out


NOISE = tuple(LAB_SENSOR_NOISE)
IMPERFECTIONS = (
    Imperfection(
        "sensor_noise",
        "Sensor noise",
        NOISE,
        (Dial("Noise (× the lab's)", NOISE, "sensor_noise", relative=True, low=0.25, step=0.25),),
    ),
    Imperfection(
        "delay",
        "Actuation delay",
        ("action_delay_steps",),
        (Dial(f"Delay (steps of {P.CONTROL_DT:g} s)", ("action_delay_steps",), "delay", low=1, step=1),),
    ),
    Imperfection(
        "thrusters",
        f"Discrete thrusters ({P.THRUSTERS_PER_PLATFORM} on/off)",
        ("discrete_thrusters",),
        (
            Dial(
                "Supply-pressure drop κ",
                ("pressure_drop",),
                "thrusters",
                hint=f"Each open thruster gives F (1 + κ) / (1 + κ n) with n open; the lab's: "
                f"{REALISM['pressure_drop'].pressure_drop:g}",
            ),
            Dial(
                "Minimum impulse bit (mN·s)",
                ("minimum_impulse_bit",),
                "thrusters",
                unit=1e-3,
                step=0.01,
                hint="Smallest impulse of one pulse; at most thrust × modulation period",
                ceiling=P.THRUSTER_FORCE * P.THRUSTER_MODULATION_PERIOD,
            ),
        ),
    ),
    Imperfection(
        "plume",
        "Thruster plumes",
        ("plume_efficiency",),
        (
            Dial("Plume efficiency η", ("plume_efficiency",), "plume", low=0.05),
            Dial("Plume half angle (°)", ("plume_half_angle",), "plume", unit=P.DEG, low=1.0, step=1.0),
            Dial(
                "Plume avoidance λ",
                ("plume_avoidance",),
                "plume",
                low=0.0,
                step=0.5,
                hint="The thruster allocation's weight against jets whose cone can meet the target (0: off)",
            ),
        ),
    ),
    Imperfection(
        "slope",
        "Table slope",
        ("table_slope",),
        (
            Dial("Slope (mm/s²)", ("table_slope",), "slope", unit=1e-3, low=0.05),
            Dial("Downhill direction (°)", ("table_slope_direction",), "slope", unit=P.DEG, step=5.0),
        ),
    ),
    Imperfection(
        "bearing_drag",
        "Air-bearing drag",
        ("bearing_drag_rate",),
        (Dial("Drag rate (× the lab's)", ("bearing_drag_rate",), "bearing_drag", relative=True, low=0.25, step=0.25),),
    ),
    Imperfection(
        "joint_friction",
        "Joint friction",
        ("joint_coulomb_friction", "joint_viscous_friction"),
        (
            Dial(
                "Friction (× the lab's)",
                ("joint_coulomb_friction", "joint_viscous_friction"),
                "joint_friction",
                relative=True,
                low=0.25,
                step=0.25,
            ),
        ),
    ),
    Imperfection(
        "com_offset",
        "Centre-of-mass offsets (next episode)",
        ("chaser_com_offset", "target_com_offset"),
        (
            Dial(
                "Offset (× the lab's)",
                ("chaser_com_offset", "target_com_offset"),
                "com_offset",
                relative=True,
                low=0.25,
                step=0.25,
            ),
        ),
    ),
    Imperfection(
        "target_mass",
        "Target mass error (next episode)",
        ("target_mass_spread",),
        (Dial("Mass and inertia error (±%)", ("target_mass_spread",), "target_mass", unit=0.01, low=1, step=1),),
    ),
    Imperfection(
        "wide_spin",
        "Wider target spin (next episode)",
        ("target_spin_half_range",),
        (Dial("Spin draw (±°/s)", ("target_spin_half_range",), "wide_spin", unit=P.DEG, step=0.5),),
    ),
)
"""The imperfections the tab switches, in the order shown."""
assert {i.bundle for i in IMPERFECTIONS} | {"ideal", "pressure_drop", "spot-lab"} == set(REALISM)


def _vector(v, scale: float, spec: str) -> str:
    return "—" if v is None else "(" + ", ".join(format(x * scale, spec) for x in v) + ")"


def tracking_markdown(readout: dict) -> str:
    """The Readouts tab's table: the condition, the thrusters open, and desired against achieved
    wrench and accelerations of the last guidance step (the tracking error the lab's video showed)."""
    r = readout["realism"]
    desired, achieved = readout["desired_acceleration"], readout["achieved_acceleration"]
    error = None if desired is None else [a - d for a, d in zip(achieved, desired, strict=True)]
    is_open = readout["thrusters_open"]
    thrusters = (
        f"{sum(is_open)} of {len(is_open)} `{''.join('●' if o else '○' for o in is_open)}`"
        if r["discrete_thrusters"] or r["plume_efficiency"] > 0
        else "— (continuous base force)"
    )
    rows = [
        ("Base x″, y″ [mm/s²]", *(_vector(v if v is None else v[:2], 1e3, "+.2f") for v in (desired, achieved, error))),
        (
            "Base θ″ [°/s²]",
            *(_vector(v if v is None else v[2:3], 1 / P.DEG, "+.2f") for v in (desired, achieved, error)),
        ),
        (
            "Joints q″ [°/s²]",
            *(_vector(v if v is None else v[3:], 1 / P.DEG, "+.1f") for v in (desired, achieved, error)),
        ),
    ]
    if r["discrete_thrusters"]:
        w_d, w_a = readout["desired_wrench"], readout["achieved_wrench"]
        rows.append(
            (
                "Base wrench [N, N, mN·m]",
                _vector(w_d[:2] + [w_d[2] * 1e3], 1, "+.3f"),
                _vector(w_a[:2] + [w_a[2] * 1e3], 1, "+.3f"),
                _vector(
                    [a - d for a, d in zip(w_a[:2] + [w_a[2] * 1e3], w_d[:2] + [w_d[2] * 1e3], strict=True)], 1, "+.3f"
                ),
            )
        )
    table = "\n".join(f"| {name} | {d} | {a} | {e} |" for name, d, a, e in rows)
    plume = readout["plume_force"]
    return (
        f"**Lab realism**: `{r['name']}` · thrusters open {thrusters}"
        + (f" · plume push ({plume[0] * 1e3:+.2f}, {plume[1] * 1e3:+.2f}) mN" if r["plume_efficiency"] > 0 else "")
        + f"\n\n| Tracking, last {P.CONTROL_DT:g} s step | desired | achieved | error |\n|---|---|---|---|\n{table}"
    )


class LabPanel:
    """The Lab tab's controls (:meth:`add_controls`) and the Readouts tab's table
    (:meth:`add_readouts`), each built where it is called, bound to ``session``. ``act(event, fn)``
    runs a control's action for a person (the panel's, showing a refusal to that person)."""

    def __init__(self, session: LiveSession, act: Callable):
        self.session = session
        self._act = act
        self._synced: dict[str, object] = {}

    def add_controls(self, gui: viser.GuiApi) -> None:
        """The bundle dropdown, the checkboxes and their levels (in the tab where this is called)."""
        now = self.session.realism
        gui.add_markdown(
            "Switch on what the paper's simulator left out and the lab had; the policy was trained without "
            "any of it. Cyan jets on the chaser show which thrusters are open (grey lines: their plume "
            "cones); the Readouts tab shows how well the accelerations asked for are achieved. Models and "
            "numbers: `docs/realism.md`."
        )
        self.bundle = gui.add_dropdown(
            "Bundle",
            tuple(REALISM),
            initial_value=now.name if now.name in REALISM else "ideal",
            hint="A named condition: ideal, each imperfection alone at the lab's values, or all of them (spot-lab)",
        )
        self.description = gui.add_markdown(self._describe(now))
        self.toggles: dict[str, viser.GuiCheckboxHandle] = {}
        self.dials: dict[str, viser.GuiSliderHandle] = {}
        for imperfection in IMPERFECTIONS:
            self.toggles[imperfection.bundle] = gui.add_checkbox(
                imperfection.label, imperfection.is_on(now), hint=REALISM[imperfection.bundle].description
            )
            for dial in imperfection.dials:
                self.dials[dial.label] = gui.add_slider(
                    dial.label, dial.start, dial.high, dial.step, dial.initial, hint=dial.hint
                )
        self.tracking = gui.add_slider(
            TRACKING_LABEL,
            0.0,
            MAX_TRACKING_GAIN,
            TRACKING_STEP,
            self.session.tracking_gain,
            hint="The controller's integral of the joints' acceleration shortfall, the loop a lab controller closes "
            "against joint friction (docs/realism.md); 0 is the paper's feed-forward controller.",
        )
        self._wire()

    @staticmethod
    def _describe(realism: Realism) -> str:
        return f"Flying **{realism.name}**: {realism.description}"

    def add_readouts(self, gui: viser.GuiApi) -> None:
        """The tracking-error table (in the tab where this is called)."""
        self.readouts = gui.add_markdown(tracking_markdown(self.session.lab_readout()))

    def _levels(self, override: tuple[str, float] | None = None) -> dict[str, float]:
        levels = {label: handle.value for label, handle in self.dials.items()}
        if override is not None:
            levels[override[0]] = override[1]
        return levels

    # ----------------------------------------------------------------------------------
    # the rules (the viewer guard's and the callbacks') and the actions
    def _toggle_changes(self, imperfection: Imperfection, on) -> dict:
        if not isinstance(on, bool):
            raise ValueError(f"{imperfection.label}: expected true or false, got {excerpt(on)}")
        return imperfection.changes(on, self._levels())

    def _dial_changes(self, imperfection: Imperfection, dial: Dial, shown) -> dict:
        """A level's settings, as its imperfection has them when on (so a bad value is refused either way)."""
        return imperfection.changes(True, self._levels((dial.label, _number(dial.label, shown))))

    def _set_level(self, imperfection: Imperfection, dial: Dial, shown) -> None:
        """Apply a level while its imperfection is on; else only check it (it is kept for switching on)."""
        changes = self._dial_changes(imperfection, dial, shown)
        if imperfection.is_on(self.session.realism):
            self.session.set_realism(None, changes)
        else:
            self._check(changes)

    def _check(self, changes: dict) -> Realism:
        return configured_realism(self.session.realism, None, changes)

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        """Every control of the tab with its rule (:func:`sim.realism.configured_realism`, the API's)."""
        out = [
            (self.bundle, lambda v: configured_realism(self.session.realism, v)),
            (self.tracking, check_tracking_gain),
        ]
        for imperfection in IMPERFECTIONS:
            out.append(
                (self.toggles[imperfection.bundle], lambda v, i=imperfection: self._check(self._toggle_changes(i, v)))
            )
            for dial in imperfection.dials:
                out.append(
                    (self.dials[dial.label], lambda v, i=imperfection, d=dial: self._check(self._dial_changes(i, d, v)))
                )
        return out

    def _run(self, event, fn: Callable[[], object]) -> None:
        """``fn`` for a person's ``event`` through the panel's ``act``; a refusal rewrites the tab."""

        def guarded():
            try:
                return fn()
            except ValueError:
                self.forget()
                raise

        self._act(event, guarded)

    def _wire(self) -> None:
        s = self.session

        @self.bundle.on_update
        def _(event):
            self._run(event, lambda: s.set_realism(self.bundle.value))

        @self.tracking.on_update
        def _(event):
            self._run(event, lambda: s.set_tracking_gain(self.tracking.value))

        for imperfection in IMPERFECTIONS:
            toggle = self.toggles[imperfection.bundle]

            def on_toggle(event, i=imperfection, handle=toggle):
                self._run(event, lambda: s.set_realism(None, self._toggle_changes(i, handle.value)))

            toggle.on_update(on_toggle)
            for dial in imperfection.dials:
                handle = self.dials[dial.label]

                def on_dial(event, i=imperfection, d=dial, h=handle):
                    self._run(event, lambda: self._set_level(i, d, h.value))

                handle.on_update(on_dial)

    # ----------------------------------------------------------------------------------
    def _sync(self, key: str, value, apply: Callable[[object], None]) -> None:
        if self._synced.get(key, object()) != value:
            self._synced[key] = value
            apply(value)

    def forget(self) -> None:
        """Write every control again at the next refresh (after a refusal put a tab's control out of step)."""
        self._synced.clear()

    def refresh(self) -> None:
        """The controls and the readouts from the session's condition now."""
        readout = self.session.lab_readout()
        realism = self.session.realism
        self._sync("tracking", self.session.tracking_gain, lambda v: setattr(self.tracking, "value", v))
        self.readouts.content = tracking_markdown(readout)
        self._sync("description", self._describe(realism), lambda v: setattr(self.description, "content", v))
        if realism.name in REALISM:
            self._sync("bundle", realism.name, lambda v: setattr(self.bundle, "value", v))
        for imperfection in IMPERFECTIONS:
            on = imperfection.is_on(realism)
            self._sync(imperfection.bundle, on, lambda v, i=imperfection: setattr(self.toggles[i.bundle], "value", v))
            if on:
                for dial in imperfection.dials:
                    self._sync(
                        dial.label, dial.shown(realism), lambda v, d=dial: setattr(self.dials[d.label], "value", v)
                    )
