"""A peer at equal wall time: sb3-contrib's CrossQ, with its defaults, on the Gymnasium capture env.

    .venv/bin/pip install sb3-contrib          # not a dependency of the project
    .venv/bin/python -m bench.sb3_peer [--minutes 30] [--seed 1] [--eval-every 3] [--out out/sb3_peer]

One environment (``gymnasium.make("capturelab/Capture-v0")``, the paper's task and reward) and
``sb3_contrib.CrossQ("MlpPolicy", env, seed=S)`` with nothing else set, trained in chunks of
``--chunk`` env steps on one torch thread until ``--minutes`` of training wall time have passed.
Every ``--eval-every`` minutes, and at the end, its deterministic policy flies the trainer's own
greedy evaluation (the 512 fixed seeded episodes of ``policies.training.trainer.EVAL_SEED``), so its
capture rates compare with a run's ``eval.csv`` line by line; the evaluations' time is not counted
as training. Prints one line per evaluation and writes them to ``OUT/eval.csv``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch

from policies.evaluation.evaluate import summarise
from policies.evaluation.rollout import run_greedy_episodes
from policies.training.trainer import EVAL_SEED

COLUMNS = ("env_steps", "wall_time", "capture_rate", "mean_return", "collided", "timeout")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--eval-every", type=float, default=3.0, help="minutes of training between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=512)
    parser.add_argument("--chunk", type=int, default=2_000, help="env steps per learn() call")
    parser.add_argument("--out", type=Path, default=Path("out/sb3_peer"))
    args = parser.parse_args()
    try:
        import gymnasium as gym
        from sb3_contrib import CrossQ
    except ImportError as exc:
        raise SystemExit(f"bench.sb3_peer needs sb3-contrib: .venv/bin/pip install sb3-contrib ({exc})") from None
    import sim  # noqa: F401  (registers capturelab/Capture-v0)

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    model = CrossQ("MlpPolicy", gym.make("capturelab/Capture-v0"), seed=args.seed, verbose=0)
    print(f"sb3-contrib CrossQ defaults, seed {args.seed}, {args.minutes:g} min of training, one thread")

    def policy(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs.astype(np.float32), deterministic=True)[0]

    trained, next_eval, rows = 0.0, 0.0, []
    with open(args.out / "eval.csv", "w", newline="") as f:
        log = csv.writer(f)
        log.writerow(COLUMNS)
        while True:
            if trained >= next_eval or trained >= args.minutes * 60:
                s = summarise(run_greedy_episodes(policy, args.eval_episodes, seed=EVAL_SEED))
                row = (model.num_timesteps, round(trained, 1), s["capture_rate"], s["mean_return"])
                row += (
                    s["outcomes"].get("collided", 0) / args.eval_episodes,
                    s["outcomes"].get("timeout", 0) / args.eval_episodes,
                )
                log.writerow(row)
                f.flush()
                rows.append(row)
                print(
                    f"[{trained / 60:6.1f} min] env steps {row[0]:,}  greedy capture {row[2]:.1%}  "
                    f"return {row[3]:.1f}  collided {row[4]:.1%}",
                    flush=True,
                )
                next_eval += args.eval_every * 60
                if trained >= args.minutes * 60:
                    break
            start = time.perf_counter()
            model.learn(total_timesteps=args.chunk, reset_num_timesteps=False)
            trained += time.perf_counter() - start
    print(f"best greedy capture {max(r[2] for r in rows):.1%}, final {rows[-1][2]:.1%}")


if __name__ == "__main__":
    main()
