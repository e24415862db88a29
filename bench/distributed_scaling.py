"""Scaling of training with K rollout workers: env-steps/s collected, learner updates/s and the
update-to-data ratio for K = 0, 1, 2, and collection alone per worker, all in one run.

    .venv/bin/python -m bench.distributed_scaling [--preset fast] [--seconds 20] [--rounds 3] [--collect-seconds 8]

1. Baselines without Ray: the learner alone (updates/s on random replay, 1 and 2 torch threads,
   timed before and after the training runs) and one ``CaptureEnv`` of each worker batch size
   stepped alone (random actions, timed just before and after each collection).
2. The real trainer (:class:`policies.training.trainer.Trainer`, the preset's update-to-data ratio) for
   ``--seconds`` each: K = 0 (in process, 2 threads as ``capturelab train`` defaults to, and 1
   thread), then K = 1 and K = 2 Ray workers on a local Ray with a 1-thread learner (one core
   for the learner, one for the worker). Rates come from the run's own CSVs after warm-up:
   the median over windows of about 5 s. ``--rounds`` rounds interleave all of them (and the
   learner alone), and the goals use the median of per-round ratios.
3. Collection alone (no learner): K = 1, 2 workers of the real pool returning blocks as fast as
   they can, on the local Ray and on a simulated two-node cluster (one CPU per node); per
   worker against ``CaptureEnv`` of its batch size alone.

Goals (2 cores): K = 1 learner updates/s >= 1.15x the in-process loop's and within 10 % of the
learner alone; collection per worker >= 80 % of the env alone for K = 1, 2 (and across nodes).
The machine may be shared: figures of one run compare with each other, rerun when contended.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from learner_throughput import random_replay, time_updates

from policies.d4pg.networks import Actor, Learner
from policies.d4pg.presets import get_preset
from policies.training.raycluster import connect
from policies.training.trainer import Trainer
from policies.training.workers import env_shares
from sim import params as P
from sim.env import CaptureEnv
from tests.support.ray_cluster import two_node_cluster

WINDOW_S = 5.0
"""Width of the rate windows of a training run [s]."""


def env_alone(n: int, seconds: float, repeats: int) -> float:
    """Median env-steps/s of one CaptureEnv(n) stepped alone with random actions."""
    rates = []
    for r in range(repeats):
        env = CaptureEnv(n, seed=r, auto_reset=True)
        env.reset()
        rng = np.random.default_rng(r)
        actions = [rng.uniform(-1, 1, (n, 6)) * P.ACTION_BOUNDS for _ in range(16)]
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            env.step(actions[steps % 16])
            steps += 1
        rates.append(n * steps / (time.perf_counter() - start))
    return statistics.median(rates)


def learner_alone(preset, threads: int, repeats: int, seconds: float = 3.0) -> float:
    """Median updates/s of the preset's learner on random replay, ``repeats`` timings of ``seconds``."""
    torch.set_num_threads(threads)
    learner, replay = Learner(preset), random_replay(100_000)
    time_updates(learner, replay, 10)
    rates = []
    for _ in range(repeats):
        updates, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            learner.update(replay.sample(preset.batch_size))
            updates += 1
        rates.append(updates / (time.perf_counter() - start))
    return statistics.median(rates)


def _column(path: Path, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return np.array([float(r[x]) for r in rows]), np.array([float(r[y]) for r in rows])


def windowed_rates(out: Path) -> dict:
    """Median env-steps/s, updates/s and update-to-data ratio over ~5 s windows after warm-up."""
    t_u, updates = _column(out / "critic_loss.csv", "wall_time", "updates")
    t_s, steps = _column(out / "episodes.csv", "wall_time", "env_steps")
    if len(t_u) < 2 or t_u[-1] - t_u[0] < WINDOW_S:
        return {"env_steps_s": np.nan, "updates_s": np.nan, "utd": np.nan, "windows": 0}
    edges = np.arange(t_u[0], t_u[-1], WINDOW_S)
    u = np.interp(edges, t_u, updates)
    s = np.interp(edges, t_s, steps)
    du, ds = np.diff(u), np.diff(s)
    return {
        "env_steps_s": float(np.median(ds / WINDOW_S)),
        "updates_s": float(np.median(du / WINDOW_S)),
        "utd": float((u[-1] - u[0]) / (s[-1] - s[0])),
        "windows": len(du),
    }


def train_run(preset, actors: int, threads: int, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(preset, Path(tmp) / "run", seed=1, threads=threads, actors=actors, progress=False)
        trainer.run(seconds / 60.0)
        return windowed_rates(trainer.out)


def collect_alone(preset, count: int, seconds: float) -> float:
    """Env-steps/s per worker of ``count`` Ray workers collecting blocks without a learner."""
    from policies.training.ray_workers import RayWorkers

    ledger = [{"start": 0, "restarts": 0} for _ in range(count)]
    pool = RayWorkers(preset, 0, count, ledger)
    pool.publish(Actor(preset.hidden))
    steps, start = 0, None
    try:
        while start is None or time.perf_counter() - start < seconds:
            for i in pool.free():
                pool.submit(i, 0)
            blocks, _ = pool.wait(timeout=1.0)
            if start is None:  # the first blocks include start-up; count from here on
                start = time.perf_counter() if blocks else None
                continue
            steps += sum(b.env_steps for b in blocks)
        return steps / (time.perf_counter() - start) / count
    finally:
        pool.close()


def collection_ratio(preset, count: int, seconds: float, repeats: int) -> tuple[float, float, float]:
    """Median over ``repeats`` of (per-worker env-steps/s, the env alone, their ratio); the env
    alone is timed just before and after each collection, so both see the same machine load."""
    n = len(env_shares(preset, count)[0])
    runs = []
    for _ in range(repeats):
        before = env_alone(n, 2.0, 1)
        rate = collect_alone(preset, count, seconds)
        alone = (before + env_alone(n, 2.0, 1)) / 2
        runs.append((rate, alone, rate / alone))
    return tuple(statistics.median(r[i] for r in runs) for i in range(3))


CONFIGS = (("K=0, 2 threads", 0, 2), ("K=0, 1 thread", 0, 1), ("K=1, 1 thread", 1, 1), ("K=2, 1 thread", 2, 1))
"""Training runs of each round: label, rollout workers, learner threads."""


def _median(values) -> float:
    values = [v for v in values if np.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="fast")
    parser.add_argument("--seconds", type=float, default=20.0, help="training time of each run [s]")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the training runs (interleaved)")
    parser.add_argument("--collect-seconds", type=float, default=8.0, help="collection-alone time [s]")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each collection measurement")
    args = parser.parse_args()
    base = get_preset(args.preset)
    preset = base.with_changes(eval_episodes=16, eval_every_s=1e9, checkpoint_every_s=1e9)
    utd = preset.updates_per_step / preset.num_envs
    batch = {k: len(env_shares(preset, k)[0]) for k in (1, 2)}
    print(f"preset {preset.name}: {preset.num_envs} envs, target update-to-data ratio {utd:.5f}", flush=True)
    print(f"load average at start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)", flush=True)

    ray, _ = connect(None, num_cpus=2)  # idle while K = 0 runs
    rounds = []
    for _ in range(args.rounds):  # each round times everything once, so that ratios compare like with like
        row = {f"alone {t}": learner_alone(preset, t, 1) for t in (1, 2)}
        for label, actors, threads in CONFIGS:
            row[label] = train_run(preset, actors, threads, args.seconds)
        rounds.append(row)
        print(f"round {len(rounds)} done, load average {os.getloadavg()[0]:.1f}", flush=True)
    alone = {t: _median(r[f"alone {t}"] for r in rounds) for t in (1, 2)}
    print(f"\nlearner alone: {alone[1]:.1f} updates/s (1 thread), {alone[2]:.1f} (2 threads); median of {args.rounds}")
    print(f"training, {args.seconds:.0f} s each, medians over {args.rounds} rounds of {WINDOW_S:.0f}-s window medians")
    print(f"{'':16} {'env-steps/s':>12} {'updates/s':>10} {'UTD':>9} {'vs UTD':>7}")
    for label, _, _ in CONFIGS:
        m = {key: _median(r[label][key] for r in rounds) for key in ("env_steps_s", "updates_s", "utd")}
        print(f"{label:16} {m['env_steps_s']:>12.0f} {m['updates_s']:>10.1f} {m['utd']:>9.5f} {m['utd'] / utd:>7.3f}")

    collect = {f"local K={k}": collection_ratio(preset, k, args.collect_seconds, args.repeats) for k in (1, 2)}
    ray.shutdown()
    with two_node_cluster() as address:
        ray, _ = connect(address, num_cpus=2)
        collect["2 nodes K=2"] = collection_ratio(preset, 2, args.collect_seconds, args.repeats)
        ray.shutdown()
    print(f"\ncollection alone (no learner), per worker, median of {args.repeats}")
    for label, (rate, alone_rate, ratio) in collect.items():
        n = batch[2 if "K=2" in label else 1]
        print(f"{label:12} {rate:>9.0f} env-steps/s per worker; CaptureEnv({n}) alone {alone_rate:.0f}: {ratio:.0%}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")

    def ratio(num, den):  # median over rounds of a per-round ratio
        return _median(num(r) / den(r) for r in rounds)

    print("\ngoals (per-round ratios, median)")
    k1 = lambda r: r["K=1, 1 thread"]["updates_s"]  # noqa: E731
    print(
        f"K=1 updates/s / in-process, 2 threads: {ratio(k1, lambda r: r['K=0, 2 threads']['updates_s']):.2f}x (>= 1.15)"
    )
    print(f"K=1 updates/s / in-process, 1 thread: {ratio(k1, lambda r: r['K=0, 1 thread']['updates_s']):.2f}x")
    print(f"K=1 updates/s / learner alone, 1 thread: {ratio(k1, lambda r: r['alone 1']):.0%} (>= 90 %)")
    for label, (_, _, share) in collect.items():
        print(f"collection {label}: {share:.0%} of the env alone (>= 80 %)")


if __name__ == "__main__":
    main()
