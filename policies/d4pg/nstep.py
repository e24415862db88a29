"""N-step returns over the K environments of one batched env, without per-env loops.

Each env keeps a window of its last <= N (obs, action, reward). After every batched
step :meth:`NStepWindow.push` returns the transitions that became complete:

* a running env with a full window gives (s_t, a_t, sum_{i<N} g^i r_{t+i}, s_{t+N}, done=0, g^N);
* a finished env (terminated or truncated; time-limit ends are terminal, as in the
  original) drains its whole window: the entry k steps before the end gets the k
  remaining rewards, the final observation, done=1 and discount g^k. Its window then empties.
"""

from __future__ import annotations

import numpy as np


class NStepWindow:
    """Rolling N-step windows for ``num_envs`` environments (slot N-1 is the newest)."""

    def __init__(self, num_envs: int, n_step: int, gamma: float, obs_dim: int = 16, action_dim: int = 6):
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        self.n = int(n_step)
        self.gamma = float(gamma)
        self.obs = np.zeros((num_envs, self.n, obs_dim), dtype=np.float32)
        self.action = np.zeros((num_envs, self.n, action_dim), dtype=np.float32)
        self.reward = np.zeros((num_envs, self.n))
        self.length = np.zeros(num_envs, dtype=np.int64)
        self.powers = self.gamma ** np.arange(self.n + 1)

    def clear(self) -> None:
        self.length[:] = 0

    def push(
        self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray, done: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Add one step of every env: obs (K,16) the step started from, action (K,6),
        reward (K,), next_obs (K,16) reached (the final observation where done), done (K,)
        bool. Returns the completed transitions as arrays (M, ...)."""
        n = self.n
        self.obs[:, :-1] = self.obs[:, 1:]
        self.action[:, :-1] = self.action[:, 1:]
        self.reward[:, :-1] = self.reward[:, 1:]
        self.obs[:, -1], self.action[:, -1], self.reward[:, -1] = obs, action, reward
        self.length = np.minimum(self.length + 1, n)

        # Discounted reward from each slot to the newest: G[:, j] = sum_{i>=j} g^(i-j) r_i.
        ret = np.zeros_like(self.reward)
        acc = np.zeros(len(reward))
        for j in range(n - 1, -1, -1):
            acc = self.reward[:, j] + self.gamma * acc
            ret[:, j] = acc
        slots = np.arange(n)
        valid = slots[None, :] >= (n - self.length)[:, None]
        emit = valid & (done[:, None] | ((slots[None, :] == 0) & (self.length[:, None] == n)))
        env_i, slot_j = np.nonzero(emit)
        k = n - slot_j
        out = {
            "obs": self.obs[env_i, slot_j],
            "action": self.action[env_i, slot_j],
            "ret": ret[env_i, slot_j],
            "next_obs": next_obs[env_i],
            "done": done[env_i].astype(np.float32),
            "discount": self.powers[k],
        }
        self.length[done] = 0
        return out
