"""D4PG networks and learner, as the original built them (``docs/training.md``; paper Eqs. 2-3).

* :class:`Actor`: obs (B, 16) -> action (B, 6) in SI units, ``tanh`` scaled to
  :data:`sim.params.ACTION_BOUNDS`.
* :class:`Critic`: the original's split form; obs (B, 16) and *normalised* action
  (B, 6) in [-1, 1] (action / bound) -> logits (B, atoms) over a fixed return support;
  optionally with LayerNorm or batch renormalisation (:class:`BatchRenorm`) on its hidden
  layers (``Preset.critic_norm``).
* :func:`categorical_projection`: the C51 / trfl ``l2_project`` of a shifted distribution.
* :class:`Learner`: one critic step (cross-entropy to the projected N-step target), one
  actor step (ascend the freshly updated critic's mean), soft target updates by tau and,
  when the preset asks for it, a Polyak average of the actor (:attr:`Learner.averaged_actor`).
  Without target networks (``Preset.target_networks`` off, CrossQ's form, Bhatt et al. 2024)
  the critic evaluates (s, a) and (s', pi(s')) in one forward pass and bootstraps on itself.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from policies.d4pg.presets import CRITIC_NORMS, Preset
from sim import params as P

ACTION_BOUNDS = torch.tensor(P.ACTION_BOUNDS, dtype=torch.float32)
"""Action bounds [m/s^2, rad/s^2] as a tensor (6,)."""


def _glorot(layer: nn.Linear) -> nn.Linear:
    nn.init.xavier_uniform_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class Actor(nn.Module):
    """Deterministic policy 16 -> h1 ReLU -> h2 ReLU -> 6 tanh, times the action bounds."""

    def __init__(self, hidden: tuple[int, int] = (400, 300)):
        super().__init__()
        h1, h2 = hidden
        self.net = nn.Sequential(
            _glorot(nn.Linear(len(P.OBSERVATION_NAMES), h1)),
            nn.ReLU(),
            _glorot(nn.Linear(h1, h2)),
            nn.ReLU(),
            _glorot(nn.Linear(h2, len(P.ACTION_BOUNDS))),
            nn.Tanh(),
        )
        self.register_buffer("bounds", ACTION_BOUNDS.clone(), persistent=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions (B, 6) in SI units."""
        return self.net(obs) * self.bounds

    def normalised(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions divided by the bounds, (B, 6) in [-1, 1]."""
        return self.net(obs)


class BatchRenorm(nn.Module):
    """Batch renormalisation (Ioffe 2017) over the batch dimension of (B, n) features, as CrossQ uses it.

    In training mode the features are normalised with the batch's mean and standard deviation,
    corrected towards the running statistics by r = clip(sigma_B / sigma, 1/r_max, r_max) and
    d = clip((mu_B - mu) / sigma, -d_max, d_max) (both without gradient); for its first
    ``warmup`` training batches r = 1 and d = 0 (plain batch normalisation). In eval mode the
    running statistics alone normalise. The running statistics move by ``momentum`` per
    training batch."""

    def __init__(
        self,
        n: int,
        momentum: float = 0.01,
        eps: float = 1e-3,
        r_max: float = 3.0,
        d_max: float = 5.0,
        warmup: int = 10_000,
    ):
        super().__init__()
        self.momentum, self.eps, self.r_max, self.d_max, self.warmup = momentum, eps, r_max, d_max, warmup
        self.weight = nn.Parameter(torch.ones(n))
        self.bias = nn.Parameter(torch.zeros(n))
        self.register_buffer("running_mean", torch.zeros(n))
        self.register_buffer("running_var", torch.ones(n))
        self.register_buffer("batches", torch.zeros((), dtype=torch.long))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        running_std = (self.running_var + self.eps).sqrt()
        if not self.training:
            return (x - self.running_mean) / running_std * self.weight + self.bias
        mean = x.mean(0)
        var = x.var(0, unbiased=False)
        std = (var + self.eps).sqrt()
        with torch.no_grad():
            if int(self.batches) < self.warmup:
                r, d = torch.ones_like(std), torch.zeros_like(mean)
            else:
                r = (std / running_std).clamp(1 / self.r_max, self.r_max)
                d = ((mean - self.running_mean) / running_std).clamp(-self.d_max, self.d_max)
            self.running_mean.lerp_(mean.detach().float(), self.momentum)
            self.running_var.lerp_(var.detach().float(), self.momentum)
            self.batches += 1
        return ((x - mean) / std * r + d) * self.weight + self.bias


def _norm(kind: str, n: int) -> nn.Module:
    if kind == "layer":
        return nn.LayerNorm(n)
    if kind == "batch_renorm":
        return BatchRenorm(n)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"critic_norm {kind!r} is not one of {CRITIC_NORMS}")


class Critic(nn.Module):
    """Distributional critic: state 16 -> h1 ReLU -> h2 (linear); action 6 -> h2 (linear);
    sum, ReLU, -> ``num_atoms`` logits. With ``norm`` = ``"layer"`` or ``"batch_renorm"`` the
    first state layer and the sum are normalised before their ReLU (and, with batch
    renormalisation, the observation and the action too, as CrossQ does); ``"none"`` is the
    original's."""

    def __init__(self, hidden: tuple[int, int] = (400, 300), num_atoms: int = 51, norm: str = "none"):
        super().__init__()
        h1, h2 = hidden
        input_norm = norm if norm == "batch_renorm" else "none"
        self.obs_norm = _norm(input_norm, len(P.OBSERVATION_NAMES))
        self.action_norm = _norm(input_norm, len(P.ACTION_BOUNDS))
        first = [_glorot(nn.Linear(len(P.OBSERVATION_NAMES), h1))] + ([_norm(norm, h1)] if norm != "none" else [])
        self.state = nn.Sequential(*first, nn.ReLU(), _glorot(nn.Linear(h1, h2)))  # "none": the original's keys
        self.action = _glorot(nn.Linear(len(P.ACTION_BOUNDS), h2))
        self.joint_norm = _norm(norm, h2)
        self.head = _glorot(nn.Linear(h2, num_atoms))

    def forward(self, obs: torch.Tensor, action_normalised: torch.Tensor) -> torch.Tensor:
        """Logits (B, atoms)."""
        joint = self.state(self.obs_norm(obs)) + self.action(self.action_norm(action_normalised))
        return self.head(torch.relu(self.joint_norm(joint)))


def categorical_projection(probs: torch.Tensor, atoms: torch.Tensor, support: torch.Tensor) -> torch.Tensor:
    """Project a distribution with probabilities ``probs`` (B, A) on atoms ``atoms`` (B, A)
    onto the evenly spaced ``support`` (A,): each atom, clipped to the support's range,
    gives its mass to its two neighbouring support atoms in proportion
    (1 - |z - z_i| / dz)_+. Returns (B, A) probabilities."""
    v_min, v_max = float(support[0]), float(support[-1])
    n = support.shape[0]
    dz = (v_max - v_min) / (n - 1)
    b = (atoms.clamp(v_min, v_max) - v_min) / dz
    lower = b.floor().clamp(0, n - 1)
    upper = (lower + 1).clamp(max=n - 1)
    w_upper = b - lower
    w_lower = 1.0 - w_upper
    out = torch.zeros_like(probs)
    out.scatter_add_(1, lower.long(), probs * w_lower)
    out.scatter_add_(1, upper.long(), probs * w_upper)
    return out


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """theta' <- tau * theta + (1 - tau) * theta' for every parameter."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


class Learner:
    """Actor, critic, their targets and optimisers for one preset.

    :meth:`update` takes a batch dict of tensors: ``obs`` (B, 16), ``action`` (B, 6)
    normalised to [-1, 1], ``ret`` (B,) N-step discounted reward, ``next_obs`` (B, 16),
    ``done`` (B,) 1.0 where the episode ended inside the window, ``discount`` (B,) gamma^k.

    With ``preset.actor_average_tau > 0`` the learner also keeps ``averaged_actor``, updated
    after every actor step as theta_avg <- tau_avg * theta + (1 - tau_avg) * theta_avg
    (a Polyak / exponential moving average over about 1 / tau_avg updates). It is never
    trained and never acts during exploration; :attr:`greedy_actor` is the actor to evaluate,
    checkpoint and ship (the average when kept, the online actor otherwise).

    For its first ``preset.critic_warmup_updates`` updates only the critic (and its target)
    trains. :meth:`start_actor_from` sets the actor, its target and its average to trained weights
    and keeps them as ``anchor_actor``; with ``preset.anchor_alpha`` = alpha > 0 the actor then
    descends -alpha * Q / mean|Q| + mean ||pi(s) - pi_anchor(s)||^2 over the normalised actions
    (TD3+BC's normalisation, Fujimoto & Gu 2021, with the starting actor in place of the data's
    actions), so it improves on its start where the critic agrees and stays near it elsewhere.
    """

    def __init__(self, preset: Preset):
        self.preset = preset
        self.actor = Actor(preset.hidden)
        self.critic = Critic(preset.hidden, preset.num_atoms, preset.critic_norm)
        targets = preset.target_networks
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False) if targets else None
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False) if targets else None
        self.averaged_actor = copy.deepcopy(self.actor).requires_grad_(False) if preset.actor_average_tau > 0 else None
        self.anchor_actor: Actor | None = None
        """The weights the actor started from (:meth:`start_actor_from`), pulled towards with ``anchor_alpha``."""
        self.support = torch.linspace(preset.v_min, preset.v_max, preset.num_atoms)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=preset.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=preset.critic_lr, fused=True)
        self.updates = 0

    def _autocast(self):
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.preset.bf16)

    def _project(self, batch: dict, next_logits: torch.Tensor) -> torch.Tensor:
        probs = torch.softmax(next_logits.detach().float(), dim=-1)
        bootstrap = (1.0 - batch["done"]) * batch["discount"]
        atoms = batch["ret"][:, None] + bootstrap[:, None] * self.support[None, :]
        return categorical_projection(probs, atoms, self.support)

    def critic_target(self, batch: dict) -> torch.Tensor:
        """Projected N-step target distribution (B, atoms) from the target networks, no gradient."""
        with torch.no_grad():
            with self._autocast():
                logits = self.target_critic(batch["next_obs"], self.target_actor.normalised(batch["next_obs"]))
            return self._project(batch, logits)

    def critic_loss(self, batch: dict, target: torch.Tensor) -> torch.Tensor:
        with self._autocast():
            logits = self.critic(batch["obs"], batch["action"])
        return self._cross_entropy(target, logits)

    @staticmethod
    def _cross_entropy(target: torch.Tensor, logits: torch.Tensor) -> torch.Tensor:
        return -(target * torch.log_softmax(logits.float(), dim=-1)).sum(-1).mean()

    def _joint_critic_loss(self, batch: dict) -> torch.Tensor:
        """CrossQ's step: (s, a) and (s', pi(s')) through the critic in one batch of 2B, so that
        batch renormalisation sees both; the second half, detached, is the bootstrap."""
        with torch.no_grad():
            next_action = self.actor.normalised(batch["next_obs"])
        with self._autocast():
            logits = self.critic(
                torch.cat([batch["obs"], batch["next_obs"]]), torch.cat([batch["action"], next_action])
            )
        now, later = logits.chunk(2)
        return self._cross_entropy(self._project(batch, later), now)

    def update(self, batch: dict) -> float:
        """One learner iteration; returns the critic loss (cross-entropy, nats)."""
        self.critic.train()
        if self.preset.target_networks:
            loss = self.critic_loss(batch, self.critic_target(batch))
        else:
            loss = self._joint_critic_loss(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()

        if self.target_critic is not None:
            soft_update(self.target_critic, self.critic, self.preset.tau)
        self.updates += 1
        if self.updates <= self.preset.critic_warmup_updates:
            return float(loss.detach())  # the critic's warm-up: the actor and its averages held

        actor_params = list(self.actor.parameters())
        self.critic.eval()  # batch renormalisation: the actor climbs the critic of the running statistics
        with self._autocast():
            action = self.actor.normalised(batch["obs"])
            logits = self.critic(batch["obs"], action)
        value = (torch.softmax(logits.float(), dim=-1) * self.support).sum(-1)
        actor_loss = -value.mean()
        if self.anchor_actor is not None and self.preset.anchor_alpha > 0:
            with torch.no_grad():
                anchor = self.anchor_actor.normalised(batch["obs"])
                scale = self.preset.anchor_alpha / value.abs().mean().clamp(min=1e-6)
            actor_loss = scale * actor_loss + (action.float() - anchor).pow(2).sum(-1).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=actor_params)
        self.actor_opt.step()

        if self.target_actor is not None:
            soft_update(self.target_actor, self.actor, self.preset.tau)
        if self.averaged_actor is not None:
            soft_update(self.averaged_actor, self.actor, self.preset.actor_average_tau)
        return float(loss.detach())

    def start_actor_from(self, weights: dict) -> None:
        """Set the actor, target actor and averaged actor to an actor state dict (e.g. a shipped
        ``.pt``); the critic and the optimisers stay fresh."""
        for actor in (self.actor, self.target_actor, self.averaged_actor):
            if actor is not None:
                actor.load_state_dict(weights)
        self.anchor_actor = copy.deepcopy(self.actor).requires_grad_(False)

    @property
    def greedy_actor(self) -> Actor:
        """The actor to evaluate and ship: the Polyak average when kept, else the online actor."""
        return self.averaged_actor if self.averaged_actor is not None else self.actor

    def state_dict(self) -> dict:
        state = {key: getattr(self, key).state_dict() for key in self._parts()}
        state["updates"] = self.updates
        if self.averaged_actor is not None:
            state["averaged_actor"] = self.averaged_actor.state_dict()
        if self.anchor_actor is not None:
            state["anchor_actor"] = self.anchor_actor.state_dict()
        return state

    def _parts(self) -> list[str]:
        parts = ["actor", "critic", "target_actor", "target_critic", "actor_opt", "critic_opt"]
        return [key for key in parts if getattr(self, key) is not None]

    def load_state_dict(self, state: dict) -> None:
        missing = [key for key in self._parts() if key not in state]
        if missing:  # refused before anything is loaded
            raise ValueError(f"the checkpoint holds no {', '.join(missing)}, but the preset's learner has them")
        for key in self._parts():
            getattr(self, key).load_state_dict(state[key])
        if self.averaged_actor is not None:
            if "averaged_actor" not in state:
                raise ValueError("the checkpoint holds no averaged actor, but the preset keeps one")
            self.averaged_actor.load_state_dict(state["averaged_actor"])
        if "anchor_actor" in state:
            self.anchor_actor = copy.deepcopy(self.actor).requires_grad_(False)
            self.anchor_actor.load_state_dict(state["anchor_actor"])
        self.updates = int(state["updates"])
