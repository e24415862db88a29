"""Accuracy figures of the pymunk twin, on the scenarios tests/sim/test_twin.py asserts on.

Prints: the 60 s closed-loop difference between the twin and the analytic model (CaptureEnv)
under the same seeded PD guidance; momentum drift under internal torques over 60 s; momentum
across a capture and the measured post-capture spin against h_cmt / I_total; the largest joint
separation while dragging.

    .venv/bin/python -m bench.twin_accuracy
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P
from sim.env import CaptureEnv
from sim.kinematics import end_effector
from sim.momentum import post_capture_rate
from sim.twin import TwinWorld
from tests.support.guidance import FREE_FLIGHT_START, PDGuidance, approach_start, internal_torque_drift


def momentum(world: TwinWorld) -> tuple[np.ndarray, float]:
    tel = world.telemetry()
    return np.array(tel["linear_momentum"]["total"]), tel["angular_momentum"]["total"]


def model_comparison(seed: int = 7) -> None:
    rng = np.random.default_rng(seed)
    goal = FREE_FLIGHT_START.q[0] + rng.uniform(-1, 1, 6) * np.array([0.05, 0.05, 0.15, 0.3, 0.3, 0.3])
    guidance = PDGuidance.hold(goal)
    twin, env = TwinWorld(), CaptureEnv(1)
    twin_obs, env_obs = twin.reset(FREE_FLIGHT_START), env.reset(initial_conditions=FREE_FLIGHT_START)[0]
    ee = base = angle = 0.0
    for _ in range(P.MAX_EPISODE_STEPS):
        twin_obs = twin.step(guidance(twin_obs))[0]
        env_obs = env.step(guidance(env_obs)[None])[0][0]
        q = twin.generalised_state()[0]
        ee = max(ee, float(np.linalg.norm(end_effector(q[None]) - end_effector(env.q))))
        base = max(base, float(np.linalg.norm(q[:2] - env.q[0, :2])))
        angle = max(angle, float(np.abs(q[2:] - env.q[0, 2:]).max()))
    print(
        f"twin vs analytic model, 60 s closed loop: max end-effector {ee * 1e3:.4f} mm, base {base * 1e3:.4f} mm, "
        f"angles {math.degrees(angle):.5f} deg"
    )


def internal_torques() -> None:
    drift = internal_torque_drift(TwinWorld())
    print(
        f"internal torques only, 60 s: max |dP|/|P0| {drift['linear']:.1e}, |dL|/|L0| {drift['angular']:.1e} "
        f"(L0 = {drift['initial_angular']:.4f} N m s)"
    )


def capture() -> None:
    world = TwinWorld()
    world.reset(approach_start(math.radians(4), 0.06, speed=0.03))
    while not world.captured:
        q, qd, tp, tv = world.generalised_state()
        predicted = float(post_capture_rate(q[None], qd[None], tp[None], tv[None])[0])
        before = momentum(world)
        world.advance(world.config.substep)
    after = momentum(world)
    world.advance(3.0)
    settled = momentum(world)
    measured = world.telemetry()["post_capture_rate"]["measured"]
    print(
        f"capture: across the capture sub-step |dP| {np.linalg.norm(after[0] - before[0]):.1e} kg m/s, "
        f"|dL|/|L0| {abs(after[1] - before[1]) / abs(before[1]):.1e}; 3 s later |dL|/|L0| "
        f"{abs(settled[1] - before[1]) / abs(before[1]):.1e}"
    )
    print(
        f"post-capture spin: measured {measured:.6f} rad/s, h_cmt / I_total {predicted:.6f} rad/s "
        f"({(measured / predicted - 1) * 100:+.3f} %)"
    )


def drag() -> None:
    for body, move in (("link3", (0.25, -0.15)), ("link1", (-0.5, -0.5))):
        world = TwinWorld()
        world.reset(FREE_FLIGHT_START)
        point = world.state()["end_effector"] if body == "link3" else world.state()["bodies"][body]["position"]
        world.grab(body, point)
        world.drag_to(np.add(point, move))
        separation = 0.0
        for _ in range(300):
            world.advance(0.01)
            separation = max(separation, world.telemetry()["joint_separation"])
        print(
            f"drag {body} by {np.hypot(*move):.2f} m (cap {world.config.drag_max_force:g} N, "
            f"{world.config.drag_speed:g} m/s): max joint separation {separation * 1e3:.3f} mm"
        )


if __name__ == "__main__":
    model_comparison()
    internal_torques()
    capture()
    drag()
