"""Policy registry, ``capturelab evaluate`` and the experiments, with real envs and real files."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from policies.d4pg.networks import Actor
from policies.evaluation.evaluate import pymunk_episodes, summarise
from policies.evaluation.experiments import AnalyticEpisode, jittered
from policies.evaluation.rollout import run_greedy_episodes
from policies.registry import available_policies, load_policy
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.task import Outcome


def test_baselines_map_observations_to_bounded_actions():
    obs = np.zeros((5, 16), dtype=np.float32)
    assert np.array_equal(load_policy("zero")(obs), np.zeros((5, 6)))
    a = load_policy("random", seed=0)(obs)
    assert a.shape == (5, 6) and np.all(np.abs(a) <= P.ACTION_BOUNDS)
    assert {"zero", "random"} <= set(available_policies())


def test_actor_file_roundtrip_and_bad_files(tmp_path):
    torch.manual_seed(0)
    actor = Actor()
    torch.save(actor.state_dict(), tmp_path / "a.pt")
    policy = load_policy(tmp_path / "a.pt")
    obs = np.random.default_rng(0).uniform(-1, 1, (4, 16)).astype(np.float32)
    with torch.no_grad():
        want = actor(torch.from_numpy(obs)).numpy()
    # float64 (the policy) against float32 (the actor): a few float32 ulps of the ~1 hidden sums
    np.testing.assert_allclose(policy(obs), want, rtol=1e-5, atol=1e-7)
    assert np.all(np.abs(policy(obs)) <= P.ACTION_BOUNDS + 1e-9)

    with pytest.raises(ValueError, match="missing.pt"):
        load_policy(tmp_path / "missing.pt")
    (tmp_path / "corrupt.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="corrupt.pt"):
        load_policy(tmp_path / "corrupt.pt")
    torch.save({"something": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="other.pt"):
        load_policy(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="unknown policy"):
        load_policy("no-such-policy")
    with pytest.raises(ValueError, match="shape"):
        policy(np.zeros((4, 15), dtype=np.float32))


def test_summary_counts_and_spin_bins():
    res = run_greedy_episodes(load_policy("zero"), 40, seed=5)
    s = summarise(res)
    assert s["episodes"] == 40 and sum(s["outcomes"].values()) == 40
    assert sum(b["episodes"] for b in s["capture_rate_by_spin_bin"]) == 40
    assert len(s["capture_rate_by_spin_bin"]) == 10
    assert s["capture_rate"] == s["outcomes"]["captured"] / 40
    bearing = s["capture_rate_by_start_bearing"]
    assert len(bearing) == 8 and sum(b["episodes"] for b in bearing) == 40
    assert bearing[0]["bearing_deg"] == [-180.0, -135.0] and bearing[-1]["bearing_deg"] == [135.0, 180.0]


def test_start_bearing_bins_count_the_captures_from_their_starts():
    from sim.geometry import cone_bearing

    res = run_greedy_episodes(load_policy("classical"), 60, seed=3)
    env = CaptureEnv(60, seed=3)
    env.reset()
    assert np.array_equal(res.start_bearing, cone_bearing(env.q[:, :2], env.target_pose))
    deg = np.degrees(res.start_bearing)
    for b in summarise(res)["capture_rate_by_start_bearing"]:
        inside = (deg >= b["bearing_deg"][0]) & (deg < b["bearing_deg"][1])
        assert b["episodes"] == inside.sum()
        if inside.any():
            assert b["capture_rate"] == pytest.approx(res.captured[inside].mean())


def test_the_twin_reports_the_start_bearing_of_the_analytic_model():
    ic = InitialConditions.table4("ic3")
    twin = pymunk_episodes(load_policy("classical"), 1, 0, initial_conditions=ic)
    analytic = run_greedy_episodes(load_policy("classical"), 1, initial_conditions=ic)
    assert twin.start_bearing == pytest.approx(analytic.start_bearing, abs=1e-9)
    assert twin.captured[0] and twin.closest_approach[0] < P.DOCKING_RADIUS
    assert "capture_rate_by_start_bearing" in summarise(twin)


@pytest.mark.slow
def test_evaluate_json_is_alone_on_stdout():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "evaluate",
            "--policy",
            "random",
            "--episodes",
            "24",
            "--seed",
            "2",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    for key in ("episodes", "capture_rate", "mean_return", "capture_rate_by_spin_bin", "outcomes"):
        assert key in summary
    assert {"mean", "std"} <= set(summary["post_capture_rate_deg_s"])
    assert summary["episodes"] == 24
    bad = subprocess.run(
        [sys.executable, "-m", "app.cli", "evaluate", "--policy", "nope.pt", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad.returncode == 2 and "nope.pt" in bad.stderr and bad.stdout == ""


def test_perturbations_change_the_analytic_state():
    episode = AnalyticEpisode()
    episode.reset(jittered("ic2", 0))
    before = episode.env.qd[0, :2].copy(), episode.env.target_pose[0, 2]
    episode.push_chaser(np.array([0.0, -0.05]))
    episode.stop_and_turn_target(math.radians(60))
    np.testing.assert_allclose(episode.env.qd[0, :2] - before[0], [0.0, -0.05])
    assert episode.env.target_vel[0, 2] == 0.0
    assert episode.env.target_pose[0, 2] - before[1] == pytest.approx(math.radians(60))


def test_jittered_trials_stay_valid_and_differ():
    exact = jittered("ic3", 0)
    np.testing.assert_allclose(exact.q[0, 3:], np.radians([90, 90, 0]))
    others = [jittered("ic3", k) for k in range(1, 5)]
    for ic in others:
        ic.validate()
        assert 0 < np.abs(ic.q - exact.q).max() <= math.radians(2) + 1e-12
    assert not np.allclose(others[0].q, others[1].q)


def test_the_closest_approach_is_the_least_docking_distance_of_each_episode():
    from policies.evaluation.evaluate import NEAR_MISS_DISTANCE

    policy = load_policy("classical")
    res = run_greedy_episodes(policy, 30, seed=6)
    env = CaptureEnv(30, seed=6, auto_reset=True)
    obs, closest, done = env.reset(), np.full(30, np.inf), np.zeros(30, dtype=bool)
    while not done.all():
        obs, _, terminated, truncated, info = env.step(policy(obs))
        closest = np.where(done, closest, np.minimum(closest, info["docking_distance"]))
        done |= terminated | truncated
    assert np.array_equal(res.closest_approach, closest)
    assert np.all(res.closest_approach[res.captured] < P.DOCKING_RADIUS)
    timeouts = summarise(res)["timeouts"]
    timed_out = closest[res.outcome == Outcome.TIMEOUT]
    assert timeouts["episodes"] == len(timed_out) and timeouts["near_misses"] == (timed_out < NEAR_MISS_DISTANCE).sum()
    still = summarise(run_greedy_episodes(load_policy("zero"), 20, seed=6))["timeouts"]
    assert (
        still["episodes"] > 0 and still["median_closest_approach_m"] > NEAR_MISS_DISTANCE
    )  # a chaser that never moves
