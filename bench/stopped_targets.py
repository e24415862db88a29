"""Capture when the target is stopped and turned: the paper's second perturbation experiment flown
from many starts instead of Table 4's IC 2 alone, per policy, in both simulators.

Each of ``--episodes`` seeded Table 3 starts (the first the twin accepts) is flown twice per policy
and simulator: as drawn, and with the experiment's perturbation at 8 s
(:data:`sim.params.PERTURBATION_TIME`): the target's spin stopped and its attitude turned by an
angle drawn within +/-60 deg (:data:`sim.params.TARGET_TURN`; one seeded draw per start, the same
for every policy), through the experiment's own episode classes
(:mod:`policies.evaluation.experiments`). Where the turned target would overlap the chaser the twin
refuses the turn and the target is only stopped (counted as ``turn refused``). An episode that ended
before 8 s is not perturbed (counted apart). Every policy flies the controller of ``--tracking-gain``.
``--trace`` first prints the experiment's own run (Table 4 IC 2, +60 deg at 8 s) per policy and
simulator: the end-effector's distance to the docking port every 5 s.

    .venv/bin/python -m bench.stopped_targets [--policies d4pg runs/NAME/best_actor.pt] [--episodes 100] \\
        [--sims analytic pymunk] [--seed 21] [--trace]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from policies.evaluation.comparison import twin_starts
from policies.evaluation.experiments import EPISODES, run_episode
from policies.registry import load_policy
from sim import params as P
from sim.initial_conditions import InitialConditions, sample
from sim.task import Outcome

TRACE_EVERY_S = 5.0


class Stop:
    """The experiment's perturbation with one start's turn [rad]: stop, then turn (stop only where refused)."""

    def __init__(self, turn: float):
        self.turn, self.applied, self.refused = turn, False, False

    def __call__(self, episode) -> None:
        self.applied = True
        try:
            episode.stop_and_turn_target(self.turn)
        except ValueError:  # the twin refuses a turned pose that overlaps the chaser
            self.refused = True
            episode.stop_and_turn_target(0.0)


def fly(episode, policy, starts, turns: np.ndarray | None) -> dict:
    """Fly every start (with the stop and its turn when ``turns`` is given); counts of the outcomes."""
    captured = ended_early = refused = 0
    for i in range(len(starts)):
        stop = None if turns is None else Stop(float(turns[i]))
        captured += run_episode(episode, policy, starts.subset(i), "stopped", "table3", i, stop).captured
        if stop is not None:
            ended_early += not stop.applied
            refused += stop.refused
    return {"captured": captured, "ended_early": ended_early, "refused": refused}


def trace(episode, policy) -> str:
    """The experiment's run (IC 2, +60 deg at 8 s): "t: end-effector to port [m]" every 5 s, and the outcome."""
    obs, points = episode.reset(InitialConditions.table4("ic2")), []
    every = round(TRACE_EVERY_S / P.CONTROL_DT)
    for step in range(1, P.MAX_EPISODE_STEPS + 1):
        obs, _, done, info = episode.step(policy(obs[None])[0])
        if step % every == 0 or done:
            points.append(f"{step * P.CONTROL_DT:g} s {info['docking_distance']:.2f}")
        if done:
            return ", ".join(points) + f" -> {Outcome(int(info['outcome'])).label}"
        if step == round(P.PERTURBATION_TIME / P.CONTROL_DT):
            episode.stop_and_turn_target(P.TARGET_TURN)
    raise AssertionError("an episode ends by its last step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policies", nargs="+", default=["d4pg"])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--sims", nargs="+", choices=sorted(EPISODES), default=["analytic", "pymunk"])
    parser.add_argument("--seed", type=int, default=21, help="seed of the starts and the turns")
    parser.add_argument("--tracking-gain", type=float, default=0.0)
    parser.add_argument("--trace", action="store_true", help="first trace the experiment's own IC 2 run")
    args = parser.parse_args()
    if args.trace:
        print("IC 2 stopped and turned +60 deg at 8 s: end-effector to docking port [m]")
        for name in args.policies:
            for sim in args.sims:
                print(
                    f"  {name} ({sim}): {trace(EPISODES[sim](seed=0, tracking_gain=args.tracking_gain), load_policy(name))}"
                )
    rng = np.random.default_rng(args.seed)
    starts, _ = twin_starts(sample(rng, 3 * args.episodes, P.get_variant(P.DEFAULT_VARIANT)), args.episodes)
    turns = rng.uniform(-P.TARGET_TURN, P.TARGET_TURN, size=len(starts))
    print(
        f"{len(starts)} Table 3 starts (seed {args.seed}); stopped at {P.PERTURBATION_TIME:g} s and turned within "
        f"+/-{math.degrees(P.TARGET_TURN):g} deg; tracking gain {args.tracking_gain:g}"
    )
    print(f"{'policy':>40} | {'sim':>8} | as drawn | stopped and turned | ended before 8 s | turn refused")
    for name in args.policies:
        policy = load_policy(name)
        for sim in args.sims:
            episode = EPISODES[sim](seed=0, tracking_gain=args.tracking_gain)
            plain = fly(episode, policy, starts, None)
            stopped = fly(episode, policy, starts, turns)
            n = len(starts)
            print(
                f"{name:>40} | {sim:>8} | {100 * plain['captured'] / n:>7.1f}% | {100 * stopped['captured'] / n:>17.1f}% | "
                f"{stopped['ended_early']:>16} | {stopped['refused']:>12}",
                flush=True,
            )


if __name__ == "__main__":
    main()
