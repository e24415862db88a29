"""``capturelab train``: D4PG on the batched analytic env, resumable, with CSV metrics.

One trainer, whether the rollout workers run in its own process (``--actors 0``) or as K
Ray actors (``--actors K``, see docs/distributed-training.md). The learner (this process)
owns the replay buffer; workers return blocks of N-step transitions
(:class:`~policies.training.workers.Block`). The preset's update-to-data ratio
(``updates_per_step`` updates per batched step of ``num_envs`` env steps) holds for any K:
collected env steps earn update credit, the learner spends it, and a worker is asked for
its next block only while the credit owed stays below one block per worker (back-pressure).
In process, a block is one batched step, which makes this the classic loop "one env step,
then ``updates_per_step`` updates". Distributed, the workers' actor weights are refreshed
every :data:`SYNC_EVERY` updates.

Run folder layout (``--out runs/NAME``)::

    config.json        preset, seed, threads, actors
    checkpoint.pt      learner (actor, critic, targets, optimisers), counters, RNG states, worker ledger
    replay.npz         the replay buffer at the last checkpoint (for --resume)
    episodes.csv       one row per training episode (unshaped return)
    critic_loss.csv    mean critic loss per 100 updates
    eval.csv           greedy evaluations on a fixed seeded set (never stored in replay)
    actors/            the actor state dict at each evaluation
    best_actor.pt      the actor with the best greedy evaluation so far (best.json says which)
    workers.json       per worker: where it runs, restarts, blocks, env steps, transitions, episodes
    log.txt            evaluations, worker placements and restarts, one line each

``--init-from RUN`` starts a new run from another run's last checkpoint (a second stage of a
curriculum, e.g. ``v3-slow`` after ``v3``): its learner (networks, averaged actor, optimisers,
update count), its env-step count (so the phased penalties go on where they were) and its
replay buffer; the wall time, the evaluations and the best actor start afresh, and
``config.json`` names the run and counts it came from.

``--init-actor WEIGHTS`` starts a new run from a trained actor alone (any weights file
:func:`policies.registry.load_actor` reads, e.g. the shipped ``policies/trained/d4pg.pt``): the
actor, its target and its average take the weights; the critic, the optimisers, the counts and
the replay start fresh, and ``config.json`` names the file and its SHA-256. Give it a preset
with a critic warm-up (``v3-tune``) so the actor waits until the critic has learned its values.

``--minutes`` is the run's total training wall time; ``--resume`` continues a stopped, killed
or finished run up to that total. Ctrl-C or SIGTERM stops ``capturelab train`` cleanly: it
checkpoints where it is and exits (a second Ctrl-C aborts at once, losing what came after
the last checkpoint). On resuming, episodes in flight at the stop or kill are restarted, and
CSV rows written after the last checkpoint are dropped, so nothing is counted twice.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from policies.d4pg.networks import Actor, Learner
from policies.d4pg.presets import Preset, get_preset, parse_settings
from policies.d4pg.replay import ReplayBuffer
from policies.evaluation.rollout import run_greedy_episodes
from policies.registry import ActorPolicy, load_actor
from policies.training.workers import Block, LocalWorkers, WorkerFailure
from sim.task import Outcome

EVAL_SEED = 20_211_125
"""Seed of the fixed greedy evaluation set used during training (disjoint from evaluate's default)."""
LOSS_EVERY = 100
"""Updates per critic-loss row."""
SYNC_EVERY = 200
"""Learner updates between two publications of the actor weights to Ray workers."""
WAIT_S = 0.5
"""Longest wait for a worker's block while the learner has no update credit [s]."""
RATE_EVERY_S = 5.0
"""Period of the progress bar's rates [s]."""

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
    "length",
    "worker",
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
LOSS_COLUMNS = ("updates", "wall_time", "critic_loss")
LEDGER_COUNTS = ("blocks", "env_steps", "transitions", "episodes")
"""Per-worker totals of the blocks the learner took in (:data:`workers.json`)."""


def _atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


class CsvLog:
    """Append-only CSV with a fixed header, flushed at every checkpoint.

    An existing file must have the same header, or a prefix of it (older runs; the missing
    trailing columns are left empty in their rows); of its rows only those for which
    ``keep(row: dict[str, str])`` holds are kept (a resumed run drops what came after its
    checkpoint, a fresh run drops everything)."""

    def __init__(self, path: Path, columns: tuple[str, ...], keep):
        rows = []
        if path.exists():
            with open(path, newline="") as f:
                rows = list(csv.reader(f))
            header = tuple(rows[0]) if rows else columns
            # A run written before trailing columns were added resumes: its rows get them empty.
            if header != columns[: len(header)]:
                raise ValueError(f"{path} has columns {rows[0]}, expected {list(columns)}")
            pad = [""] * (len(columns) - len(header))
            rows = [r + pad for r in rows[1:] if keep(dict(zip(columns, r, strict=False)))]
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows([columns, *rows])
        os.replace(tmp, path)
        self.file = open(path, "a", newline="")  # noqa: SIM115 - kept open for the whole run
        self.writer = csv.writer(self.file)

    def rows(self, rows) -> None:
        self.writer.writerows(rows)

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def _new_ledger_entry(index: int) -> dict:
    return {"worker": index, "start": 0, "restarts": 0, **dict.fromkeys(LEDGER_COUNTS, 0), "pid": None, "node": None}


class Trainer:
    """One training run in ``out`` (created, or resumed with ``resume=True``).

    ``actors``: 0 for the in-process worker, K >= 1 for K Ray actor workers (Ray must already
    be started or joined, see :mod:`policies.training.raycluster`). ``progress``: show the tqdm bar.
    """

    def __init__(
        self,
        preset: Preset,
        out: str | Path,
        seed: int = 0,
        resume: bool = False,
        threads: int = 2,
        actors: int = 0,
        progress: bool = True,
        init_from: str | Path | None = None,
        init_actor: str | Path | None = None,
    ):
        self.out = Path(out)
        self.checkpoint_path = self.out / "checkpoint.pt"
        self.replay_path = self.out / "replay.npz"
        if resume and not self.checkpoint_path.is_file():
            raise ValueError(f"cannot resume: {self.checkpoint_path} does not exist")
        if not resume and self.checkpoint_path.exists():
            raise ValueError(f"{self.out} already holds a run; pass --resume to continue it or choose another --out")
        if resume and (init_from is not None or init_actor is not None):
            which = "--init-from" if init_from is not None else "--init-actor"
            raise ValueError(f"{which} starts a new run; a resumed run goes on from its own checkpoint")
        if init_from is not None and init_actor is not None:
            raise ValueError("--init-from and --init-actor are two ways to start a run; give one")
        origin, start_state, actor_origin, start_actor = None, None, None, None
        if resume:
            config = json.loads((self.out / "config.json").read_text())
            preset = Preset.from_dict(config["preset"])
            seed = config["seed"]
            origin, actor_origin = config.get("init_from"), config.get("init_actor")
        elif init_from is not None:
            origin, start_state = _check_origin(Path(init_from), preset)
        elif init_actor is not None:
            actor_origin, start_actor = _check_actor_origin(Path(init_actor), preset)
        if not 0 <= actors <= preset.num_envs:
            raise ValueError(f"--actors must be between 0 and the preset's {preset.num_envs} envs, got {actors}")
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "actors").mkdir(exist_ok=True)
        torch.set_num_threads(threads)
        self.preset, self.seed, self.actors, self.progress = preset, seed, actors, progress
        (self.out / "config.json").write_text(
            json.dumps(
                {
                    "preset": preset.as_dict(),
                    "seed": seed,
                    "threads": threads,
                    "actors": actors,
                    **({"init_from": origin} if origin else {}),
                    **({"init_actor": actor_origin} if actor_origin else {}),
                },
                indent=2,
            )
        )

        torch.manual_seed(seed)
        self.sample_gen = torch.Generator().manual_seed(seed + 2)
        self.replay = ReplayBuffer(preset.replay_capacity)
        self.learner = Learner(preset)
        self.episodes = 0
        self.env_steps = 0
        self.wall_time = 0.0
        self.best = {"capture_rate": -1.0, "mean_return": -math.inf}
        self.ledger = [_new_ledger_entry(i) for i in range(max(actors, 1))]
        if resume:
            self._load()
        elif start_state is not None:
            self._start_from(start_state, Path(init_from))
        elif start_actor is not None:
            self.learner.start_actor_from(start_actor.state_dict())
        episodes, updates, wall = self.episodes, self.learner.updates, self.wall_time
        self.episode_log = CsvLog(self.out / "episodes.csv", EPISODE_COLUMNS, lambda r: int(r["episode"]) <= episodes)
        self.loss_log = CsvLog(self.out / "critic_loss.csv", LOSS_COLUMNS, lambda r: int(r["updates"]) <= updates)
        # eval rows hold the wall time rounded to 0.1 s
        self.eval_log = CsvLog(self.out / "eval.csv", EVAL_COLUMNS, lambda r: float(r["wall_time"]) <= wall + 0.05)
        self.recent_return: list[float] = []
        self.recent_capture: list[bool] = []
        self.loss_sum, self.loss_n = 0.0, 0
        self.stop_requested = False
        """Set (e.g. by a signal handler) to end :meth:`run` early with a checkpoint."""

    # ---------------------------------------------------------------------------------
    def _load(self) -> None:
        state = torch.load(self.checkpoint_path, map_location="cpu", weights_only=True)
        self.learner.load_state_dict(state["learner"])
        self.episodes, self.env_steps, self.wall_time = state["episodes"], state["env_steps"], state["wall_time"]
        self.best = json.loads(state["best"])
        torch.set_rng_state(state["torch_rng"])
        self.sample_gen.set_state(state["sample_rng"])
        saved = json.loads(state.get("ledger", "[]"))
        self.ledger = saved + [_new_ledger_entry(i) for i in range(len(saved), len(self.ledger))]
        for entry in self.ledger:  # every worker starts anew: fresh environments and seeds
            entry["start"] += 1
        if self.replay_path.is_file():
            self.replay.load(self.replay_path)

    def _start_from(self, state: dict, run: Path) -> None:
        """Take another run's learner and counts (its checkpoint ``state``) and its replay buffer (see ``--init-from``)."""
        self.learner.load_state_dict(state["learner"])
        self.episodes, self.env_steps = state["episodes"], state["env_steps"]
        if (run / "replay.npz").is_file():
            self.replay.load(run / "replay.npz")

    def checkpoint(self) -> None:
        """Write the replay, then the checkpoint (both atomically), the worker ledger, and flush the logs."""
        self.replay.save(self.replay_path)
        _atomic_torch_save(
            {
                "learner": self.learner.state_dict(),
                "episodes": self.episodes,
                "env_steps": self.env_steps,
                "wall_time": self.wall_time,
                "best": json.dumps(self.best),
                "torch_rng": torch.get_rng_state(),
                "sample_rng": self.sample_gen.get_state(),
                "ledger": json.dumps(self.ledger),
            },
            self.checkpoint_path,
        )
        self.write_ledger()
        for log in (self.episode_log, self.loss_log, self.eval_log):
            log.flush()

    def write_ledger(self) -> None:
        """``workers.json``: the ledger of every worker (atomically)."""
        tmp = self.out / "workers.json.tmp"
        tmp.write_text(json.dumps({"actors": self.actors, "workers": self.ledger}, indent=2))
        os.replace(tmp, self.out / "workers.json")

    def log(self, message: str) -> None:
        """One line to stderr (above the progress bar) and to ``log.txt``."""
        line = f"[{self.wall_time / 60:6.1f} min] {message}"
        tqdm.write(line, file=sys.stderr)
        with open(self.out / "log.txt", "a") as f:
            f.write(line + "\n")

    def evaluate(self) -> dict:
        """Greedy episodes on the fixed set; saves the actor, and best_actor.pt if it is the best."""
        actor = self.learner.greedy_actor
        res = run_greedy_episodes(
            ActorPolicy(actor, "eval"),
            self.preset.eval_episodes,
            seed=EVAL_SEED,
            variant=self.preset.variant,
            tracking_gain=self.preset.tracking_gain,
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
    def _make_pool(self):
        if self.actors == 0:
            return LocalWorkers(self.preset, self.seed, self.learner.actor, self.ledger)
        from policies.training.ray_workers import RayWorkers

        return RayWorkers(self.preset, self.seed, self.actors, self.ledger)

    def absorb(self, block: Block) -> None:
        """Take one block in: transitions into replay, ended episodes into the log, counts into the ledger."""
        self.replay.add(block.transitions)
        ep = block.episodes
        rows = []
        for k in range(len(ep["return"])):
            self.episodes += 1
            captured = ep["outcome"][k] == Outcome.CAPTURED
            ret = float(ep["return"][k])
            rows.append(
                [
                    self.episodes,
                    self.env_steps + (int(ep["step"][k]) + 1) * block.num_envs,
                    self.learner.updates,
                    round(self.wall_time, 2),
                    round(ret, 3),
                    int(captured),
                    round(math.degrees(ep["post_capture_rate"][k]), 4) if captured else "",
                    round(math.degrees(ep["target_spin"][k]), 4),
                    Outcome(int(ep["outcome"][k])).label,
                    round(float(ep["noise_scale"][k]), 4),
                    int(ep["length"][k]),
                    block.worker,
                ]
            )
            self.recent_return.append(ret)
            self.recent_capture.append(bool(captured))
        self.episode_log.rows(rows)
        del self.recent_return[:-500], self.recent_capture[:-500]
        self.env_steps += block.env_steps
        entry = self.ledger[block.worker]
        for key, value in zip(
            LEDGER_COUNTS, (1, block.env_steps, block.num_transitions, len(ep["return"])), strict=True
        ):
            entry[key] += value
        if block.placement is not None:
            entry.update(block.placement)
            self.write_ledger()
            if self.actors:
                self.log(f"worker {block.worker} runs on node {entry['node']} (pid {entry['pid']})")

    def _update(self) -> None:
        self.loss_sum += self.learner.update(self.replay.sample(self.preset.batch_size, self.sample_gen))
        self.loss_n += 1
        if self.loss_n == LOSS_EVERY:
            self._flush_loss()

    def _flush_loss(self) -> None:
        if self.loss_n:
            self.loss_log.rows(
                [[self.learner.updates, round(self.wall_time, 2), round(self.loss_sum / self.loss_n, 5)]]
            )
            self.loss_sum, self.loss_n = 0.0, 0

    def _progress_bar(self, budget: float) -> tqdm:
        """The progress bar of a run over its wall-time ``budget`` [s] (on stderr; off without progress)."""
        return tqdm(
            total=round(budget),
            initial=min(round(self.wall_time), round(budget)),
            unit="s",
            file=sys.stderr,
            mininterval=5.0,
            dynamic_ncols=True,
            desc=f"train {self.preset.name}",
            disable=not self.progress,
        )

    def _evaluate_and_log(self) -> dict:
        """A greedy evaluation (:meth:`evaluate`), logged in one line; returns its row."""
        row = self.evaluate()
        self.log(
            f"[eval] updates {self.learner.updates}  env steps {self.env_steps}  "
            f"greedy capture {row['capture_rate']:.1%}  return {row['mean_return']:.1f}  "
            f"collided {row['collided']:.1%}  best {self.best['capture_rate']:.1%}"
        )
        return row

    def _show_rates(self, bar: tqdm, budget: float, workers: int, restarts: int, since: tuple) -> None:
        """Update the bar with the rates since ``since = (seconds ago, updates then, env steps then)``
        and the recent training episodes' return and capture."""
        elapsed, updates, env_steps = since
        bar.set_postfix(
            workers=workers,
            env_s=f"{(self.env_steps - env_steps) / elapsed:.0f}",
            upd_s=f"{(self.learner.updates - updates) / elapsed:.0f}",
            ret=f"{np.mean(self.recent_return[-200:]) if self.recent_return else math.nan:.1f}",
            cap=f"{np.mean(self.recent_capture[-200:]) if self.recent_capture else 0:.0%}",
            **({"restarts": restarts} if restarts else {}),
            refresh=False,
        )
        bar.update(min(round(self.wall_time), round(budget)) - bar.n)

    def run(self, minutes: float) -> dict:
        """Train until the run's total wall time reaches ``minutes``; returns the last evaluation."""
        budget = minutes * 60.0
        p = self.preset
        utd = p.updates_per_step / p.num_envs
        pool = self._make_pool()
        pool.publish(self.learner.actor)
        published_at = self.learner.updates
        block_credit = pool.block_steps * min(pool.num_envs) * utd
        credit_cap = max(pool.count, 1) * block_credit
        credit = 0.0
        last_ckpt = last_eval = self.wall_time
        last_eval = -math.inf if self.learner.updates == 0 and self.wall_time == 0 else last_eval
        start = time.perf_counter() - self.wall_time
        rate_t, rate_u, rate_s = time.perf_counter(), self.learner.updates, self.env_steps
        restarts = sum(e["restarts"] for e in self.ledger)
        bar = self._progress_bar(budget)
        self.log(
            f"{'resuming' if self.env_steps else 'starting'} {p.name} seed {self.seed}: "
            + (f"{pool.count} Ray workers with {pool.num_envs} envs" if pool.count else "in-process worker")
        )
        last_row = {}
        try:
            while self.wall_time < budget and not self.stop_requested:
                for i in pool.free():
                    if credit <= credit_cap:
                        pool.submit(i, self.env_steps)
                blocks, notices = pool.wait(timeout=0.0 if credit >= 1 else WAIT_S)
                for notice in notices:
                    restarts += 1
                    self.log(notice)
                    self.write_ledger()
                for block in blocks:
                    self.absorb(block)
                    if len(self.replay) >= max(p.warmup, p.batch_size):
                        credit += block.env_steps * utd
                # In process: all the step's updates; with Ray workers: one, then poll again.
                for _ in range(int(credit) if pool.count == 0 else min(int(credit), 1)):
                    self._update()
                    credit -= 1
                if pool.count and self.learner.updates - published_at >= SYNC_EVERY:
                    pool.publish(self.learner.actor)
                    published_at = self.learner.updates

                self.wall_time = time.perf_counter() - start
                if self.wall_time - last_eval >= p.eval_every_s or self.wall_time >= budget:
                    last_row = self._evaluate_and_log()
                    last_eval = self.wall_time
                if self.wall_time - last_ckpt >= p.checkpoint_every_s or self.wall_time >= budget:
                    self._flush_loss()
                    self.checkpoint()
                    last_ckpt = self.wall_time
                now = time.perf_counter()
                if now - rate_t >= RATE_EVERY_S:
                    self._show_rates(bar, budget, pool.count, restarts, (now - rate_t, rate_u, rate_s))
                    rate_t, rate_u, rate_s = now, self.learner.updates, self.env_steps
            if self.stop_requested and self.wall_time < budget:
                self._flush_loss()
                self.checkpoint()
                self.log(f"stopped and checkpointed; --resume continues it up to {minutes:g} min")
        finally:
            pool.close()
        if not self.stop_requested:
            bar.update(round(budget) - bar.n)
        bar.close()
        for log in (self.episode_log, self.loss_log, self.eval_log):
            log.close()
        return last_row


ARCHITECTURE_FIELDS = ("hidden", "num_atoms", "v_min", "v_max", "critic_norm", "target_networks")
"""Preset fields that a run started with ``--init-from`` must share with the run it starts from."""


def _check_origin(run: Path, preset: Preset) -> tuple[dict, dict]:
    """What ``config.json`` records of the run that ``--init-from`` starts from, and its checkpoint;
    ValueError when it has no checkpoint or its networks differ from ``preset``'s."""
    if not (run / "checkpoint.pt").is_file() or not (run / "config.json").is_file():
        raise ValueError(f"--init-from {run}: no run there (checkpoint.pt and config.json expected)")
    theirs = Preset.from_dict(json.loads((run / "config.json").read_text())["preset"])
    for field in ARCHITECTURE_FIELDS:
        if getattr(theirs, field) != getattr(preset, field):
            raise ValueError(
                f"--init-from {run}: its {field} is {getattr(theirs, field)!r}, "
                f"preset {preset.name!r} has {getattr(preset, field)!r}"
            )
    if (theirs.actor_average_tau > 0) != (preset.actor_average_tau > 0):
        raise ValueError(f"--init-from {run}: one of the two keeps an averaged actor and the other does not")
    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    record = {
        "run": str(run),
        "preset": theirs.name,
        "updates": int(state["learner"]["updates"]),
        "env_steps": int(state["env_steps"]),
    }
    return record, state


def _check_actor_origin(weights: Path, preset: Preset) -> tuple[dict, Actor]:
    """What ``config.json`` records of the weights ``--init-actor`` starts from (path and SHA-256),
    and the actor; ValueError when the file is no actor or its widths differ from ``preset``'s."""
    actor = load_actor(weights)
    hidden = (actor.net[0].out_features, actor.net[2].out_features)
    if hidden != tuple(preset.hidden):
        raise ValueError(
            f"--init-actor {weights}: its hidden widths are {hidden}, preset {preset.name!r} has {preset.hidden}"
        )
    record = {"weights": str(weights), "sha256": hashlib.sha256(weights.read_bytes()).hexdigest()}
    return record, actor


@contextlib.contextmanager
def _stop_on_signals(trainer: Trainer):
    """While inside: the first SIGINT or SIGTERM asks ``trainer`` to stop with a checkpoint, a
    second SIGINT aborts (KeyboardInterrupt). The previous handlers are restored on leaving.
    Outside the main thread (where Python cannot take signals) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        if trainer.stop_requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        trainer.stop_requested = True

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _error(message: str) -> int:
    print(f"capturelab train: error: {message}", file=sys.stderr)
    return 2


def main(args) -> int:
    preset = get_preset(args.preset)
    if args.set:
        if args.resume:
            return _error(f"--set {args.set[0]}: a resumed run keeps its own preset")
        try:
            grid = parse_settings(args.set, preset)
        except ValueError as exc:
            return _error(str(exc))
        several = [key for key, values in grid.items() if len(values) != 1]
        if several:
            return _error(f"--set {several[0]}: one value per field for a run (capturelab sweep takes several)")
        preset = preset.with_changes(**{key: values[0] for key, values in grid.items()})
    if args.eval_episodes:
        preset = preset.with_changes(eval_episodes=args.eval_episodes)
    if args.collision_penalty is not None:
        if not math.isfinite(args.collision_penalty) or args.collision_penalty < 0:
            return _error(f"--collision-penalty must be finite and >= 0, got {args.collision_penalty}")
        preset = preset.with_changes(collision_penalty=args.collision_penalty)
    gain = getattr(args, "tracking_gain", None)
    if gain is not None:
        preset = preset.with_changes(tracking_gain=gain)
    if args.actors > preset.num_envs:
        return _error(f"--actors {args.actors} exceeds the {preset.num_envs} envs of preset {preset.name!r}")
    if args.ray is not None and args.actors == 0:
        return _error(f"--ray {args.ray} joins a cluster for rollout workers; give --actors K >= 1 as well")
    ray, started = None, False
    if args.actors:
        from policies.training.raycluster import RayUnavailable, cluster_cpus, connect

        try:
            ray, started = connect(args.ray, num_cpus=max(os.cpu_count() or 1, args.actors))
        except RayUnavailable as exc:
            return _error(str(exc))
        if cluster_cpus(ray) < args.actors:
            if started:
                ray.shutdown()
            return _error(f"--actors {args.actors} needs {args.actors} CPUs; the Ray cluster has {cluster_cpus(ray):g}")
    out = Path(args.out)
    if args.resume and gain is not None and (out / "config.json").exists():
        kept = json.loads((out / "config.json").read_text())["preset"].get("tracking_gain", 0.0)
        if gain != kept:
            if started:
                ray.shutdown()
            return _error(
                f"--tracking-gain {gain:g} differs from the resumed run's tracking_gain {kept:g}; "
                "a resumed run keeps its own controller"
            )
    created = not out.exists()
    try:
        try:
            trainer = Trainer(
                preset,
                out,
                seed=args.seed,
                resume=args.resume,
                threads=args.threads,
                actors=args.actors,
                init_from=args.init_from,
                init_actor=args.init_actor,
            )
        except ValueError as exc:
            return _error(str(exc))
        if args.resume and args.preset != trainer.preset.name:
            print(f"resuming with the run's own preset {trainer.preset.name!r}", file=sys.stderr)
        try:
            with _stop_on_signals(trainer):
                trainer.run(args.minutes)
        except Exception as exc:
            if created and not trainer.checkpoint_path.exists():
                shutil.rmtree(out, ignore_errors=True)  # nothing resumable was written
            if isinstance(exc, WorkerFailure):
                print(f"capturelab train: error: {exc}", file=sys.stderr)
                return 1
            raise
    finally:
        if started:
            ray.shutdown()
    print(
        json.dumps(
            {
                "out": str(trainer.out),
                "episodes": trainer.episodes,
                "env_steps": trainer.env_steps,
                "updates": trainer.learner.updates,
                "wall_time_s": round(trainer.wall_time, 1),
                "stopped": trainer.stop_requested,
                "actors": trainer.actors,
                "restarts": sum(e["restarts"] for e in trainer.ledger),
                "best": trainer.best,
            }
        )
    )
    return 0
