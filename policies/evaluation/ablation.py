"""The ablation of the averaged actor at equal budget: a run's final checkpoint holds both the
online actor and its Polyak average (preset ``actor_average_tau``), trained on the same data,
so flying each greedily on the same seeded starts separates that lever from seed variation
without training twice. ``policies.shipping.ship`` stores it in the model card and
``capturelab report ... --averaging-ablation N`` prints it for any runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import torch

from policies.evaluation.evaluate import summarise
from policies.evaluation.rollout import run_greedy_episodes
from policies.registry import ActorPolicy, actor_from_state

ABLATION_EPISODES = 1000
ABLATION_SEED = 0
"""The reporting seed (never the selection seed of ``policies.shipping.ship``)."""


def averaging_ablation(
    run: Path, episodes: int = ABLATION_EPISODES, log: Callable[[str], None] | None = None
) -> dict | None:
    """The averaged and the raw actor of ``run``'s final checkpoint, ``episodes`` greedy analytic
    episodes each from the seed-:data:`ABLATION_SEED` starts: ``{run, seed, updates,
    actor_average_tau, averaged: {capture_rate, mean_return}, raw: {...}}``, or None when the
    run keeps no averaged actor. ValueError naming the run when it has no checkpoint."""
    path = Path(run) / "checkpoint.pt"
    if not path.is_file():
        raise ValueError(f"{run} has no checkpoint.pt to ablate")
    learner = torch.load(path, map_location="cpu", weights_only=True)["learner"]
    if "averaged_actor" not in learner:
        return None
    config = json.loads((Path(run) / "config.json").read_text())
    row = {
        "run": str(run),
        "seed": config["seed"],
        "updates": learner["updates"],
        "actor_average_tau": config["preset"]["actor_average_tau"],
    }
    for label, key in (("averaged", "averaged_actor"), ("raw", "actor")):
        actor = actor_from_state(learner[key], f"{path} entry {key!r}")
        s = summarise(run_greedy_episodes(ActorPolicy(actor, label), episodes, seed=ABLATION_SEED))
        row[label] = {"capture_rate": s["capture_rate"], "mean_return": s["mean_return"]}
        if log is not None:
            log(f"ablation {Path(run).name} {label}: capture {s['capture_rate']:.1%}")
    return row


def ablation_table(rows: list[dict]) -> str:
    """One line per run: averaged vs raw capture rate and return, then their means."""
    if not rows:
        return "averaged-actor ablation: no run keeps an averaged actor"
    lines = ["averaged-actor ablation (final checkpoint, the same starts for both actors):"]
    for r in rows:
        a, w = r["averaged"], r["raw"]
        lines.append(
            f"  seed {r['seed']} ({r['updates']:,} updates): averaged {a['capture_rate']:.1%} "
            f"(return {a['mean_return']:.1f})  raw {w['capture_rate']:.1%} (return {w['mean_return']:.1f})"
        )
    mean = {k: sum(r[k]["capture_rate"] for r in rows) / len(rows) for k in ("averaged", "raw")}
    lines.append(f"  mean over {len(rows)} runs: averaged {mean['averaged']:.1%}  raw {mean['raw']:.1%}")
    return "\n".join(lines)
