"""Training-time randomisation of the lab's imperfections in the analytic model.

An evaluation condition of :mod:`sim.realism` applies one fixed strength to every episode. For
training, :class:`Randomisation` instead gives each imperfection a range of strengths: at every
reset each environment draws, per imperfection, a factor f ~ U(0, f_max) on the laboratory's
value of it (the ``LAB_*`` dicts of :mod:`sim.realism`, defined once there), so that the policy
sees the ideal model, the lab and everything in between and beyond (``docs/training.md``, "v3").

Imperfections (each a field of :class:`Randomisation`, its f_max; 0 = off):

* ``sensor_noise``: every standard deviation of ``LAB_SENSOR_NOISE`` times f.
* ``action_delay``: ``round(f * LAB_DELAY['action_delay_steps'])`` guidance steps of delay.
* ``target_mass``: target mass and inertia factors in [1 - s, 1 + s], s = f *
  ``LAB_TARGET_MASS['target_mass_spread']``.

The draws use their own generator (:func:`randomisation_generator`), so with every f_max at
zero nothing is drawn and the environment is the unrandomised one bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from sim.realism import LAB_DELAY, LAB_SENSOR_NOISE, LAB_TARGET_MASS, LEVELS, Realism

MAX_FACTOR = 5.0
"""Largest accepted f_max [-] (and never past the level range of :data:`sim.realism.LEVELS`)."""

_LAB_VALUES = {
    "sensor_noise": LAB_SENSOR_NOISE,
    "action_delay": LAB_DELAY,
    "target_mass": LAB_TARGET_MASS,
}
"""For every field of :class:`Randomisation`, the lab values of :mod:`sim.realism` it scales."""


@dataclass(frozen=True)
class Randomisation:
    """Per-episode strength ranges: each field is f_max [-], factors drawn in U(0, f_max) on the
    lab's value of that imperfection (module docstring). All zero: no randomisation."""

    sensor_noise: float = 0.0
    action_delay: float = 0.0
    target_mass: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
                raise ValueError(f"randomisation {f.name} must be a number in [0, {MAX_FACTOR:g}], got {value!r}")
            if not (math.isfinite(value) and 0.0 <= value <= MAX_FACTOR):
                raise ValueError(f"randomisation {f.name} must be in [0, {MAX_FACTOR:g}], got {value!r}")
            for setting, lab in _LAB_VALUES[f.name].items():
                level = LEVELS[setting]
                if value * lab > level.high:
                    raise ValueError(
                        f"randomisation {f.name} = {value!r} puts {setting} at {value * lab:g} {level.unit}, "
                        f"past its largest accepted {level.high:g}"
                    )
            object.__setattr__(self, f.name, float(value))

    @property
    def active(self) -> bool:
        """Whether anything is randomised."""
        return any(getattr(self, f.name) > 0 for f in fields(self))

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

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Factors (n, 3) in the field order, each U(0, f_max) (a field at zero gives zeros, no draw)."""
        out = np.zeros((n, len(fields(self))))
        for j, f in enumerate(fields(self)):
            if (top := getattr(self, f.name)) > 0:
                out[:, j] = rng.uniform(0.0, top, size=n)
        return out


NO_RANDOMISATION = Randomisation()
"""Nothing randomised (the default of :class:`sim.env.CaptureEnv`)."""


def randomisation_generator(seed: int | None) -> np.random.Generator:
    """The generator of the randomisation's draws for a simulator seeded with ``seed``: its own
    stream, apart from the starts' and the realism condition's."""
    return np.random.default_rng(None if seed is None else [seed, 2])


LAB_NOISE_STD = Realism("lab noise", "the lab's sensor noise", **LAB_SENSOR_NOISE).state_noise_std()
"""The lab's noise standard deviations on ``q`` (6,), ``qd`` (6,), ``target_pose`` (3,) and
``target_vel`` (3,), in their units (:meth:`sim.realism.Realism.state_noise_std` of ``LAB_SENSOR_NOISE``)."""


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
