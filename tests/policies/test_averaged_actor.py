"""The Polyak-averaged actor kept by the learner (preset ``actor_average_tau``)."""

from __future__ import annotations

import numpy as np
import torch

from policies.d4pg.networks import Learner
from policies.d4pg.presets import get_preset
from policies.registry import ActorPolicy, load_policy
from policies.training.trainer import Trainer


def _batch(gen: torch.Generator, size: int = 32) -> dict:
    return {
        "obs": torch.randn(size, 16, generator=gen),
        "action": torch.rand(size, 6, generator=gen) * 2 - 1,
        "ret": torch.randn(size, generator=gen),
        "next_obs": torch.randn(size, 16, generator=gen),
        "done": (torch.rand(size, generator=gen) < 0.2).float(),
        "discount": torch.full((size,), 0.95),
    }


def test_averaged_actor_follows_the_polyak_formula_and_is_checkpointed():
    tau = 0.3
    learner = Learner(get_preset("v2").with_changes(actor_average_tau=tau, bf16=False, batch_size=32))
    gen = torch.Generator().manual_seed(0)
    expected = [p.detach().clone() for p in learner.averaged_actor.parameters()]
    for _ in range(4):
        learner.update(_batch(gen))
        expected = [tau * p.detach() + (1 - tau) * e for p, e in zip(learner.actor.parameters(), expected, strict=True)]
    for avg, exp, online in zip(learner.averaged_actor.parameters(), expected, learner.actor.parameters(), strict=True):
        torch.testing.assert_close(avg, exp, rtol=1e-5, atol=1e-6)
        assert not torch.equal(avg, online)
    assert learner.greedy_actor is learner.averaged_actor

    restored = Learner(learner.preset)
    restored.load_state_dict(learner.state_dict())
    for a, b in zip(restored.averaged_actor.parameters(), learner.averaged_actor.parameters(), strict=True):
        assert torch.equal(a, b)
    obs = torch.randn(5, 16, generator=gen)
    torch.testing.assert_close(restored.greedy_actor(obs), learner.greedy_actor(obs))


def test_without_averaging_the_greedy_actor_is_the_online_one():
    learner = Learner(get_preset("fast").with_changes(bf16=False))
    assert learner.averaged_actor is None and learner.greedy_actor is learner.actor
    assert "averaged_actor" not in learner.state_dict()


def test_a_run_checkpoint_flies_as_its_greedy_actor(tmp_path):
    """``load_policy(run/checkpoint.pt)`` (``capturelab evaluate --policy``) is the actor the run
    evaluates: the average where the preset keeps one, else the online actor."""
    obs = np.random.default_rng(1).uniform(-1, 1, (6, 16)).astype(np.float32)
    for name in ("v2", "fast"):
        trainer = Trainer(
            get_preset(name).with_changes(bf16=False, replay_capacity=1000), tmp_path / name, threads=1, progress=False
        )
        with torch.no_grad():  # the online actor moves away from its average
            for p in trainer.learner.actor.parameters():
                p.add_(0.05 * torch.randn_like(p))
        trainer.checkpoint()
        flown = load_policy(tmp_path / name / "checkpoint.pt")(obs)
        np.testing.assert_allclose(flown, ActorPolicy(trainer.learner.greedy_actor, "greedy")(obs), rtol=1e-6)
        online = ActorPolicy(trainer.learner.actor, "online")(obs)
        assert np.allclose(flown, online) == (name == "fast")
