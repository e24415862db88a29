"""D4PG core: categorical projection, N-step windows, soft updates, learning on a fixed batch."""

import numpy as np
import pytest
import torch

from policies.d4pg.networks import Learner, categorical_projection, soft_update
from policies.d4pg.nstep import NStepWindow
from policies.d4pg.presets import get_preset
from policies.d4pg.replay import ReplayBuffer


def brute_force_projection(probs, atoms, support):
    """Per support atom i: sum_j p_j * max(0, 1 - |clip(z_j) - z_i| / dz)."""
    dz = float(support[1] - support[0])
    z = np.clip(atoms, support[0], support[-1])
    out = np.zeros_like(probs)
    for b in range(probs.shape[0]):
        for i, zi in enumerate(support):
            out[b, i] = sum(p * max(0.0, 1.0 - abs(zj - zi) / dz) for p, zj in zip(probs[b], z[b], strict=False))
    return out


def test_projection_equals_brute_force():
    rng = np.random.default_rng(0)
    support = torch.linspace(-100.0, 125.0, 51, dtype=torch.float64)
    probs = torch.from_numpy(rng.dirichlet(np.ones(51), size=6))
    ret = torch.tensor([0.0, 12.3, -250.0, 300.0, 7.0, -3.3], dtype=torch.float64)
    discount = torch.tensor([0.95, 0.95, 0.9, 1.0, 0.0, 0.95], dtype=torch.float64)
    atoms = ret[:, None] + discount[:, None] * support[None, :]
    atoms[4, :5] = support[:5]  # atoms exactly on the support
    got = categorical_projection(probs, atoms, support).numpy()
    want = brute_force_projection(probs.numpy(), atoms.numpy(), support.numpy())
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, atol=1e-12)


def brute_force_nstep(rewards, dones, n, gamma):
    """Per-episode reference: list of (start step, return, k, done) from one env's stream."""
    out, start = [], 0
    for t in range(len(rewards)):
        if dones[t]:
            for s in range(max(start, t - n + 1), t + 1):
                out.append((s, sum(gamma ** (i - s) * rewards[i] for i in range(s, t + 1)), t + 1 - s, 1.0))
            start = t + 1
        elif t - start + 1 >= n:
            s = t - n + 1
            out.append((s, sum(gamma ** (i - s) * rewards[i] for i in range(s, t + 1)), n, 0.0))
    return out


def test_nstep_returns_and_discounts_at_episode_ends():
    n, gamma, k_envs, steps = 5, 0.95**0.2, 3, 23
    rng = np.random.default_rng(1)
    rewards = rng.normal(size=(steps, k_envs))
    dones = np.zeros((steps, k_envs), dtype=bool)
    dones[[2, 9, 16], 0] = True  # episodes of 3, 7, 7 steps
    dones[[4, 10, 22], 1] = True  # exactly N, then 6, then 12
    dones[[0, 1], 2] = True  # episodes of one step
    window = NStepWindow(k_envs, n, gamma, obs_dim=2, action_dim=1)
    got = {e: [] for e in range(k_envs)}
    for t in range(steps):
        obs = np.stack([np.full(k_envs, t), np.arange(k_envs)], axis=1).astype(np.float32)  # (step, env)
        out = window.push(obs, obs[:, :1], rewards[t], obs + [1, 0], dones[t])
        for o, r, d, disc, nxt in zip(
            out["obs"], out["ret"], out["done"], out["discount"], out["next_obs"], strict=False
        ):
            got[int(o[1])].append((int(o[0]), r, round(np.log(disc) / np.log(gamma)), d, int(nxt[0] - o[0])))
    for e in range(k_envs):
        want = brute_force_nstep(rewards[:, e], dones[:, e], n, gamma)
        assert len(got[e]) == len(want), e
        for (s, r, k, d, horizon), (ws, wr, wk, wd) in zip(sorted(got[e]), sorted(want), strict=False):
            assert (s, k, d) == (ws, wk, wd)
            assert r == pytest.approx(wr, abs=1e-6)
            assert horizon == k  # next_obs is the state reached k steps later


def test_soft_update_moves_targets_by_tau():
    torch.manual_seed(0)
    source, target = torch.nn.Linear(4, 3), torch.nn.Linear(4, 3)
    before = [p.detach().clone() for p in target.parameters()]
    soft_update(target, source, 0.01)
    for b, t, s in zip(before, target.parameters(), source.parameters(), strict=False):
        torch.testing.assert_close(t, b + 0.01 * (s - b))
        assert not torch.equal(t, b)


def test_learner_soft_updates_targets_each_update():
    learner = Learner(get_preset("fast").with_changes(tau=0.05, bf16=False))
    batch = _fixed_batch(32, seed=3)
    target_before = [p.clone() for p in learner.target_actor.parameters()]
    learner.update(batch)
    for b, t, s in zip(target_before, learner.target_actor.parameters(), learner.actor.parameters(), strict=False):
        torch.testing.assert_close(t, 0.95 * b + 0.05 * s.detach())


def test_the_critic_warms_up_alone_from_a_started_actor():
    """With ``critic_warmup_updates`` = 3 the actor, its target and its average keep the weights
    they started from for three updates while the critic trains; the fourth moves the actor."""
    preset = get_preset("v2").with_changes(bf16=False, critic_warmup_updates=3)
    trained = Learner(preset).actor.state_dict()  # any actor weights other than the learner's own
    learner = Learner(preset)
    learner.start_actor_from(trained)
    critic_before = [p.clone() for p in learner.critic.parameters()]
    batch = _fixed_batch(32, seed=5)
    for _ in range(3):
        learner.update(batch)
    for actor in (learner.actor, learner.target_actor, learner.averaged_actor):
        for name, value in actor.state_dict().items():
            assert torch.equal(value, trained[name]), name
    assert all(not torch.equal(b, p) for b, p in zip(critic_before, learner.critic.parameters(), strict=True))
    learner.update(batch)
    assert learner.updates == 4
    assert not torch.equal(learner.actor.state_dict()["net.0.weight"], trained["net.0.weight"])


def test_the_anchor_holds_a_started_actor_near_its_start_and_survives_a_checkpoint():
    """From the same start and batch, an actor anchored with a small alpha ends nearer its start than
    one without the anchor; the anchor's weights go through ``state_dict`` / ``load_state_dict``."""
    batch = _fixed_batch(64, seed=6)

    def drift(alpha):
        torch.manual_seed(1)
        preset = get_preset("v2").with_changes(bf16=False, actor_lr=1e-3, anchor_alpha=alpha)
        start = Learner(preset).actor.state_dict()
        learner = Learner(preset)
        learner.start_actor_from(start)
        for _ in range(60):
            learner.update(batch)
        with torch.no_grad():
            moved = (learner.actor.normalised(batch["obs"]) - learner.anchor_actor.normalised(batch["obs"])).abs()
        return float(moved.mean()), learner

    free, _ = drift(0.0)
    anchored, learner = drift(0.05)
    assert anchored < free / 3, (anchored, free)
    again = Learner(learner.preset)
    again.load_state_dict(learner.state_dict())
    for name, value in learner.anchor_actor.state_dict().items():
        assert torch.equal(again.anchor_actor.state_dict()[name], value)


def _fixed_batch(size, seed):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(size)
    buf.add(
        {
            "obs": rng.uniform(-1, 1, (size, 16)),
            "action": rng.uniform(-1, 1, (size, 6)),
            "ret": rng.uniform(-50, 100, size),
            "next_obs": rng.uniform(-1, 1, (size, 16)),
            "done": np.ones(size),
            "discount": np.full(size, 0.95),
        }
    )
    return buf.data


@pytest.mark.slow  # trains a learner
@pytest.mark.parametrize("bf16", [False, True])
def test_learner_overfits_a_fixed_batch(bf16):
    """With done=1 the target is the projected return alone: the critic must learn it.
    The cross-entropy falls by at least a factor 3 within 300 updates."""
    torch.manual_seed(0)
    learner = Learner(get_preset("fast").with_changes(bf16=bf16, critic_lr=1e-3))
    batch = _fixed_batch(64, seed=4)
    first = learner.update(batch)
    for _ in range(300):
        last = learner.update(batch)
    assert last < first / 3, (first, last)


def test_replay_is_fifo_and_roundtrips(tmp_path):
    buf = ReplayBuffer(5)
    for start in (0, 3, 6):
        m = 3
        buf.add(
            {
                k: np.full((m,) + ((w,) if w else ()), 0.0) + np.arange(start, start + m).reshape(-1, *([1] * bool(w)))
                for k, w in {"obs": 16, "action": 6, "ret": 0, "next_obs": 16, "done": 0, "discount": 0}.items()
            }
        )
    assert len(buf) == 5 and buf.total_added == 9
    assert sorted(buf.data["ret"].tolist()) == [4, 5, 6, 7, 8]
    buf.save(tmp_path / "replay.npz")
    other = ReplayBuffer(5)
    other.load(tmp_path / "replay.npz")
    assert other.position == buf.position and torch.equal(other.data["obs"], buf.data["obs"])
