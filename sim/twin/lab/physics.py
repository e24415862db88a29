"""The lab physics of a :class:`~sim.realism.Realism` acting on one pymunk scene of the twin.

:class:`LabPhysics` is what :class:`sim.twin.TwinWorld` calls: it sets the scene up for a condition
and, while the thrusters are in use, adds their forces before every physics sub-step.

* **Table slope**: ``space.gravity`` (every body, the arm's links included, is pulled down the slope).
* **Air-bearing drag**: ``space.damping = exp(-k)``, so pymunk scales every body's linear and angular
  velocity by ``exp(-k dt)`` per sub-step: a drag ``-k m v`` and ``-k I w`` on each body. The bearing
  area that floats a body scales with its weight, and the film's shear with that area, so one rate k
  holds for every body; the kinetic energy of a coasting system decays as ``exp(-2 k t)``.
* **Joint friction**: per arm joint a ``SimpleMotor`` at rate 0 whose ``max_force`` is the Coulomb
  torque (it holds the joint while the torque needed stays below that, and slides against it
  otherwise, solved with the contacts, so no chatter) and a ``DampedRotarySpring`` of stiffness 0
  whose damping is the viscous coefficient.
* **Centre-of-mass offsets**: each platform body's ``center_of_gravity``; the body's origin stays at
  its geometric centre, the point the motion capture tracks and the thrusters are laid out about.
  Set at the start of an episode (with the target's drawn mass and inertia), not live.
* **Thrusters** (:mod:`sim.twin.lab.thrusters`): at the start of every modulation period (a new held effort
  starts one) the desired base
  force (world frame) and torque of the held effort are turned into the body frame at the base's
  attitude then and allocated; each sub-step the base gets the open thrusters' force and their torque
  about its true centre of mass (plus the shoulder motor's reaction), the supply-pressure drop
  included. Without discrete thrusters the base force stays the controller's (ideal), and the
  allocation's continuous duties only tell the plume which jets run.
* **Plume** (:mod:`sim.twin.lab.plume`): each jet's push on the target per unit thrust is evaluated every
  :data:`PLUME_UPDATE_SUBSTEPS` sub-steps (and at each period start) and scaled by the jets' thrust
  of every sub-step.

External impulses of the thrusters and the plume are summed (linear, and angular about the world
origin) so that momentum can be accounted for; the slope's is the total mass x acceleration x time.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pymunk

from sim import params as P
from sim.realism import Realism
from sim.twin.lab.plume import jet_rays, may_reach, plume_wrenches
from sim.twin.lab.thrusters import LAYOUT, Allocator, thrust_profile
from sim.twin.scene import CHASER_BODY_NAMES, Scene, set_force, set_torque

PLUME_UPDATE_SUBSTEPS = 50
"""How often the plume's geometry is re-evaluated [sub-steps] (50 ms at the default 1 ms: within the
velocity gate the platforms move under 5 mm and 0.75 deg relative to each other in that time)."""


def check_substep(realism: Realism, substep: float) -> int:
    """Sub-steps per modulation period; ValueError naming ``modulation_period`` unless it is a whole number."""
    ratio = realism.modulation_period / substep
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ValueError(
            f"realism {realism.name!r}: modulation_period = {realism.modulation_period!r} s is not a whole "
            f"number of {substep!r} s physics sub-steps"
        )
    return round(ratio)


class LabPhysics:
    """The lab physics of ``realism`` on ``scene`` (see the module docstring).

    ``substep`` [s] is the twin's physics sub-step. Construction adds the joint-friction
    constraints and sets the slope and drag; :meth:`set_mass_properties` sets the episode's
    mass properties; :meth:`detach` takes the condition off the scene again.
    """

    def __init__(self, realism: Realism, scene: Scene, substep: float):
        self.realism, self.scene, self.dt = realism, scene, substep
        self.period_substeps = check_substep(realism, substep)
        space = scene.space
        if realism.table_slope:
            space.gravity = realism.slope_acceleration
        if realism.bearing_drag_rate:
            space.damping = math.exp(-realism.bearing_drag_rate)
        self.constraints = []
        chain = [scene.bodies[n] for n in CHASER_BODY_NAMES]
        for (parent, child), coulomb, viscous in zip(
            itertools.pairwise(chain), realism.joint_coulomb_friction, realism.joint_viscous_friction, strict=True
        ):
            if coulomb:
                motor = pymunk.SimpleMotor(parent, child, 0.0)
                motor.max_force = coulomb
                self.constraints.append(motor)
            if viscous:
                self.constraints.append(pymunk.DampedRotarySpring(parent, child, 0.0, 0.0, viscous))
        space.add(*self.constraints)
        self.allocator = (
            Allocator(
                realism.thruster_force,
                realism.minimum_impulse_bit,
                realism.modulation_period,
                avoidance=realism.plume_avoidance,
            )
            if realism.thrusters_used
            else None
        )
        self._base = scene.bodies["chaser"]
        self._target = scene.bodies["target"]
        self._rays = jet_rays(-LAYOUT.directions, realism.plume_half_angle)  # (8, R, 2) base frame
        self.firing = False
        """The thrusters are in use for the held effort: call :meth:`substep` before every sub-step."""
        self.drives_base = False
        """While firing, the thrusters (not the controller's ideal force) push the base."""
        self._effort = np.zeros(6)
        self._reaction = 0.0  # the shoulder motor's torque on the base [N m]
        self._read_mass_properties()
        self._k = 0
        self.on_times = np.zeros(len(LAYOUT.names))
        """On-times of the current modulation period (K,) [s] (continuous duties x period without discrete thrusters)."""
        self.desired_wrench = np.zeros(3)
        """Body-frame wrench asked of the thrusters this period (3,) [N, N, N m]."""
        self.achieved_wrench = np.zeros(3)
        """Period-average body-frame wrench the thrusters give about the true centre of mass (3,)."""
        self._plume_rows = [(0.0, 0.0, 0.0, 0.0)]
        self._impulse = [0.0] * 6  # thrusters then plume: linear x, y [N s], angular about the origin [N m s]
        self.thruster_impulse = 0.0
        """Sum over the thrusters of thrust x time so far [N s] (the propellant's measure)."""

    # ------------------------------------------------------------------ set-up
    def set_mass_properties(self, target_scale) -> None:
        """Start-of-episode mass properties: the target's mass and inertia times ``target_scale`` (2,)
        and both platforms' centre-of-mass offsets. The velocities the initial conditions state stay
        the centres of mass' (the momentum is as stated; a spinning target spins about its centre of
        mass, so its geometric centre circles it)."""
        if target_scale[0] != 1.0:
            self._target.mass = P.TARGET_MASS * float(target_scale[0])
        if target_scale[1] != 1.0:
            self._target.moment = P.TARGET_INERTIA * float(target_scale[1])
        for body, offset in (
            (self._base, self.realism.chaser_com_offset),
            (self._target, self.realism.target_com_offset),
        ):
            if offset != (0.0, 0.0):
                origin = body.position
                body.center_of_gravity = offset
                body.position = origin  # pymunk keeps the centre of mass where it was until the position is set
        self._read_mass_properties()

    def _read_mass_properties(self) -> None:
        """The platforms' centre-of-mass offsets as the bodies have them (a live change of condition
        keeps the episode's until the next reset)."""
        self._offsets = (tuple(self._base.center_of_gravity), tuple(self._target.center_of_gravity))
        self._thrust_wrench = LAYOUT.wrench_matrix(self._offsets[0])  # (3, 8) about the true centre of mass

    def detach(self) -> None:
        """Remove the friction constraints, the slope and the drag (mass properties stay to the next episode)."""
        space = self.scene.space
        space.remove(*self.constraints)
        space.gravity, space.damping = (0.0, 0.0), 1.0
        self.constraints = []
        self.firing = self.drives_base = False

    # ------------------------------------------------------------------ thrusters
    def hold(self, effort: np.ndarray) -> None:
        """A new held effort u (6,) (the twin's zero-order hold): a modulation period starts now."""
        self._effort = np.array(effort, dtype=float)
        self._reaction = -float(self._effort[3])
        self._k = 0
        self.firing = self.allocator is not None and bool(np.any(self._effort[:3] != 0.0))
        self.drives_base = self.firing and self.realism.discrete_thrusters
        if self.firing:
            self._plan()
        else:
            self.on_times[:] = 0.0
            self.desired_wrench[:] = self.achieved_wrench[:] = 0.0
            self._plume_rows = [(0.0, 0.0, 0.0, 0.0)]

    def _plan(self) -> None:
        """Allocate the period that starts now, at the base's present attitude."""
        r = self.realism
        angle = self._base.angle
        c, s = math.cos(angle), math.sin(angle)
        fx, fy, torque = self._effort[:3]
        self.desired_wrench = np.array([c * fx + s * fy, -s * fx + c * fy, torque])
        n = self.period_substeps
        avoid = self._reaching_jets(range(len(LAYOUT.names))) if r.plume_avoidance else None
        if r.discrete_thrusters:
            self.on_times = self.allocator.on_times(self.desired_wrench, avoid)
            thrust = thrust_profile(self.on_times, self.dt, n, r.thruster_force, r.pressure_drop)  # (S, K)
            rows = thrust @ self._thrust_wrench.T  # (S, 3) body frame, about the true COM
            self._rows = rows.tolist()
            self._impulses = (thrust.sum(axis=1) * self.dt).tolist()
            self.achieved_wrench = rows.mean(axis=0)
        else:
            self.achieved_wrench = self.desired_wrench  # the base force stays the controller's
            self.on_times = self.allocator.duties(self.desired_wrench, avoid) * r.modulation_period
            thrust = np.broadcast_to(self.on_times / r.modulation_period * r.thruster_force, (n, len(self.on_times)))
        self._thrust = thrust

    def thrusters_open(self) -> np.ndarray:
        """Which thrusters are open in the present sub-step (K,) bool."""
        if not self.firing:
            return np.zeros(len(self.on_times), dtype=bool)
        return self.on_times > (self._k % self.period_substeps) * self.dt

    def substep(self) -> None:
        """Apply the thrusters' and the plume's forces for the next sub-step (while :attr:`firing`)."""
        k = self._k % self.period_substeps
        if k == 0 and self._k:
            self._plan()
        dt = self.dt
        if self.realism.discrete_thrusters:
            base = self._base
            fx, fy, torque = self._rows[k]
            angle = base.angle
            c, s = math.cos(angle), math.sin(angle)
            wx, wy = c * fx - s * fy, s * fx + c * fy
            set_force(base, (wx, wy))
            set_torque(base, torque + self._reaction)
            (x, y), (vx, vy) = base.position, base.velocity
            ox, oy = self._offsets[0]
            # the centre of mass after pymunk's position update, where the force's moment acts
            x, y = x + c * ox - s * oy + vx * dt, y + s * ox + c * oy + vy * dt
            imp = self._impulse
            imp[0] += wx * dt
            imp[1] += wy * dt
            imp[2] += (x * wy - y * wx + torque) * dt
            self.thruster_impulse += self._impulses[k]
        if self.realism.plume_efficiency:
            if k % PLUME_UPDATE_SUBSTEPS == 0:
                self._plume_block(k)
            fx, fy, torque, moment = self._plume_rows[k % PLUME_UPDATE_SUBSTEPS]
            if moment or fx or fy:
                set_force(self._target, (fx, fy))
                set_torque(self._target, torque)
                imp = self._impulse
                imp[3] += fx * dt
                imp[4] += fy * dt
                imp[5] += moment
        self._k += 1

    def _base_in_target_frame(self) -> tuple[float, float, float, float]:
        """``(cos, sin)`` of the base's attitude in the target's frame and the base's origin there [m]."""
        base, target = self._base, self._target
        turn = base.angle - target.angle  # base frame -> target frame
        ct, st = math.cos(target.angle), math.sin(target.angle)
        dx, dy = base.position - target.position
        return math.cos(turn), math.sin(turn), ct * dx + st * dy, -st * dx + ct * dy

    def _reaching_jets(self, candidates) -> np.ndarray:
        """(K,) bool: which of the thrusters ``candidates`` (indices) have a cone that can meet the
        target's square now (:func:`sim.twin.lab.plume.may_reach`)."""
        c, s, ox, oy = self._base_in_target_frame()
        out = np.zeros(len(LAYOUT.names), dtype=bool)
        for j in candidates:
            (px, py), (ex, ey) = LAYOUT.positions[j], -LAYOUT.directions[j]
            nozzle = (ox + c * px - s * py, oy + s * px + c * py)
            out[j] = may_reach(nozzle, (c * ex - s * ey, s * ex + c * ey), self.realism.plume_half_angle)
        return out

    def _plume_block(self, k: int) -> None:
        """The plume's push for sub-steps k .. k + PLUME_UPDATE_SUBSTEPS of this period, at the present geometry."""
        thrust = self._thrust[k : k + PLUME_UPDATE_SUBSTEPS]
        none = [(0.0, 0.0, 0.0, 0.0)] * len(thrust)
        jets = np.flatnonzero(self._reaching_jets(np.flatnonzero(thrust.any(axis=0)).tolist()))
        if not len(jets):
            self._plume_rows = none
            return
        target = self._target
        c, s, ox, oy = self._base_in_target_frame()
        ct, st = math.cos(target.angle), math.sin(target.angle)
        to_target = np.array([[c, -s], [s, c]])
        per_thrust = np.zeros((len(LAYOUT.names), 3))
        per_thrust[jets] = plume_wrenches(
            LAYOUT.positions[jets] @ to_target.T + (ox, oy),
            self._rays[jets] @ to_target.T,
            np.array(target.center_of_gravity),
            self.realism.plume_half_angle,
        )  # (K, 3) target frame
        com = target.local_to_world(target.center_of_gravity)
        fx, fy, torque = (thrust @ per_thrust * self.realism.plume_efficiency).T
        fx, fy = ct * fx - st * fy, st * fx + ct * fy  # world frame
        # angular impulse about the origin of each sub-step, at the centre of mass after pymunk's position
        # update (extrapolated at the block's start velocity: the plume's own push is ~1e-8 m per block)
        dt = self.dt
        after = (np.arange(len(fx)) + 1.0) * dt
        x, y = com.x + target.velocity.x * after, com.y + target.velocity.y * after
        moment = (x * fy - y * fx + torque) * dt
        self._plume_rows = list(zip(fx.tolist(), fy.tolist(), torque.tolist(), moment.tolist(), strict=True))

    # ------------------------------------------------------------------ readouts
    @property
    def plume_force(self) -> tuple[float, float, float]:
        """World force and torque of the plume on the target in the present sub-step (3,) [N, N, N m]."""
        if not (self.firing and self.realism.plume_efficiency):
            return (0.0, 0.0, 0.0)
        return self._plume_rows[(self._k % self.period_substeps) % PLUME_UPDATE_SUBSTEPS][:3]

    @property
    def linear_impulse(self) -> dict[str, np.ndarray]:
        """External linear impulse so far, of the thrusters and of the plume (2,) [N s]."""
        imp = self._impulse
        return {"thrusters": np.array(imp[0:2]), "plume": np.array(imp[3:5])}

    @property
    def angular_impulse(self) -> dict[str, float]:
        """External angular impulse about the world origin so far, of the thrusters and the plume [N m s]."""
        return {"thrusters": self._impulse[2], "plume": self._impulse[5]}

    def telemetry(self) -> dict:
        """Plain data for the readouts: the thrusters now and the external impulses so far (SI)."""
        return {
            "thrusters_open": self.thrusters_open().tolist(),
            "on_times": self.on_times.tolist(),
            "desired_wrench": self.desired_wrench.tolist(),
            "achieved_wrench": np.asarray(self.achieved_wrench).tolist(),
            "plume_force": list(self.plume_force),
            "thruster_impulse": self.thruster_impulse,
            "linear_impulse": {k: v.tolist() for k, v in self.linear_impulse.items()},
            "angular_impulse": dict(self.angular_impulse),
        }
