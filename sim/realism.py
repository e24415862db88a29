"""Evaluation conditions for the laboratory's imperfections that the training model leaves out.

The paper (Discussion) lists what its simulator did not model and the hardware had; the
conditions here put a measured size on four of them, for robustness evaluation of a trained
policy (``capturelab evaluate --realism NAME``). Each is a frozen :class:`Realism`, defined
once here and applied by :class:`sim.env.CaptureEnv`; ``docs/realism.md`` gives the numbers
and where they come from.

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
  capture reward's momentum term and the post-capture spin, not the approach itself.
* **Target spin range**: the half range of the target-spin draw of Table 3 [rad/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from . import params as P

MAX_ACTION_DELAY_STEPS = 10
"""Longest actuation delay accepted [guidance steps] (2 s)."""
MAX_TARGET_SPIN_HALF_RANGE = math.radians(30.0)
"""Widest target-spin draw accepted [rad/s]."""


@dataclass(frozen=True)
class Realism:
    """One evaluation condition. Noise values are standard deviations, per guidance step.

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

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "description"):
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(f"realism {self.name!r}: {f.name} must be a finite number >= 0, got {value!r}")
        if int(self.action_delay_steps) != self.action_delay_steps or self.action_delay_steps > MAX_ACTION_DELAY_STEPS:
            raise ValueError(
                f"realism {self.name!r}: action_delay_steps must be an integer in 0..{MAX_ACTION_DELAY_STEPS}, "
                f"got {self.action_delay_steps!r}"
            )
        if self.target_mass_spread >= 1.0:
            raise ValueError(
                f"realism {self.name!r}: target_mass_spread must be below 1, got {self.target_mass_spread!r}"
            )
        if self.target_spin_half_range > MAX_TARGET_SPIN_HALF_RANGE:
            raise ValueError(
                f"realism {self.name!r}: target_spin_half_range must be at most "
                f"{MAX_TARGET_SPIN_HALF_RANGE:.4f} rad/s, got {self.target_spin_half_range!r}"
            )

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


REALISM = {
    r.name: r
    for r in (
        Realism("nominal", "the training model as it is"),
        Realism(
            "sensor_noise",
            "motion-capture and encoder noise: 5 mm and 0.5 deg on poses, 0.2 deg on joints, "
            "5 mm/s, 0.5 deg/s and 0.2 deg/s on the rates",
            position_noise=0.005,
            attitude_noise=math.radians(0.5),
            joint_noise=math.radians(0.2),
            velocity_noise=0.005,
            attitude_rate_noise=math.radians(0.5),
            joint_rate_noise=math.radians(0.2),
        ),
        Realism("delay", "a 0.2 s actuation delay (one guidance step)", action_delay_steps=1),
        Realism("target_mass", "target mass and inertia each off by up to 20 %", target_mass_spread=0.2),
        Realism(
            "wide_spin",
            "target spin drawn in +/-15 deg/s, beyond the +/-10 deg/s of training",
            target_spin_half_range=math.radians(15.0),
        ),
    )
}
"""The named evaluation conditions."""


def get_realism(realism: str | Realism) -> Realism:
    """A condition by name (or itself); unknown names raise ValueError listing the known ones."""
    if isinstance(realism, Realism):
        return realism
    try:
        return REALISM[realism]
    except (KeyError, TypeError):
        raise ValueError(f"unknown realism condition {realism!r}; expected one of {sorted(REALISM)}") from None
