"""Choose, evaluate and ship a trained actor as ``policies/trained/d4pg.pt`` with its model card.

    .venv/bin/python -m policies.ship --run runs/NAME [--candidates 4] [--pymunk-episodes 200]

1. Selection: the ``--candidates`` actors with the best greedy evaluations in the run's
   ``eval.csv`` (plus ``best_actor.pt``) are re-evaluated on 1000 analytic episodes with
   :data:`SELECTION_SEED`; the best capture rate (then mean return) wins. The reported
   figures below use other seeds, so they are not inflated by this choice.
2. Evaluation of the chosen actor (the figures of the model card): analytic, 1000 episodes,
   seed 0; the 200-episode analytic check the artifact test repeats; pymunk, 200 episodes,
   seed 0; the Table 4 and perturbation experiments in both simulators (figures under
   ``policies/trained/figures/`` for the pymunk twin, ``out/experiments/`` for both).
3. Writes ``d4pg.pt`` (actor state dict only) and ``model_card.json``; ``MODEL_CARD.md`` is
   the human summary of that JSON.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import sys
import time
from pathlib import Path

import torch

from .evaluate import evaluate, summarise
from .experiments import run_experiments
from .registry import SHIPPED_WEIGHTS, TRAINED_DIR, load_actor, load_policy
from .rollout import run_greedy_episodes

SELECTION_SEED = 777
REPORT_SEED = 0
GUARD_EPISODES = 200
PAPER = {"capture_rate": 29 / 35, "mean_return": 77.4, "post_capture_rate_deg_s": {"mean": -1.47, "std": 2.85},
         "source": "original-system.md 11.3: the last 35 greedy test videos of the shipped policy"}


def log(msg: str) -> None:
    print(f"[ship {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def candidates(run: Path, count: int) -> list[Path]:
    with open(run / "eval.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    rows.sort(key=lambda r: (float(r["capture_rate"]), float(r["mean_return"])), reverse=True)
    paths = [run / "actors" / f"actor_{int(r['updates']):08d}.pt" for r in rows[:count]]
    return [p for p in paths if p.is_file()]


def select(run: Path, count: int) -> tuple[Path, list[dict]]:
    table = []
    for path in candidates(run, count):
        s = summarise(run_greedy_episodes(load_policy(path), 1000, seed=SELECTION_SEED))
        table.append({"actor": str(path), "capture_rate": s["capture_rate"], "mean_return": s["mean_return"]})
        log(f"selection {path.name}: capture {s['capture_rate']:.1%} return {s['mean_return']:.1f}")
    best = max(table, key=lambda r: (r["capture_rate"], r["mean_return"]))
    return Path(best["actor"]), table


def machine() -> str:
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.processor())
    import os

    return f"{os.cpu_count()} CPU cores ({cpu}), {platform.system()} {platform.release()}, torch {torch.__version__} CPU"


def main() -> int:
    parser = argparse.ArgumentParser(description="choose, evaluate and ship a trained actor")
    parser.add_argument("--run", required=True)
    parser.add_argument("--candidates", type=int, default=4)
    parser.add_argument("--pymunk-episodes", type=int, default=200)
    parser.add_argument("--actor", default=None, help="skip selection and ship this actor file")
    args = parser.parse_args()
    run = Path(args.run)
    torch.set_num_threads(1)

    chosen, table = (Path(args.actor), []) if args.actor else select(run, args.candidates)
    log(f"chosen {chosen}")
    TRAINED_DIR.mkdir(exist_ok=True)
    torch.save(load_actor(chosen).state_dict(), SHIPPED_WEIGHTS)

    analytic = evaluate("d4pg", 1000, REPORT_SEED, "analytic")
    log(f"analytic 1000: capture {analytic['capture_rate']:.1%}")
    guard = evaluate("d4pg", GUARD_EPISODES, REPORT_SEED, "analytic")
    experiments = {}
    for sim in ("analytic", "pymunk"):
        figures = TRAINED_DIR / "figures" if sim == "pymunk" else Path("out") / "experiments"
        experiments[sim] = run_experiments(load_policy("d4pg"), sim, figures, log)
        for e in experiments[sim]:
            if "figure" in e:
                e["figure"] = str(Path(e["figure"]).relative_to(TRAINED_DIR)) if sim == "pymunk" else e["figure"]
    pymunk = evaluate("d4pg", args.pymunk_episodes, REPORT_SEED, "pymunk", log)
    log(f"pymunk {args.pymunk_episodes}: capture {pymunk['capture_rate']:.1%}")

    checkpoint = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    config = json.loads((run / "config.json").read_text())
    step = int(chosen.stem.split("_")[-1]) if chosen.stem.startswith("actor_") else None
    with open(run / "eval.csv", newline="") as f:
        at_choice = next((r for r in csv.DictReader(f) if step is not None and int(r["updates"]) == step), None)
    card = {
        "policy": "d4pg",
        "weights": "d4pg.pt",
        "preset": config["preset"],
        "seed": config["seed"],
        "run": str(run),
        "chosen_actor": chosen.name,
        "training": {
            "at_chosen_actor": at_choice,
            "whole_run": {"wall_time_s": checkpoint["wall_time"], "env_steps": checkpoint["env_steps"],
                          "updates": checkpoint["learner"]["updates"], "episodes": checkpoint["episodes"]},
        },
        "machine": machine(),
        "selection": {"seed": SELECTION_SEED, "episodes": 1000, "candidates": table},
        "evaluation": {
            "analytic": analytic,
            "analytic_guard": {"episodes": GUARD_EPISODES, "seed": REPORT_SEED, "capture_rate": guard["capture_rate"]},
            "pymunk": pymunk,
            "experiments": experiments,
        },
        "paper": PAPER,
    }
    (TRAINED_DIR / "model_card.json").write_text(json.dumps(card, indent=2) + "\n")
    log("wrote model_card.json; write MODEL_CARD.md from it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
