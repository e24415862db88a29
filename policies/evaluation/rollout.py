"""Greedy episodes of a policy in the batched analytic env, one episode per environment.

Used by training (periodic evaluation, kept out of replay) and by ``capturelab evaluate``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim import params as P
from sim.controller import base_impulses, thruster_impulse
from sim.env import CaptureEnv
from sim.geometry import cone_bearing
from sim.initial_conditions import InitialConditions
from sim.task import Outcome

PolicyFn = Callable[[np.ndarray], np.ndarray]
"""obs (N, 16) float32 -> actions (N, 6) [m/s^2, rad/s^2]."""


@dataclass
class EpisodeResults:
    """Per-episode results, each (E,): ``ret`` (unshaped Eq. 5 return), ``outcome``
    (:class:`~sim.task.Outcome` codes), ``post_capture_rate`` [rad/s] at the last step
    (meaningful where captured), ``target_spin`` [rad/s], ``length`` [steps];
    ``approach_fuel``: the thruster impulse spent until the episode's end [N s]
    (:func:`sim.controller.thruster_impulse`); where a detumble phase was flown (pymunk twin),
    ``rest_time`` [s] from capture until the combined body is at rest (NaN: not within
    :data:`sim.params.DETUMBLE_DURATION`, or not captured) and ``detumble_fuel`` [N s];
    ``start_bearing``: where the chaser's centre started as seen from the docking port
    (:func:`sim.geometry.cone_bearing`) [rad]; ``closest_approach``: the least distance from the
    end-effector to the docking port after any step of the episode [m]."""

    ret: np.ndarray
    outcome: np.ndarray
    post_capture_rate: np.ndarray
    target_spin: np.ndarray
    length: np.ndarray
    approach_fuel: np.ndarray | None = None
    rest_time: np.ndarray | None = None
    detumble_fuel: np.ndarray | None = None
    start_bearing: np.ndarray | None = None
    closest_approach: np.ndarray | None = None

    @property
    def captured(self) -> np.ndarray:
        return self.outcome == Outcome.CAPTURED

    @property
    def capture_rate(self) -> float:
        return float(self.captured.mean())


def run_greedy_episodes(
    policy: PolicyFn,
    num_episodes: int,
    seed: int | None = None,
    initial_conditions: InitialConditions | None = None,
    **env_kwargs,
) -> EpisodeResults:
    """Run ``num_episodes`` episodes from seeded Table 3 draws (or the given starts) to their end."""
    env = CaptureEnv(num_episodes, seed=seed, auto_reset=True, **env_kwargs)
    obs = env.reset(initial_conditions=initial_conditions)
    finished = np.zeros(num_episodes, dtype=bool)
    res = EpisodeResults(*(np.zeros(num_episodes) for _ in range(5)))
    res.outcome = np.zeros(num_episodes, dtype=np.int8)
    res.approach_fuel = np.zeros(num_episodes)
    res.closest_approach = np.full(num_episodes, np.inf)
    spin = env.target_vel[:, 2].copy()
    res.start_bearing = cone_bearing(env.q[:, :2], env.target_pose)
    for _ in range(P.MAX_EPISODE_STEPS):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        res.approach_fuel += np.where(finished, 0.0, thruster_impulse(*base_impulses(info["effort"])))
        res.closest_approach = np.where(
            finished, res.closest_approach, np.minimum(res.closest_approach, info["docking_distance"])
        )
        new = (terminated | truncated) & ~finished
        res.ret[new] = info["episode_return"][new]
        res.outcome[new] = info["outcome"][new]
        res.post_capture_rate[new] = info["post_capture_rate"][new]
        res.length[new] = info["episode_length"][new]
        finished |= new
        if finished.all():
            break
    res.target_spin = spin
    return res
