"""``capturelab train``: D4PG on the batched analytic env, resumable, with CSV metrics.

Run folder layout (``--out runs/NAME``)::

    config.json        preset, seed, threads
    checkpoint.pt      learner (actor, critic, targets, optimisers), counters, RNG states
    replay.npz         the replay buffer at the last checkpoint (for --resume)
    episodes.csv       one row per training episode (unshaped return)
    critic_loss.csv    mean critic loss per 100 updates
    eval.csv           greedy evaluations on a fixed seeded set (never stored in replay)
    actors/            the actor state dict at each evaluation
    best_actor.pt      the actor with the best greedy evaluation so far (best.json says which)

``--minutes`` is the run's total training wall time; ``--resume`` continues a killed or
finished run up to that total (episodes in flight at the kill are restarted).
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from sim import params as P
from sim.env import CaptureEnv
from sim.task import Outcome

from .d4pg import Learner
from .nstep import NStepWindow
from .presets import Preset, get_preset
from .registry import NOISE_SIGMA, ActorPolicy
from .replay import ReplayBuffer
from .rollout import run_greedy_episodes

EVAL_SEED = 20_211_125
"""Seed of the fixed greedy evaluation set used during training (disjoint from evaluate's default)."""
LOSS_EVERY = 100
"""Updates per critic-loss row."""

EPISODE_COLUMNS = (
    "episode",
    "env_steps",
    "updates",
    "wall_time",
    "return",
    "captured",
    "post_capture_rate_deg_s",
    "target_spin_deg_s",
    "outcome",
    "noise_scale",
)
EVAL_COLUMNS = (
    "episodes",
    "env_steps",
    "updates",
    "wall_time",
    "capture_rate",
    "mean_return",
    "collided",
    "off_table",
    "timeout",
    "post_capture_rate_deg_s_mean",
    "post_capture_rate_deg_s_std",
)


def _atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


class CsvLog:
    """Append-only CSV with a fixed header, flushed at every checkpoint."""

    def __init__(self, path: Path, columns: tuple[str, ...]):
        new = not path.exists()
        self.file = open(path, "a", newline="")  # noqa: SIM115 - kept open for the whole run
        self.writer = csv.writer(self.file)
        if new:
            self.writer.writerow(columns)

    def rows(self, rows) -> None:
        self.writer.writerows(rows)

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()


class Trainer:
    """One training run in ``out`` (created, or resumed with ``resume=True``)."""

    def __init__(self, preset: Preset, out: str | Path, seed: int = 0, resume: bool = False, threads: int = 2):
        self.out = Path(out)
        self.checkpoint_path = self.out / "checkpoint.pt"
        self.replay_path = self.out / "replay.npz"
        if resume and not self.checkpoint_path.is_file():
            raise ValueError(f"cannot resume: {self.checkpoint_path} does not exist")
        if not resume and self.checkpoint_path.exists():
            raise ValueError(f"{self.out} already holds a run; pass --resume to continue it or choose another --out")
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "actors").mkdir(exist_ok=True)
        torch.set_num_threads(threads)
        if resume:
            config = json.loads((self.out / "config.json").read_text())
            preset = Preset(**{**config["preset"], "hidden": tuple(config["preset"]["hidden"])})
            seed = config["seed"]
        self.preset, self.seed = preset, seed
        (self.out / "config.json").write_text(
            json.dumps({"preset": preset.as_dict(), "seed": seed, "threads": threads}, indent=2)
        )

        torch.manual_seed(seed)
        self.noise_rng = np.random.default_rng(seed + 1)
        self.sample_gen = torch.Generator().manual_seed(seed + 2)
        k = preset.num_envs
        self.env = CaptureEnv(k, variant=preset.variant, seed=seed, auto_reset=True)
        self.noise_scale = np.geomspace(preset.noise_max, preset.noise_min, k)
        self.noise_std = self.noise_scale[:, None] * NOISE_SIGMA
        self.window = NStepWindow(k, preset.n_step, preset.gamma)
        self.replay = ReplayBuffer(preset.replay_capacity)
        self.learner = Learner(preset)
        self.episodes = 0
        self.env_steps = 0
        self.wall_time = 0.0
        self.best = {"capture_rate": -1.0, "mean_return": -math.inf}
        if resume:
            self._load()

        self.episode_log = CsvLog(self.out / "episodes.csv", EPISODE_COLUMNS)
        self.loss_log = CsvLog(self.out / "critic_loss.csv", ("updates", "wall_time", "critic_loss"))
        self.eval_log = CsvLog(self.out / "eval.csv", EVAL_COLUMNS)
        self.recent_return: list[float] = []
        self.recent_capture: list[bool] = []
        self.loss_sum, self.loss_n = 0.0, 0

    # ---------------------------------------------------------------------------------
    def _load(self) -> None:
        state = torch.load(self.checkpoint_path, map_location="cpu", weights_only=True)
        self.learner.load_state_dict(state["learner"])
        self.episodes, self.env_steps, self.wall_time = state["episodes"], state["env_steps"], state["wall_time"]
        self.best = json.loads(state["best"])
        rng = json.loads(state["rng"])
        self.noise_rng.bit_generator.state = rng["noise"]
        self.env.rng.bit_generator.state = rng["env"]
        torch.set_rng_state(state["torch_rng"])
        self.sample_gen.set_state(state["sample_rng"])
        if self.replay_path.is_file():
            self.replay.load(self.replay_path)

    def checkpoint(self) -> None:
        """Write the replay, then the checkpoint (both atomically), and flush the logs."""
        self.replay.save(self.replay_path)
        rng = {"noise": self.noise_rng.bit_generator.state, "env": self.env.rng.bit_generator.state}
        _atomic_torch_save(
            {
                "learner": self.learner.state_dict(),
                "episodes": self.episodes,
                "env_steps": self.env_steps,
                "wall_time": self.wall_time,
                "best": json.dumps(self.best),
                "rng": json.dumps(rng),
                "torch_rng": torch.get_rng_state(),
                "sample_rng": self.sample_gen.get_state(),
                "replay_position": self.replay.position,
            },
            self.checkpoint_path,
        )
        for log in (self.episode_log, self.loss_log, self.eval_log):
            log.flush()

    def evaluate(self) -> dict:
        """Greedy episodes on the fixed set; saves the actor, and best_actor.pt if it is the best."""
        actor = self.learner.greedy_actor
        res = run_greedy_episodes(
            ActorPolicy(actor, "eval"), self.preset.eval_episodes, seed=EVAL_SEED, variant=self.preset.variant
        )
        post = np.degrees(res.post_capture_rate[res.captured])
        row = {
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "updates": self.learner.updates,
            "wall_time": round(self.wall_time, 1),
            "capture_rate": res.capture_rate,
            "mean_return": float(res.ret.mean()),
            "collided": float((res.outcome == Outcome.COLLIDED).mean()),
            "off_table": float((res.outcome == Outcome.OFF_TABLE).mean()),
            "timeout": float((res.outcome == Outcome.TIMEOUT).mean()),
            "post_capture_rate_deg_s_mean": float(post.mean()) if len(post) else math.nan,
            "post_capture_rate_deg_s_std": float(post.std()) if len(post) else math.nan,
        }
        self.eval_log.rows([[row[c] for c in EVAL_COLUMNS]])
        self.eval_log.flush()
        state = actor.state_dict()
        torch.save(state, self.out / "actors" / f"actor_{self.learner.updates:08d}.pt")
        if (row["capture_rate"], row["mean_return"]) > (self.best["capture_rate"], self.best["mean_return"]):
            self.best = row
            _atomic_torch_save(state, self.out / "best_actor.pt")
            (self.out / "best.json").write_text(json.dumps(row, indent=2))
        return row

    # ---------------------------------------------------------------------------------
    def _log_episodes(self, info: dict, done: np.ndarray) -> None:
        rows = []
        for i in np.flatnonzero(done):
            self.episodes += 1
            captured = info["outcome"][i] == Outcome.CAPTURED
            ret = float(info["episode_return"][i])
            rows.append(
                [
                    self.episodes,
                    self.env_steps,
                    self.learner.updates,
                    round(self.wall_time, 2),
                    round(ret, 3),
                    int(captured),
                    round(math.degrees(info["post_capture_rate"][i]), 4) if captured else "",
                    round(math.degrees(info["target_spin"][i]), 4),
                    Outcome(int(info["outcome"][i])).label,
                    round(float(self.noise_scale[i]), 4),
                ]
            )
            self.recent_return.append(ret)
            self.recent_capture.append(bool(captured))
        self.episode_log.rows(rows)
        del self.recent_return[:-500], self.recent_capture[:-500]

    def run(self, minutes: float) -> dict:
        """Train until the run's total wall time reaches ``minutes``; returns the last evaluation."""
        budget = minutes * 60.0
        p = self.preset
        bounds = P.ACTION_BOUNDS
        obs = self.env.reset()
        self.window.clear()
        last_ckpt = last_eval = self.wall_time
        last_eval = -math.inf if self.learner.updates == 0 and self.wall_time == 0 else last_eval
        start = time.perf_counter() - self.wall_time
        rate_t, rate_u = time.perf_counter(), self.learner.updates
        ups = 0.0
        bar = tqdm(
            total=round(budget),
            initial=min(round(self.wall_time), round(budget)),
            unit="s",
            file=sys.stderr,
            mininterval=5.0,
            dynamic_ncols=True,
            desc=f"train {p.name}",
        )
        last_row = {}
        while self.wall_time < budget:
            with torch.no_grad():
                action = self.learner.actor(torch.from_numpy(obs)).numpy().astype(np.float64)
            action = np.clip(action + self.noise_rng.normal(size=action.shape) * self.noise_std, -bounds, bounds)
            self.env.collision_penalty = p.collision_penalty_at(self.env_steps)
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            done = terminated | truncated
            reached = info["final_observation"] if done.any() else next_obs
            self.replay.add(self.window.push(obs, action / bounds, reward, reached, done))
            self.env_steps += p.num_envs
            if done.any():
                self._log_episodes(info, done)
            obs = next_obs

            if len(self.replay) >= max(p.warmup, p.batch_size):
                for _ in range(p.updates_per_step):
                    self.loss_sum += self.learner.update(self.replay.sample(p.batch_size, self.sample_gen))
                    self.loss_n += 1
                    if self.loss_n == LOSS_EVERY:
                        self.loss_log.rows(
                            [[self.learner.updates, round(self.wall_time, 2), round(self.loss_sum / self.loss_n, 5)]]
                        )
                        self.loss_sum, self.loss_n = 0.0, 0

            self.wall_time = time.perf_counter() - start
            if self.wall_time - last_eval >= p.eval_every_s or self.wall_time >= budget:
                last_row = self.evaluate()
                last_eval = self.wall_time
                tqdm.write(
                    f"[eval] {self.wall_time / 60:6.1f} min  updates {self.learner.updates}  "
                    f"greedy capture {last_row['capture_rate']:.1%}  return {last_row['mean_return']:.1f}  "
                    f"collided {last_row['collided']:.1%}  best {self.best['capture_rate']:.1%}",
                    file=sys.stderr,
                )
            if self.wall_time - last_ckpt >= p.checkpoint_every_s or self.wall_time >= budget:
                self.checkpoint()
                last_ckpt = self.wall_time
            now = time.perf_counter()
            if now - rate_t >= 5.0:
                ups = (self.learner.updates - rate_u) / (now - rate_t)
                rate_t, rate_u = now, self.learner.updates
                bar.set_postfix(
                    ep=self.episodes,
                    steps=self.env_steps,
                    upd_s=f"{ups:.0f}",
                    ret=f"{np.mean(self.recent_return[-200:]) if self.recent_return else math.nan:.1f}",
                    cap=f"{np.mean(self.recent_capture[-200:]) if self.recent_capture else 0:.0%}",
                    refresh=False,
                )
                bar.update(min(round(self.wall_time), round(budget)) - bar.n)
        if self.loss_n:
            self.loss_log.rows(
                [[self.learner.updates, round(self.wall_time, 2), round(self.loss_sum / self.loss_n, 5)]]
            )
            self.loss_sum, self.loss_n = 0.0, 0
        bar.update(round(budget) - bar.n)
        bar.close()
        for log in (self.episode_log, self.loss_log, self.eval_log):
            log.close()
        return last_row


def main(args) -> int:
    preset = get_preset(args.preset)
    if args.eval_episodes:
        preset = preset.with_changes(eval_episodes=args.eval_episodes)
    if args.collision_penalty is not None:
        if not math.isfinite(args.collision_penalty) or args.collision_penalty < 0:
            print(
                f"capturelab train: error: --collision-penalty must be finite and >= 0, got {args.collision_penalty}",
                file=sys.stderr,
            )
            return 2
        preset = preset.with_changes(collision_penalty=args.collision_penalty)
    try:
        trainer = Trainer(preset, args.out, seed=args.seed, resume=args.resume, threads=args.threads)
    except ValueError as exc:
        print(f"capturelab train: error: {exc}", file=sys.stderr)
        return 2
    if args.resume and args.preset != trainer.preset.name:
        print(f"resuming with the run's own preset {trainer.preset.name!r}", file=sys.stderr)
    trainer.run(args.minutes)
    print(
        json.dumps(
            {
                "out": str(trainer.out),
                "episodes": trainer.episodes,
                "env_steps": trainer.env_steps,
                "updates": trainer.learner.updates,
                "wall_time_s": round(trainer.wall_time, 1),
                "best": trainer.best,
            }
        )
    )
    return 0
