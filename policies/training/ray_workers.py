"""K rollout workers as Ray actors (``capturelab train --actors K``), with the interface of
:class:`policies.training.workers.LocalWorkers`.

* Each worker is a :class:`~policies.training.workers.RolloutWorker` in its own Ray actor (1 CPU,
  spread over the cluster's nodes) and returns :class:`~policies.training.workers.Block` s of about
  :data:`BLOCK_ENV_STEPS` env steps, so that the per-call overhead stays small.
* :meth:`RayWorkers.publish` puts the learner's actor weights into the object store once per
  version (``ray.put``); every later ``collect`` call names the newest version and the worker
  loads it if it is newer than its own.
* The trainer decides when a worker starts its next block (back-pressure) and waits for
  blocks with ``ray.wait`` (:meth:`RayWorkers.wait`). Each worker may hold :data:`IN_FLIGHT`
  calls, so that it starts its next block at once instead of waiting for the learner's reply.
* Fault tolerance: Ray restarts a dead worker (its process killed, its node lost); the call in
  flight fails and its block is dropped, never half-counted. The worker's next call starts it
  anew with a new start number (fresh environments and seeds). After :data:`MAX_RESTARTS`
  restarts of one worker the run stops with an error.
"""

from __future__ import annotations

import math
import os
import time

import torch

from policies.d4pg.networks import Actor
from policies.d4pg.presets import Preset
from policies.training.workers import Block, RolloutWorker, WorkerFailure, env_shares

BLOCK_ENV_STEPS = 2048
"""Env steps per block and worker (rounded up to whole batched steps)."""
START_TIMEOUT_S = 300.0
"""How long the workers may take to be placed and started [s] (a cluster short of CPUs never places them)."""
IN_FLIGHT = 2
"""Calls queued per worker (the next block is already asked for while one is collected)."""
RETRY_S = 1.0
"""Pause before a lost worker is sent its next block (Ray answers "unavailable" while it restarts) [s]."""
MAX_RESTARTS = 20
"""Restarts of one worker after which the run gives up."""


class _RayRolloutWorker(RolloutWorker):
    """A :class:`RolloutWorker` inside a Ray actor: one torch thread, placement with the node id."""

    def __init__(self, *args, **kwargs):
        torch.set_num_threads(1)
        super().__init__(*args, **kwargs)
        self.life = os.getpid()

    def placement(self) -> dict:
        import ray

        return {
            **super().placement(),
            "node": ray.get_runtime_context().get_node_id(),
            "ip": ray.util.get_node_ip_address(),
        }


class RayWorkers:
    """``count`` Ray actor workers sharing the preset's envs; ``ledger[i]['start']`` is worker
    i's current start number (bumped here when it dies)."""

    def __init__(self, preset: Preset, seed: int, count: int, ledger: list[dict]):
        import ray

        self.ray = ray
        self.count = count
        self.ledger = ledger
        self.num_envs = [len(s) for s in env_shares(preset, count)]
        self.block_steps = math.ceil(BLOCK_ENV_STEPS / min(self.num_envs))
        remote = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=0)(_RayRolloutWorker)
        self.handles = [
            remote.options(scheduling_strategy="SPREAD").remote(preset, i, count, seed) for i in range(count)
        ]
        self.pending: dict = {}
        try:
            ray.get([h.placement.remote() for h in self.handles], timeout=START_TIMEOUT_S)
        except ray.exceptions.GetTimeoutError:
            self.close()
            raise WorkerFailure(
                f"{count} rollout workers (1 CPU each) were not all started within {START_TIMEOUT_S:.0f} s; "
                f"the Ray cluster offers {ray.cluster_resources().get('CPU', 0):g} CPUs"
            ) from None
        self.weights = None
        self.version = 0
        self.in_flight = [0] * count
        self.lost: dict[int, float] = {}
        """Workers whose last call failed, with the time from which to try them again."""

    def publish(self, actor: Actor) -> None:
        """Put the actor's current weights into the object store as the newest version."""
        self.weights = self.ray.put({k: v.detach().numpy().copy() for k, v in actor.state_dict().items()})
        self.version += 1

    def free(self) -> list[int]:
        """Worker indices, one per free call slot (see :data:`IN_FLIGHT`)."""
        return [i for i in range(self.count) for _ in range(IN_FLIGHT - self.in_flight[i])]

    def submit(self, index: int, env_steps: int) -> None:
        """Ask worker ``index`` for its next block (a lost worker is asked again after :data:`RETRY_S`)."""
        if time.monotonic() < self.lost.get(index, 0.0):
            return
        self.in_flight[index] += 1
        ref = self.handles[index].collect.remote(
            self.block_steps, env_steps, self.ledger[index]["start"], self.weights, self.version
        )
        self.pending[ref] = index

    def wait(self, timeout: float) -> tuple[list[Block], list[str]]:
        """Blocks finished within ``timeout`` seconds (all that are ready once one is), and a
        notice for each worker that died meanwhile (restarted by Ray, its block dropped)."""
        if not self.pending:
            time.sleep(min(timeout, RETRY_S / 10))
            return [], []
        ray = self.ray
        ready, _ = ray.wait(list(self.pending), num_returns=1, timeout=timeout)
        if ready:
            ready, _ = ray.wait(list(self.pending), num_returns=len(self.pending), timeout=0)
        blocks, notices = [], []
        for ref in ready:
            index = self.pending.pop(ref)
            self.in_flight[index] -= 1
            try:
                block = ray.get(ref)
            except ray.exceptions.RayActorError as exc:
                if index not in self.lost:  # later failures while it restarts are the same loss
                    notices.append(
                        self.restarted(index, f"died ({type(exc).__name__}; its block in flight is dropped)")
                    )
                self.lost[index] = time.monotonic() + RETRY_S
                continue
            self.lost.pop(index, None)
            if block.placement is not None:
                # A worker that died with no call in flight comes back unnoticed: its first block
                # then rebuilds envs for a start number it had already used.
                if self.ledger[index].get("began") == block.start:
                    notices.append(self.restarted(index, "died while idle"))
                self.ledger[index]["began"] = block.start
            blocks.append(block)
        return blocks, notices

    def restarted(self, index: int, why: str) -> str:
        """Count a restart of worker ``index``; its next block starts afresh. Returns the notice."""
        entry = self.ledger[index]
        entry["restarts"] += 1
        entry["start"] += 1
        if entry["restarts"] > MAX_RESTARTS:
            raise WorkerFailure(f"rollout worker {index} died {entry['restarts']} times; giving up")
        return f"worker {index} {why}; Ray restarted it (restart {entry['restarts']})"

    def close(self) -> None:
        for handle in self.handles:
            self.ray.kill(handle, no_restart=True)
        self.pending.clear()
