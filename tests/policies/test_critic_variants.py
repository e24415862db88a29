"""The learning-speed arms of the learner: a normalised critic (LayerNorm or batch renormalisation)
and CrossQ's form without target networks (``Preset.critic_norm``, ``Preset.target_networks``)."""

import pytest
import torch

from app.cli import main
from policies.d4pg.networks import BatchRenorm, Critic, Learner
from policies.d4pg.presets import get_preset, parse_settings

CROSSQ = dict(critic_norm="batch_renorm", target_networks=False)


def _batch(size=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.rand(size, 16, generator=g) * 2 - 1,
        "action": torch.rand(size, 6, generator=g) * 2 - 1,
        "ret": torch.rand(size, generator=g) * 150 - 50,
        "next_obs": torch.rand(size, 16, generator=g) * 2 - 1,
        "done": torch.ones(size),
        "discount": torch.full((size,), 0.95),
    }


def test_the_original_critic_keeps_its_parameter_names():
    """A checkpoint written before the normalisation existed loads into ``critic_norm="none"``."""
    names = set(Critic((400, 300), 51).state_dict())
    assert names == {f"{m}.{p}" for m in ("state.0", "state.2", "action", "head") for p in ("weight", "bias")}


def test_batch_renorm_normalises_with_the_batch_then_with_its_running_statistics():
    torch.manual_seed(0)
    norm = BatchRenorm(3, momentum=0.1, warmup=5)
    x = torch.randn(512, 3) * torch.tensor([2.0, 0.5, 10.0]) + torch.tensor([1.0, -3.0, 40.0])
    out = norm(x)  # warm-up: plain batch normalisation
    torch.testing.assert_close(out.mean(0), torch.zeros(3), atol=1e-5, rtol=0)
    var = x.var(0, unbiased=False)
    torch.testing.assert_close(out.std(0, unbiased=False), (var / (var + norm.eps)).sqrt(), atol=1e-5, rtol=0)
    for _ in range(200):
        norm(x)
    torch.testing.assert_close(norm.running_mean, x.mean(0), rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(norm.running_var, x.var(0, unbiased=False), rtol=1e-3, atol=1e-3)
    norm.eval()
    shifted = x[:4] + 100.0  # running statistics alone: a shifted input stays shifted
    want = (shifted - norm.running_mean) / (norm.running_var + norm.eps).sqrt()
    torch.testing.assert_close(norm(shifted), want)
    norm.train()  # past the warm-up, d corrects the batch's mean towards the running one, at most d_max
    torch.testing.assert_close(norm(shifted).mean(0), torch.full((3,), norm.d_max), atol=1e-4, rtol=0)


@pytest.mark.slow  # trains a learner
@pytest.mark.parametrize("changes", [dict(critic_norm="layer"), CROSSQ], ids=["layer", "crossq"])
def test_each_arm_learns_a_fixed_batch_and_survives_a_checkpoint(changes):
    """With done = 1 the target is the projected return alone; the cross-entropy falls by a
    factor 3 within 300 updates, and the learner's state (batch statistics included) round-trips."""
    torch.manual_seed(0)
    preset = get_preset("v2").with_changes(bf16=False, critic_lr=1e-3, **changes)
    learner = Learner(preset)
    batch = _batch()
    first = learner.update(batch)
    for _ in range(300):
        last = learner.update(batch)
    assert last < first / 3, (first, last)
    state = learner.state_dict()
    assert ("target_critic" in state) == preset.target_networks
    again = Learner(preset)
    again.load_state_dict(state)
    for key, value in again.critic.state_dict().items():
        torch.testing.assert_close(value, learner.critic.state_dict()[key])


def test_without_targets_the_critic_bootstraps_on_itself():
    """One CrossQ update with done = 0: the loss is the cross-entropy to the projection of the
    critic's own distribution at (s', pi(s')), both halves through one batch-renormalised pass."""
    torch.manual_seed(1)
    learner = Learner(get_preset("v2").with_changes(bf16=False, **CROSSQ))
    batch = {**_batch(32, seed=2), "done": torch.zeros(32)}
    assert learner.target_critic is None and learner.target_actor is None
    critic = Critic((400, 300), 51, "batch_renorm")
    critic.load_state_dict(learner.critic.state_dict())
    with torch.no_grad():
        logits = critic(
            torch.cat([batch["obs"], batch["next_obs"]]),
            torch.cat([batch["action"], learner.actor.normalised(batch["next_obs"])]),
        )
        now, later = logits.chunk(2)
        want = -(learner._project(batch, later) * torch.log_softmax(now, -1)).sum(-1).mean()
    assert learner.update(batch) == pytest.approx(float(want), rel=1e-5)


def test_a_checkpoint_with_targets_is_refused_by_a_learner_without_and_back():
    with_targets = Learner(get_preset("v2"))
    without = Learner(get_preset("v2").with_changes(**CROSSQ))
    before = {k: v.clone() for k, v in with_targets.actor.state_dict().items()}
    with pytest.raises(ValueError, match="target_actor, target_critic"):
        with_targets.load_state_dict(without.state_dict())
    for key, value in with_targets.actor.state_dict().items():  # refused before anything loaded
        assert torch.equal(value, before[key])
    with pytest.raises(RuntimeError, match="obs_norm"):  # the normalisation's parameters differ
        without.load_state_dict(with_targets.state_dict())


def test_a_bad_critic_norm_is_refused_naming_it(tmp_path, capsys):
    with pytest.raises(ValueError, match="'batchnorm'"):
        parse_settings(["critic_norm=batchnorm"], get_preset("v2"))
    assert parse_settings(["critic_norm=layer", "target_networks=false"], get_preset("v2")) == {
        "critic_norm": ["layer"],
        "target_networks": [False],
    }
    assert (
        main(["train", "--preset", "paper", "--set", "critic_norm=bn", "--minutes", "1", "--out", str(tmp_path / "r")])
        == 2
    )
    assert "'bn'" in capsys.readouterr().err
