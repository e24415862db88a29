"""``TwinConfig``: the solver and perturbation settings of the physics twin (``docs/twin.md``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from sim import params as P


@dataclass(frozen=True)
class TwinConfig:
    """Settings of the twin (``docs/twin.md`` explains each default).

    substep: physics sub-step [s]; must divide the 0.2 s guidance step. pymunk integrates to
        first order in it; at 1 ms the twin and CaptureEnv fly a 60 s closed loop within
        0.01 mm at the end-effector (``bench/twin_accuracy.py``).
    iterations: solver iterations (a capture with locked joints needs >= 20 at 1 ms).
    capture_iterations: solver iterations while captured. The locked chain (link 3 is 0.11 kg
        between two 12 kg bodies) needs them: the capture shock rings for ~1.5 s at 30 iterations
        and ~0.3 s at 100, and at 30 the welded pair slowly gains energy until it blows up
        (~20 s after capture, measured: IC 1 with the shipped policy, kinetic energy 1.15 mJ ->
        58 J), while at 100 it holds 1.153 mJ and h/I to every printed digit over 30 s.
    collision_slop: allowed overlap [m] (pymunk's default 0.1 assumes pixels).
    link_radius: half thickness of the arm links' capsules [m] (a modelling choice; the
        original has no arm geometry).
    friction, elasticity: contact coefficients of every shape.
    drag_max_force: force cap of the grab joint [N].
    drag_speed: fastest the grab point moves towards its goal [m/s]. A joint separates by
        about (relative speed x substep) when a limit is hit, so a whipped light link 3 at
        1 m/s reaches ~1 mm; 0.5 m/s keeps every drag under 0.5 mm.
    grab_tolerance: how far from a body's shapes a grab or impulse point may be [m].
    limit_tolerance: a joint within this of +/-90 deg counts as at its limit [rad].
    max_impulse: largest accepted impulse [N s].
    max_target_spin: largest accepted |target spin| [rad/s].
    max_advance: longest accepted :meth:`TwinWorld.advance` slice [s].
    contact_event_limit: how many contact events are kept.
    tracking_gain: the controller's tracking feedback in [0, 1] (:class:`sim.controller.TrackingController`;
        0, the default, is the original feed-forward controller).
    """

    substep: float = 1.0 / 1000.0
    iterations: int = 30
    capture_iterations: int = 100
    collision_slop: float = 0.001
    link_radius: float = 0.005
    friction: float = 0.5
    elasticity: float = 0.0
    drag_max_force: float = 10.0
    drag_speed: float = 0.5
    grab_tolerance: float = 0.05
    limit_tolerance: float = 1e-3
    max_impulse: float = 1.0
    max_target_spin: float = 1.0
    max_advance: float = 10.0
    contact_event_limit: int = 1000
    tracking_gain: float = 0.0

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"TwinConfig.{name} must be a finite non-negative number, got {value!r}")
        positive = (
            "substep",
            "iterations",
            "capture_iterations",
            "drag_max_force",
            "drag_speed",
            "max_advance",
            "contact_event_limit",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"TwinConfig.{name} must be positive, got {getattr(self, name)!r}")
        ratio = P.CONTROL_DT / self.substep
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"TwinConfig.substep = {self.substep!r} s does not divide the {P.CONTROL_DT} s guidance step"
            )

    @property
    def substeps_per_step(self) -> int:
        """Physics sub-steps per 0.2 s guidance step."""
        return round(P.CONTROL_DT / self.substep)
