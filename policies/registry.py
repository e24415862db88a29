"""Policies by name: the shipped D4PG actor, the classical guidance, the two baselines, or a weights file.

``load_policy(name_or_path)`` returns a :class:`Policy`: a callable mapping observations
(N, 16) float32 to actions (N, 6) in SI units [m/s^2, rad/s^2], within the action bounds.
A policy with a post-capture (detumble) phase also has ``post_capture(obs (N, 16)) -> base
effort (N, 3)`` [N, N m] (see :meth:`sim.twin.TwinWorld.act_post_capture`); for the others
``post_capture`` is None and guidance stops at capture.

* ``"d4pg"``: the shipped actor, ``policies/trained/d4pg.pt``;
* ``"classical"``: the model-based capture-then-detumble guidance of :mod:`policies.classical`;
* ``"zero"``: no guidance (all-zero desired accelerations);
* ``"random"``: the original's exploration noise around zero, N(0, (2/3)|bound|) clipped;
* the stem of another weights file in ``policies/trained/`` (``"NAME"`` for ``NAME.pt``);
* a path to an actor state dict (``.pt``) or a training checkpoint (its ``actor`` entry).

A shipped policy's card may say how it is meant to fly (:func:`flight`): the controller's tracking
feedback and the twin allocation's plume avoidance that its figures were measured with.
"""

from __future__ import annotations

import copy
import json
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from policies.base import Policy
from policies.classical import ClassicalGuidance
from policies.d4pg.networks import Actor
from sim import params as P
from sim.controller import check_tracking_gain
from sim.realism import Realism

TRAINED_DIR = Path(__file__).resolve().parent / "trained"
SHIPPED_WEIGHTS = TRAINED_DIR / "d4pg.pt"
SHIPPED_NAME = SHIPPED_WEIGHTS.stem
"""The shipped policy's name (``d4pg``), whose files keep the names they first shipped under."""
NOISE_SIGMA = (2.0 / 3.0) * P.ACTION_BOUNDS
"""The original's exploration noise std per action [m/s^2, rad/s^2]."""


class ZeroPolicy(Policy):
    name = "zero"

    def __call__(self, obs):
        return np.zeros((np.shape(obs)[0], len(P.ACTION_BOUNDS)))


class RandomPolicy(Policy):
    """The exploration noise alone (seeded)."""

    name = "random"

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        noise = self.rng.normal(size=(np.shape(obs)[0], len(P.ACTION_BOUNDS))) * NOISE_SIGMA
        return np.clip(noise, -P.ACTION_BOUNDS, P.ACTION_BOUNDS)


class ActorPolicy(Policy):
    """A trained deterministic actor (greedy), run in float64 on a private copy so that
    results do not depend on torch's thread count or on later training of ``actor``."""

    def __init__(self, actor: Actor, name: str):
        self.actor = copy.deepcopy(actor).double().eval()
        self.name = name

    def __call__(self, obs):
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != len(P.OBSERVATION_NAMES):
            raise ValueError(f"observations must have shape (N, {len(P.OBSERVATION_NAMES)}), got {obs.shape}")
        if not np.isfinite(obs).all():
            raise ValueError("observations contain NaN or infinite values")
        with torch.no_grad():
            return self.actor(torch.from_numpy(obs).double()).numpy()


def load_actor(path: str | Path) -> Actor:
    """An :class:`Actor` from a state-dict file, a file with an ``actor`` entry, or a training
    run's ``checkpoint.pt`` (its averaged actor where the run keeps one, else its actor: the
    actor the run's own evaluations fly, :attr:`policies.d4pg.networks.Learner.greedy_actor`).

    Missing, unreadable or mismatched files raise ``ValueError`` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy weights file {path} does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError) as exc:
        raise ValueError(f"policy weights file {path} is not a readable torch state dict: {exc}") from None
    if isinstance(state, dict) and isinstance(state.get("learner"), dict):  # a training run's checkpoint.pt
        state = state["learner"]
        state = state.get("averaged_actor", state.get("actor"))  # the one the run evaluates (greedy_actor)
    elif isinstance(state, dict) and "actor" in state and isinstance(state["actor"], dict):
        state = state["actor"]
    return actor_from_state(state, f"policy weights file {path}")


def actor_from_state(state, where: str) -> Actor:
    """An :class:`Actor` holding the state dict ``state``; a bad one raises ``ValueError`` naming ``where``."""
    if not isinstance(state, dict) or "net.0.weight" not in state:
        raise ValueError(f"{where} does not hold an actor state dict")
    hidden = (state["net.0.weight"].shape[0], state["net.2.weight"].shape[0])
    actor = Actor(hidden)
    try:
        actor.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(f"{where} does not match the actor network: {exc}") from None
    return actor


def available_policies() -> list[str]:
    """Names accepted by :func:`load_policy`: ``d4pg`` (once its weights are shipped), the
    classical guidance, the two baselines, then the stem of every other weights file in ``policies/trained/``."""
    names = ["classical", "zero", "random"]
    if SHIPPED_WEIGHTS.is_file():
        names.insert(0, "d4pg")
    return names + sorted(p.stem for p in TRAINED_DIR.glob("*.pt") if p.stem not in names)


def load_policy(name_or_path: str | Path, seed: int | None = None) -> Policy:
    """Resolve a policy name or weights path (``seed`` seeds the ``random`` baseline)."""
    key = str(name_or_path)
    if key == "classical":
        return ClassicalGuidance()
    if key == "zero":
        return ZeroPolicy()
    if key == "random":
        return RandomPolicy(seed)
    if key == "d4pg":
        return ActorPolicy(load_actor(SHIPPED_WEIGHTS), "d4pg")
    path = TRAINED_DIR / f"{key}.pt" if key in available_policies() else Path(key)
    if path.suffix != ".pt" and not path.exists():
        raise ValueError(f"unknown policy {key!r}; expected one of {available_policies()} or a .pt weights file")
    return ActorPolicy(load_actor(path), path.stem)


def card_path(name: str) -> Path:
    """The model card JSON of shipped policy ``name`` (``model_card.json`` for ``d4pg``, else ``NAME.json``)."""
    return TRAINED_DIR / ("model_card.json" if name == SHIPPED_NAME else f"{name}.json")


@dataclass(frozen=True)
class Flight:
    """How a policy flies: the controller's tracking feedback ``tracking_gain`` k in [0, 1]
    (:class:`sim.controller.TrackingController`) and the twin allocation's ``plume_avoidance``
    weight lambda (``docs/realism.md``, "Plume avoidance"); both 0 is the paper's controller.
    Bad values raise ValueError naming them."""

    tracking_gain: float = 0.0
    plume_avoidance: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "tracking_gain", check_tracking_gain(self.tracking_gain))
        Realism("check", "", plume_avoidance=self.plume_avoidance)  # the one rule of the plume-avoidance level

    @classmethod
    def of_card(cls, card: dict, where: str) -> Flight:
        """The ``flight`` entry of a model card (parsed JSON), the paper's controller without one;
        ValueError naming ``where`` and the bad entry otherwise."""
        entry = card.get("flight") if isinstance(card, dict) else None
        if entry is None:
            return cls()
        try:
            if not isinstance(entry, dict) or set(entry) - {"tracking_gain", "plume_avoidance"}:
                raise ValueError("expected {'tracking_gain': k, 'plume_avoidance': lambda}")
            return cls(**{k: float(v) for k, v in entry.items()})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"model card {where} has a bad flight entry {entry!r}: {exc}") from None

    def realism(self, condition: Realism) -> Realism:
        """``condition`` as this flight flies it: with its plume avoidance where the twin's thruster
        allocation runs (:attr:`sim.realism.Realism.thrusters_used`), else unchanged. The condition keeps
        its name: plume avoidance is the chaser's setting, not one of the lab's imperfections."""
        if not condition.thrusters_used or condition.plume_avoidance == self.plume_avoidance:
            return condition
        return condition.with_changes(name=condition.name, plume_avoidance=self.plume_avoidance)


def flight(name: str) -> Flight:
    """How shipped policy ``name`` is meant to fly: its card's ``flight`` entry, or the paper's
    controller (``Flight()``) for a policy without a card or a card without one. A card with bad
    values raises ValueError naming the card."""
    path = card_path(name)
    return Flight.of_card(json.loads(path.read_text(encoding="utf-8")), path.name) if path.is_file() else Flight()
