"""Read views of the live world: the frame to draw (:class:`app.session.frame.SceneFrame`), the
readouts' snapshot (:class:`app.session.telemetry.Snapshot`) and the lab readout, built from the
twin, the episode in flight, the pacing clock and the run settings. The live session calls
these under its lock; each returns copies (plain data), never views into the world.
"""

from __future__ import annotations

from app.session.control import ControlStep
from app.session.frame import SceneFrame
from app.session.pacing import PacingClock
from app.session.perturbations import DragLine
from app.session.settings import RunSettings
from app.session.starts import Starts
from app.session.telemetry import Snapshot, builtin
from sim import params as P
from sim.controller import thruster_impulse
from sim.momentum import linear_momentum

RELEASED = "released"
"""The status once a capture was released: two free bodies, drifting on with the velocity they shared."""


class SnapshotBuilder:
    """The read views of one live session's parts (see the module docstring)."""

    def __init__(self, control: ControlStep, clock: PacingClock, settings: RunSettings, starts: Starts, drag: DragLine):
        self._control = control
        self._clock = clock
        self._settings = settings
        self._starts = starts
        self._drag = drag

    def _status(self, status: str) -> str:
        return RELEASED if status == "captured" and not self._control.world.captured else status

    def frame(self) -> SceneFrame:
        """The state to draw now."""
        world = self._control.world
        q, qd, tp, tv = world.generalised_state()
        p = linear_momentum(q[None], qd[None], tv[None])
        drag = None if self._drag.body is None else self._drag.segment(world.state()["bodies"])
        captured = world.captured
        return SceneFrame(
            time=world.time,
            q=q,
            qd=qd,
            target_pose=tp,
            target_vel=tv,
            linear_momentum={k: v[0] for k, v in p.items()},
            status=self._status(world.status),
            captured=captured,
            measured_spin=float(tv[2]) if captured else None,
            episode_id=self._control.episode.id,
            drag=drag,
        )

    def snapshot(self) -> Snapshot:
        """Everything the readouts show (SI units, radians)."""
        control = self._control
        t = control.world.telemetry()
        st = t["state"]
        q, qd, tp, tv = st["q"], st["qd"], st["target_pose"], st["target_velocity"]
        episode = control.episode
        return builtin(
            {
                "time": st["time"],
                "episode_id": episode.id,
                "step": episode.control_steps,
                "phase": episode.phase.value,
                "status": self._status(t["status"]),
                "outcome": episode.summary["outcome"],
                "paused": self._settings.paused,
                "speed": self._clock.speed,
                "realtime_factor": self._clock.realtime_factor,
                "policy": control.guidance.name,
                "policy_notice": control.guidance.notice,
                "auto_restart": self._settings.auto_restart,
                "initial_condition": self._starts.choice,
                "seed": episode.seed,
                "episode_return": t["episode"]["return"],
                "return_terms": t["episode"]["return_terms"],
                "target_spin": tv[2],
                "angular_momentum": t["angular_momentum"],
                "post_capture_rate_predicted": t["post_capture_rate"]["predicted"],
                "post_capture_rate_measured": t["post_capture_rate"]["measured"],
                "linear_momentum": t["linear_momentum"],
                "kinetic_energy": t["kinetic_energy"],
                "fuel": {
                    "force": t["fuel"]["force"],
                    "torque": t["fuel"]["base_torque"] + t["fuel"]["joint_torque"],
                    "thruster_impulse": float(thruster_impulse(t["fuel"]["force"], t["fuel"]["base_torque"])),
                },
                "joints": q[3:6],
                "joint_limit": P.JOINT_LIMIT,
                "docking_distance": t["docking_distance"],
                "chaser": {"x": q[0], "y": q[1], "angle": q[2], "vx": qd[0], "vy": qd[1], "omega": qd[2]},
                "target": {"x": tp[0], "y": tp[1], "angle": tp[2], "vx": tv[0], "vy": tv[1], "omega": tv[2]},
                "last_action": control.action,
                "grabbed": t["grab"]["body"] if t["grab"] else None,
                "contacts": len(t["contacts"]),
                "detumble": control.detumble_state(),
                "ghost": None if control.ghost is None else control.ghost.summary(),
            }
        )

    def jets(self) -> dict:
        """The thrusters open now and the plume settings (:meth:`sim.twin.TwinWorld.jets`)."""
        return self._control.world.jets()

    def lab_readout(self) -> dict:
        """The lab physics now plus the last guidance step's desired and achieved accelerations."""
        control = self._control
        desired, achieved = (None, None) if control.tracking is None else control.tracking
        return builtin(
            {**control.world.lab_readout(), "desired_acceleration": desired, "achieved_acceleration": achieved}
        )
