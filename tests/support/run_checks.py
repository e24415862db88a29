"""Checks of a training run folder shared by the trainer tests (in process and on Ray)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import torch

from policies.training.workers import env_shares


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def check_bookkeeping(out: Path) -> tuple[dict, list[dict]]:
    """Replay, counters, worker ledger and episode log of the run in ``out`` agree: every
    transition and every episode the workers delivered is counted once. Returns the
    checkpoint and the ledger."""
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    config = json.loads((out / "config.json").read_text())
    ledger = json.loads((out / "workers.json").read_text())["workers"]
    episodes = rows(out / "episodes.csv")
    n_step = config["preset"]["n_step"]
    with np.load(out / "replay.npz") as replay:
        size, total = int(replay["size"]), int(replay["total_added"])
        done = replay["done"][:size]
        stored = np.concatenate([replay["obs"][:size], replay["action"][:size]], axis=1)
    assert size == total > 0  # nothing overwritten in a tiny run
    assert total == sum(w["transitions"] for w in ledger)
    assert ckpt["env_steps"] == sum(w["env_steps"] for w in ledger)
    assert ckpt["episodes"] == sum(w["episodes"] for w in ledger) == len(episodes)
    assert [int(r["episode"]) for r in episodes] == list(range(1, len(episodes) + 1))
    assert len(np.unique(stored, axis=0)) == size  # no transition stored twice
    # Each ended episode drains min(length, N) transitions with done = 1, in the same block.
    assert int(done.sum()) == sum(min(int(r["length"]), n_step) for r in episodes)
    shares = env_shares(run_preset(config), max(config["actors"], 1))
    for w in ledger:  # steps still held in N-step windows: at most N per env and start
        envs = len(shares[w["worker"]])
        assert 0 <= w["env_steps"] - w["transitions"] <= n_step * envs * (w["start"] + 1)
        assert sum(int(r["worker"]) == w["worker"] for r in episodes) == w["episodes"]
    return ckpt, ledger


def run_preset(config: dict):
    from policies.d4pg.presets import Preset

    return Preset(**{**config["preset"], "hidden": tuple(config["preset"]["hidden"])})
