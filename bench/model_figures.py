"""Figures docs/model.md quotes about the analytic model: controller tracking and the original's momentum bugs.

1. Tracking: from seeded Table 3 starts, random desired accelerations drawn like the original's
   exploration noise (N(0, (2/3)|bound|), clipped) are flown for 0.2 s steps; the achieved mean
   acceleration (change of rate / 0.2 s) is compared with the gated command. Prints the mean error
   per coordinate as a fraction of its action bound, with the original's effort clipping and
   without it, and how often the wrist torque saturates. Steps that end at a joint limit are left
   out, and that arm starts again from a fresh draw (the table and the target play no part here).
2. Momentum bugs: over Table 3 starts with rates drawn uniformly within the velocity limits, the
   difference between h_cmt computed correctly and with the original's three bugs, in N m s, in
   reward (25 |h|) and in the predicted post-capture rate.

    .venv/bin/python -m bench.model_figures [--envs 64] [--steps 300]
"""

from __future__ import annotations

import argparse

import numpy as np

from policies.registry import NOISE_SIGMA
from sim import params as P
from sim.controller import feedforward_effort, gate_action
from sim.dynamics import clamp_joints, integrate
from sim.initial_conditions import sample
from sim.momentum import h_cmt, post_capture_rate

MOMENTUM_STATES = 5000
"""Random states on which the original's momentum bugs are measured."""


def tracking(envs: int, steps: int, effort_limits: np.ndarray, seed: int = 0) -> tuple[np.ndarray, float]:
    """Mean |achieved - commanded| / bound per coordinate (6,), and the share of wrist-saturated steps."""
    rng = np.random.default_rng(seed)
    ic = sample(rng, envs, P.get_variant(P.DEFAULT_VARIANT))
    q, qd = ic.q.copy(), ic.qd.copy()
    errors, saturated = [], []
    for _ in range(steps):
        action = gate_action(qd, np.clip(rng.normal(size=(envs, 6)) * NOISE_SIGMA, -P.ACTION_BOUNDS, P.ACTION_BOUNDS))
        u = feedforward_effort(q, qd, action)
        saturated.append(np.abs(u[:, 5]) > P.EFFORT_LIMITS[5])
        q_new, qd_new = integrate(q, qd, np.clip(u, -effort_limits, effort_limits), P.CONTROL_DT, 2)
        clamped = clamp_joints(q_new, qd_new).any(axis=1)
        achieved = (qd_new - qd) / P.CONTROL_DT
        errors.append((np.abs(achieved - action) / P.ACTION_BOUNDS)[~clamped])
        fresh = sample(rng, envs, P.get_variant(P.DEFAULT_VARIANT))  # a clamped arm starts afresh
        q = np.where(clamped[:, None], fresh.q, q_new)
        qd = np.where(clamped[:, None], fresh.qd, qd_new)
    return np.concatenate(errors).mean(axis=0), float(np.concatenate(saturated).mean())


def momentum_bugs(states: int, seed: int = 1) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    ic = sample(rng, states, P.get_variant(P.DEFAULT_VARIANT))
    qd = rng.uniform(-1, 1, (states, 6)) * P.VELOCITY_LIMITS
    target_vel = np.zeros((states, 3))
    target_vel[:, 2] = ic.target_spin
    args = (ic.q, qd, ic.target_pose, target_vel)
    dh = np.abs(h_cmt(*args, original_bugs=True) - h_cmt(*args))
    rate = np.abs(post_capture_rate(*args, original_bugs=True) - post_capture_rate(*args))
    at_rest = (ic.q, np.zeros_like(qd), ic.target_pose, target_vel)
    return {
        "dh_mean": float(dh.mean()),
        "dh_max": float(dh.max()),
        "rate_mean_deg_s": float(np.degrees(rate).mean()),
        "at_rest_max": float(np.abs(h_cmt(*at_rest, original_bugs=True) - h_cmt(*at_rest)).max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    names = ("x", "y", "q_c", "q1", "q2", "q3")
    print(f"tracking error / bound, {args.envs} x {args.steps} steps of random commands:")
    print("  " + " ".join(f"{n:>7s}" for n in ("", *names)))
    for label, limits in (("clipped", P.EFFORT_LIMITS), ("free", np.full(6, np.inf))):
        err, wrist = tracking(args.envs, args.steps, limits)
        note = f"   (wrist torque at its limit on {wrist:.0%} of steps)" if label == "clipped" else ""
        print(f"  {label:>7s} " + " ".join(f"{e:7.4f}" for e in err) + note)
    bugs = momentum_bugs(MOMENTUM_STATES)
    print(
        f"original's momentum bugs, {MOMENTUM_STATES} states: |dh| mean {bugs['dh_mean']:.3f} N m s "
        f"(max {bugs['dh_max']:.3f}); reward 25|dh| mean {25 * bugs['dh_mean']:.2f} (max {25 * bugs['dh_max']:.2f}); "
        f"post-capture rate mean {bugs['rate_mean_deg_s']:.2f} deg/s; with the chaser at rest {bugs['at_rest_max']:.1e}"
    )


if __name__ == "__main__":
    main()
