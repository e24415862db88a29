"""The physical state at one instant, as the scene draws it: one type for the live world
(:meth:`app.session.live.LiveSession.frame`) and for recorded episodes (:mod:`app.export.frames`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from sim.momentum import angular_momentum


@dataclass(frozen=True, eq=False)
class SceneFrame:
    """The scene at one instant.

    ``q`` (6,) chaser coordinates [m, m, rad, rad, rad, rad] and ``qd`` (6,) their rates;
    ``target_pose`` (3,) and ``target_vel`` (3,) [m, rad, m/s, rad/s]; ``linear_momentum`` maps
    chaser / target / total to (2,) [kg m/s]; ``status`` is approaching, mid_way, captured,
    released, collided, off_table or timeout; ``captured`` says the pin joint holds (the pin is
    at the end-effector); ``measured_spin`` is the target's spin while captured in
    the physics twin, else None [rad/s]. ``episode_id`` tells the scene when to start its trails
    afresh; ``drag`` is ``(grab point (2,), pointer (2,))`` [m] while a body is being pulled,
    else None.
    """

    time: float
    q: np.ndarray
    qd: np.ndarray
    target_pose: np.ndarray
    target_vel: np.ndarray
    linear_momentum: dict[str, np.ndarray]
    status: str
    captured: bool
    measured_spin: float | None
    episode_id: int = 0
    drag: tuple[np.ndarray, np.ndarray] | None = None

    @cached_property
    def combined_spin(self) -> float:
        """h_cmt / I_total, the spin the joined pair has or would have if captured now [rad/s]
        (:func:`sim.momentum.angular_momentum`), computed when first read: the live scene, drawn
        24 times a second, never reads it; the replay's and the class board's captions do."""
        h = angular_momentum(self.q[None], self.qd[None], self.target_pose[None], self.target_vel[None])
        return float(h["total"][0] / h["inertia_total"][0])
