"""Learner throughput of the D4PG presets: updates/s and samples/s (batch x updates/s).

    .venv/bin/python -m bench.learner_throughput [--updates 300] [--threads 2] [--repeats 3] [--compile]

Each preset's learner is fed uniform batches from a replay of random transitions; the
median of ``--repeats`` timings of ``--updates`` updates is reported (after 20 warm-up
updates). Figures depend on what else the machine runs: compare rows of one run only.

``--compile`` instead times ``v3-slow`` with bf16 twice, eager and with every network's forward
pass under ``torch.compile`` (compiled before timing), alternately in thread CPU per update, so
the ratio holds on a machine busy with other work (``docs/training.md``, "Learning-speed arms").
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from policies.d4pg.networks import Learner
from policies.d4pg.presets import PRESETS
from policies.d4pg.replay import ReplayBuffer


def random_replay(n: int, seed: int = 0) -> ReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(n)
    buf.add(
        {
            "obs": rng.uniform(-1, 1, (n, 16)),
            "action": rng.uniform(-1, 1, (n, 6)),
            "ret": rng.uniform(-100, 125, n),
            "next_obs": rng.uniform(-1, 1, (n, 16)),
            "done": rng.uniform(size=n) < 0.05,
            "discount": np.full(n, 0.95),
        }
    )
    return buf


def time_updates(learner: Learner, replay: ReplayBuffer, updates: int) -> float:
    """Updates per second over ``updates`` sampled updates."""
    start = time.perf_counter()
    for _ in range(updates):
        learner.update(replay.sample(learner.preset.batch_size))
    return updates / (time.perf_counter() - start)


def cpu_ms_per_update(learner: Learner, replay: ReplayBuffer, updates: int) -> float:
    """Thread CPU per update [ms] over ``updates`` sampled updates."""
    start = time.thread_time()
    for _ in range(updates):
        learner.update(replay.sample(learner.preset.batch_size))
    return (time.thread_time() - start) / updates * 1e3


def compiled(learner: Learner) -> Learner:
    """``learner`` with the forward pass of every network it trains or bootstraps on under ``torch.compile``."""
    for net in (learner.actor, learner.critic, learner.target_actor, learner.target_critic):
        if net is not None:
            net.forward = torch.compile(net.forward)
    return learner


def compare_compile(replay: ReplayBuffer, updates: int, repeats: int) -> None:
    """Print the eager and the compiled learner's thread CPU per update, ``repeats`` alternating pairs."""
    preset = PRESETS["v3-slow"].with_changes(bf16=True)
    eager, under_compile = Learner(preset), compiled(Learner(preset))
    start = time.perf_counter()
    cpu_ms_per_update(under_compile, replay, 5)
    print(f"torch.compile: {time.perf_counter() - start:.0f} s to compile (v3-slow, bf16)")
    cpu_ms_per_update(eager, replay, 20)
    pairs = [
        (cpu_ms_per_update(eager, replay, updates), cpu_ms_per_update(under_compile, replay, updates))
        for _ in range(repeats)
    ]
    for e, c in pairs:
        print(f"  eager {e:6.2f} ms   compiled {c:6.2f} ms of thread CPU per update")
    print(f"  compiled / eager, median of {repeats}: {statistics.median(c / e for e, c in pairs):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--compile", action="store_true", help="time torch.compile against eager instead of the presets"
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    replay = random_replay(100_000)
    if args.compile:
        compare_compile(replay, min(args.updates, 150), max(args.repeats, 5))
        return
    variants = [(name, p) for name, p in PRESETS.items()]
    fp32 = PRESETS["v2"].with_changes(bf16=False)
    variants += [
        ("fast, fp32", PRESETS["fast"].with_changes(bf16=False)),
        ("v2, fp32", fp32),  # the learning-speed arms (docs/training.md, "Learning-speed arms")
        ("LayerNorm", fp32.with_changes(critic_norm="layer")),
        ("CrossQ", fp32.with_changes(critic_norm="batch_renorm", target_networks=False)),
    ]
    print(f"torch {torch.__version__}, {args.threads} thread(s), median of {args.repeats} x {args.updates} updates")
    print(f"{'preset':<12} {'batch':>5} {'bf16':>5} {'updates/s':>10} {'samples/s':>10}")
    for name, preset in variants:
        learner = Learner(preset)
        time_updates(learner, replay, 20)
        rate = statistics.median(time_updates(learner, replay, args.updates) for _ in range(args.repeats))
        print(f"{name:<12} {preset.batch_size:>5} {preset.bf16!s:>5} {rate:>10.1f} {rate * preset.batch_size:>10.0f}")


if __name__ == "__main__":
    main()
