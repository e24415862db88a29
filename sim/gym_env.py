"""Gymnasium front ends of :class:`sim.env.CaptureEnv`.

* ``gymnasium.make("capturelab/Capture-v0")``: :class:`CaptureGymEnv`, one environment.
* ``gymnasium.make_vec("capturelab/Capture-v0", num_envs=N, vectorization_mode="vector_entry_point")``:
  :class:`CaptureVectorEnv`, N environments stepped as one numpy batch (same-step autoreset:
  the returned observation of a finished environment is its next episode's first one; the
  last observation is in ``info["final_observation"]``).

Spaces: observation ``Box(-inf, inf, (16,), float32)``, normalised (see
:data:`sim.params.OBSERVATION_NAMES`; values lie near [-1, 1]); action
``Box(-ACTION_BOUNDS, ACTION_BOUNDS, (6,), float32)`` in m/s^2 and rad/s^2.

Rewards: paper Eq. 5 in the chosen variant (max 125). Episodes end on capture, collision or
leaving the table (terminated) or after 300 steps, 60 s (truncated).
Keyword arguments are passed to :class:`~sim.env.CaptureEnv` (``variant``, ``substeps``, ...).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions

OBSERVATION_SPACE = gym.spaces.Box(-np.inf, np.inf, shape=(16,), dtype=np.float32)
ACTION_SPACE = gym.spaces.Box(-P.ACTION_BOUNDS.astype(np.float32), P.ACTION_BOUNDS.astype(np.float32), dtype=np.float32)


def _scalar_info(info: dict) -> dict:
    """Per-environment info of a batch of one, as scalars."""
    return {k: (v[0] if isinstance(v, np.ndarray) and v.ndim >= 1 else v) for k, v in info.items()}


class CaptureGymEnv(gym.Env):
    """One capture episode at a time. ``reset(options={"initial_conditions": InitialConditions
    or dict of fields, or "table4": "ic1"})`` sets an explicit start."""

    metadata = {"render_modes": []}

    def __init__(self, **kwargs):
        self.observation_space = OBSERVATION_SPACE
        self.action_space = ACTION_SPACE
        self.core = CaptureEnv(1, **kwargs)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        ic = options.get("initial_conditions")
        if isinstance(ic, dict):
            ic = InitialConditions.from_fields(**ic)
        if "table4" in options:
            ic = InitialConditions.table4(options["table4"])
        obs = self.core.reset(seed=seed, initial_conditions=ic)
        return obs[0], {}

    def step(self, action):
        action = np.asarray(action, dtype=float)
        if action.shape != (6,):
            raise ValueError(f"action must have shape (6,), got {action.shape}")
        obs, reward, terminated, truncated, info = self.core.step(action[None])
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), _scalar_info(info)


class CaptureVectorEnv(VectorEnv):
    """N capture episodes in one numpy batch (same-step autoreset)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs):
        self.core = CaptureEnv(num_envs, auto_reset=True, **kwargs)
        self.num_envs = self.core.num_envs
        self.single_observation_space = OBSERVATION_SPACE
        self.single_action_space = ACTION_SPACE
        self.observation_space = batch_space(OBSERVATION_SPACE, self.num_envs)
        self.action_space = batch_space(ACTION_SPACE, self.num_envs)

    def reset(self, *, seed=None, options=None):
        options = options or {}
        obs = self.core.reset(seed=seed, initial_conditions=options.get("initial_conditions"))
        return obs, {}

    def step(self, actions):
        return self.core.step(actions)
