"""Rollout workers: the acting half of D4PG, one class whether it runs in the trainer's
process or as a Ray actor (:mod:`policies.training.ray_workers`).

A :class:`RolloutWorker` owns one batched :class:`~sim.env.CaptureEnv` holding its share of
the preset's environments, and with them its share of the per-environment exploration-noise
spread (:func:`env_shares`). :meth:`RolloutWorker.collect` steps it with the exploration
policy and returns a :class:`Block`: the N-step transitions that became complete and the
episodes that ended, ready for the learner's replay and logs.

:class:`LocalWorkers` is the in-process pool (``--actors 0``): one worker that acts with the
learner's own actor module and collects one batched step per call, which makes the trainer's
loop the classic "one env step, then ``updates_per_step`` updates" loop.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from policies.d4pg.networks import Actor
from policies.d4pg.nstep import NStepWindow
from policies.d4pg.presets import Preset
from policies.registry import NOISE_SIGMA
from sim import params as P
from sim.env import CaptureEnv

EPISODE_FIELDS = ("step", "return", "outcome", "post_capture_rate", "target_spin", "length", "noise_scale")
"""Per-episode arrays of a :class:`Block`: the block step at which it ended, its unshaped
return, :class:`~sim.task.Outcome` code, post-capture rate [rad/s], target spin [rad/s],
length [steps] and the exploration-noise scale of its environment."""


class WorkerFailure(RuntimeError):
    """Rollout workers that cannot be started, or that keep dying; the message says which."""


def env_shares(preset: Preset, num_workers: int) -> list[np.ndarray]:
    """Noise scales of each worker's environments, (n_i,) each: the preset's geometric spread
    from ``noise_max`` to ``noise_min`` over ``num_envs`` envs, dealt round-robin so that every
    worker gets its share of the whole range (sizes differ by at most one)."""
    if not 1 <= num_workers <= preset.num_envs:
        raise ValueError(f"workers must be between 1 and the preset's {preset.num_envs} envs, got {num_workers}")
    scale = np.geomspace(preset.noise_max, preset.noise_min, preset.num_envs)
    return [scale[i::num_workers] for i in range(num_workers)]


@dataclass
class Block:
    """What one :meth:`RolloutWorker.collect` call produced.

    ``transitions``: replay fields (see :data:`policies.d4pg.replay.FIELDS`), arrays (M, ...);
    ``episodes``: :data:`EPISODE_FIELDS` arrays (E,); ``steps`` batched steps of ``num_envs``
    environments, so ``env_steps = steps * num_envs``; ``pending``: steps still held in the
    N-step windows after the block (their transitions come in a later block, or are lost with
    the worker); ``start``: the worker's start number the block came from; ``placement``: where
    the worker runs (pid, node), given in the first block after each (re)start.
    """

    worker: int
    start: int
    seq: int
    steps: int
    num_envs: int
    transitions: dict
    episodes: dict
    pending: int
    placement: dict | None = None

    @property
    def env_steps(self) -> int:
        return self.steps * self.num_envs

    @property
    def num_transitions(self) -> int:
        return len(self.transitions["ret"])


class RolloutWorker:
    """Worker ``index`` of ``num_workers``: steps its environments with the exploration policy.

    ``actor``: act with this module (the in-process learner's actor, always current); without
    it the worker holds its own :class:`~policies.d4pg.networks.Actor` and loads the weights that
    :meth:`collect` is given. The environments are built on the first :meth:`collect` of each
    start number, seeded from ``(seed, index, start, life)``, so a restarted worker does not
    replay the episodes of its previous life.
    """

    def __init__(self, preset: Preset, index: int, num_workers: int, seed: int, actor: Actor | None = None):
        self.preset = preset
        self.index = int(index)
        self.seed = int(seed)
        self.noise_scale = env_shares(preset, num_workers)[self.index]
        self.num_envs = len(self.noise_scale)
        self.noise_std = self.noise_scale[:, None] * NOISE_SIGMA
        self.actor = actor if actor is not None else Actor(preset.hidden).requires_grad_(False)
        self.version = -1
        self.start = None
        self.seq = 0

    def placement(self) -> dict:
        """Where this worker runs: process id and node (``local`` outside a cluster)."""
        return {"pid": os.getpid(), "node": "local"}

    life = 0
    """Mixed into the seeds; a Ray actor sets its process id, so that a restarted process never
    replays the draws of its previous life, even under the same start number."""

    def _begin(self, start: int) -> None:
        entropy = [self.seed, self.index, start, self.life]
        env_seed, noise_seed = np.random.SeedSequence(entropy).generate_state(2)
        self.env = CaptureEnv(self.num_envs, seed=int(env_seed), auto_reset=True, **self.preset.env_kwargs())
        self.noise_rng = np.random.default_rng(int(noise_seed))
        self.window = NStepWindow(self.num_envs, self.preset.n_step, self.preset.gamma)
        self.obs = self.env.reset()
        self.start, self.seq = start, 0

    def set_weights(self, weights: dict, version: int) -> None:
        """Load actor weights (numpy arrays keyed like the actor's state dict) if newer."""
        if version > self.version:
            self.actor.load_state_dict({k: torch.tensor(v) for k, v in weights.items()})
            self.version = version

    def collect(self, steps: int, env_steps: int, start: int, weights: dict | None = None, version: int = 0) -> Block:
        """Step all environments ``steps`` times and return the :class:`Block`.

        ``env_steps``: the run's env steps so far (sets the phased-in collision penalty);
        ``start``: the start number the caller expects (a different one rebuilds the envs);
        ``weights``/``version``: the newest published actor weights.
        """
        placement = None
        if start != self.start:
            self._begin(start)
            placement = self.placement()
        if weights is not None:
            self.set_weights(weights, version)
        bounds = P.ACTION_BOUNDS
        transitions, episodes = [], []
        obs = self.obs
        for j in range(steps):
            with torch.no_grad():
                action = self.actor(torch.from_numpy(obs)).numpy().astype(np.float64)
            action = np.clip(action + self.noise_rng.normal(size=action.shape) * self.noise_std, -bounds, bounds)
            self.env.collision_penalty = self.preset.collision_penalty_at(env_steps + j * self.num_envs)
            self.env.despin_penalty = self.preset.despin_penalty_at(env_steps + j * self.num_envs)
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            done = terminated | truncated
            reached = info["final_observation"] if done.any() else next_obs
            transitions.append(self.window.push(obs, action / bounds, reward, reached, done))
            if done.any():
                i = np.flatnonzero(done)
                episodes.append(
                    {
                        "step": np.full(len(i), j),
                        "return": info["episode_return"][i],
                        "outcome": info["outcome"][i],
                        "post_capture_rate": info["post_capture_rate"][i],
                        "target_spin": info["target_spin"][i],
                        "length": info["episode_length"][i],
                        "noise_scale": self.noise_scale[i],
                    }
                )
            obs = next_obs
        self.obs = obs
        self.seq += 1
        return Block(
            worker=self.index,
            start=self.start,
            seq=self.seq,
            steps=steps,
            num_envs=self.num_envs,
            transitions=_concat(transitions),
            episodes=_concat(episodes) if episodes else {k: np.zeros(0) for k in EPISODE_FIELDS},
            pending=int(self.window.length.sum()),
            placement=placement,
        )


def _concat(parts: list[dict]) -> dict:
    if len(parts) == 1:
        return parts[0]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


class LocalWorkers:
    """The in-process pool: one :class:`RolloutWorker` with all of the preset's envs, acting
    with the learner's actor, one batched step per block. Same interface as
    :class:`policies.training.ray_workers.RayWorkers`."""

    count = 0
    block_steps = 1

    def __init__(self, preset: Preset, seed: int, actor: Actor, ledger: list[dict]):
        self.worker = RolloutWorker(preset, 0, 1, seed, actor=actor)
        self.num_envs = [self.worker.num_envs]
        self.ledger = ledger
        self._ready: list[Block] = []

    def publish(self, actor: Actor) -> None:
        """Nothing to send: the worker acts with the learner's actor itself."""

    def free(self) -> list[int]:
        """The worker, while its block has not been taken by :meth:`wait`."""
        return [] if self._ready else [0]

    def submit(self, index: int, env_steps: int) -> None:
        self._ready.append(self.worker.collect(self.block_steps, env_steps, self.ledger[index]["start"]))

    def wait(self, timeout: float) -> tuple[list[Block], list[str]]:
        """Blocks collected since the last call, and failure notices (none in process)."""
        ready, self._ready = self._ready, []
        return ready, []

    def close(self) -> None:
        pass
