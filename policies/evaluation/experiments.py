"""Single-episode runs in either simulator, with the paper's laboratory experiments.

:class:`AnalyticEpisode` (a one-env :class:`~sim.env.CaptureEnv`) and :class:`TwinEpisode`
(a :class:`~sim.twin.TwinWorld`) share one small interface: ``reset(ic) -> obs``,
``step(action) -> (obs, reward, done, info)``, ``rates() -> (base, end-effector, target)``
angular rates [rad/s], and the two perturbations.

Experiments (:func:`run_experiments`)
-------------------------------------
* Table 4 IC 1, 2, 3, five trials each. Trial 0 starts exactly at the table's values;
  trials 1-4 add a seeded placement error, uniform within +/-1 cm on every position and
  +/-2 deg on every angle (chaser, joints and target), standing in for the lab's
  run-to-run variation (joints stay within their limits).
* ``push``: IC 2, at t = 8 s the chaser base is pushed sideways, Delta v = 0.05 m/s along
  -y (world), half the base's speed limit (analytic: added to the base velocity; pymunk: an
  impulse of m_base * 0.05 N s on the base).
* ``stop_and_turn``: IC 2, at t = 8 s the target's spin is stopped and its attitude turned
  by +60 deg about its centre.
Under a ``realism`` condition (:mod:`sim.realism`, e.g. ``spot-lab`` in the twin) every run flies
with its imperfections. Each run reports captured, outcome, capture time, post-capture rate and return, and can
draw a Fig. 6-style plot of the angular rates against time (in pymunk the captured
assembly then coasts for 5 s without guidance, so the plot shows the combined spin).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.params import PERTURBATION_TIME, PUSH_DELTA_V, TARGET_TURN
from sim.realism import Realism
from sim.task import Outcome

TRIALS = 5
POST_CAPTURE_COAST = 5.0
"""pymunk: simulated time kept after capture for the rate plots [s] (no guidance)."""
PLACEMENT_ERROR = {"position": 0.01, "angle": math.radians(2.0)}
"""Half ranges of the trials' placement error [m, rad]."""


class AnalyticEpisode:
    """One episode of the analytic model."""

    sim = "analytic"

    def __init__(
        self,
        variant: str = P.DEFAULT_VARIANT,
        realism: str | Realism = "ideal",
        seed: int | None = None,
        tracking_gain: float = 0.0,
    ):
        self.env = CaptureEnv(1, variant=variant, realism=realism, seed=seed, tracking_gain=tracking_gain)

    def reset(self, ic: InitialConditions | None = None, seed: int | None = None) -> np.ndarray:
        return self.env.reset(seed=seed, initial_conditions=ic)[0]

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action)[None])
        return obs[0], float(reward[0]), bool(terminated[0] | truncated[0]), {k: v[0] for k, v in info.items()}

    def rates(self) -> tuple[float, float, float]:
        qd = self.env.qd[0]
        return float(qd[2]), float(qd[2:6].sum()), float(self.env.target_vel[0, 2])

    def push_chaser(self, delta_v: np.ndarray) -> None:
        self.env.qd[0, 0:2] += delta_v

    def stop_and_turn_target(self, turn: float) -> None:
        self.env.target_vel[0] = 0.0
        self.env.target_pose[0, 2] += turn


class TwinEpisode:
    """One episode of the pymunk twin."""

    sim = "pymunk"

    def __init__(
        self,
        variant: str = P.DEFAULT_VARIANT,
        realism: str | Realism = "ideal",
        seed: int | None = None,
        tracking_gain: float = 0.0,
    ):
        from sim.twin import TwinConfig, TwinWorld  # pymunk is only needed here

        self.world = TwinWorld(variant, TwinConfig(tracking_gain=tracking_gain), realism=realism, seed=seed)

    def reset(self, ic: InitialConditions | None = None, seed: int | None = None) -> np.ndarray:
        return self.world.reset(initial_conditions=ic, seed=seed)

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.world.step(np.asarray(action))
        return obs, float(reward), bool(terminated or truncated), info

    def rates(self) -> tuple[float, float, float]:
        _, qd, _, tv = self.world.generalised_state()
        return float(qd[2]), float(qd[2:6].sum()), float(tv[2])

    def push_chaser(self, delta_v: np.ndarray) -> None:
        self.world.apply_impulse("chaser", P.CHASER_MASS * np.asarray(delta_v))

    def stop_and_turn_target(self, turn: float) -> None:
        self.world.stop_target()
        _, _, tp, _ = self.world.generalised_state()
        self.world.set_pose("target", tp[0], tp[1], tp[2] + turn)


EPISODES = {"analytic": AnalyticEpisode, "pymunk": TwinEpisode}


@dataclass
class Run:
    """One experiment run: result fields plus the rate history (t [s], base, ee, target [rad/s])."""

    name: str
    ic: str
    trial: int
    captured: bool
    outcome: str
    capture_time_s: float | None
    post_capture_rate_deg_s: float | None
    ret: float
    history: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("history")
        d["return"] = d.pop("ret")
        return d


def run_episode(episode, policy, ic: InitialConditions, name: str, ic_name: str, trial: int, perturb=None) -> Run:
    """Fly ``policy`` from ``ic`` to the episode's end; ``perturb(episode)`` is called once
    when the simulated time first reaches :data:`PERTURBATION_TIME`."""
    obs = episode.reset(ic)
    history = [(0.0, *episode.rates())]
    info, reward_sum, t = {}, 0.0, 0.0
    for step in range(1, P.MAX_EPISODE_STEPS + 1):
        obs, reward, done, info = episode.step(policy(obs[None])[0])
        reward_sum += reward
        t = step * P.CONTROL_DT
        history.append((t, *episode.rates()))
        if done:
            break
        if perturb is not None and math.isclose(t, PERTURBATION_TIME):
            perturb(episode)
    outcome = Outcome(int(info["outcome"]))
    captured = outcome == Outcome.CAPTURED
    if captured and episode.sim == "pymunk":  # the combined body coasts on, as in Fig. 6
        for k in range(1, round(POST_CAPTURE_COAST / P.CONTROL_DT) + 1):
            episode.step(np.zeros(len(P.ACTION_BOUNDS)))
            history.append((t + k * P.CONTROL_DT, *episode.rates()))
    return Run(
        name,
        ic_name,
        trial,
        captured,
        outcome.label,
        round(t, 2) if captured else None,
        round(math.degrees(float(info["post_capture_rate"])), 4) if captured else None,
        round(reward_sum, 3),
        np.array(history),
    )


def jittered(ic_name: str, trial: int) -> InitialConditions:
    """Table 4 start ``ic_name`` with trial ``trial``'s placement error (none for trial 0)."""
    fields = dict(P.TABLE4_INITIAL_CONDITIONS[ic_name])
    if trial:
        rng = np.random.default_rng([trial, int(ic_name[-1])])
        for f in ("x_c", "y_c", "x_t", "y_t"):
            fields[f] += rng.uniform(-1, 1) * PLACEMENT_ERROR["position"]
        for f in ("q_c", "q1", "q2", "q3", "q_t"):
            fields[f] += rng.uniform(-1, 1) * PLACEMENT_ERROR["angle"]
        for f in ("q1", "q2", "q3"):
            fields[f] = float(np.clip(fields[f], -P.JOINT_LIMIT, P.JOINT_LIMIT))
    return InitialConditions.from_fields(**fields)


def run_experiments(
    policy,
    sim: str = "analytic",
    figures: str | Path | None = None,
    log=None,
    realism: str | Realism = "ideal",
    tracking_gain: float = 0.0,
) -> list[dict]:
    """Table 4 x 5 trials and the two perturbation runs under ``realism`` (its draws seeded with 0),
    flown by the controller with tracking feedback ``tracking_gain``; writes ``<figures>/<name>.png``
    when given."""
    episode = EPISODES[sim](realism=realism, seed=0, tracking_gain=tracking_gain)
    plans = [(f"{ic}_trial{k}", ic, k, None) for ic in P.TABLE4_INITIAL_CONDITIONS for k in range(TRIALS)]
    plans += [
        ("push", "ic2", 0, lambda e: e.push_chaser(PUSH_DELTA_V)),
        ("stop_and_turn", "ic2", 0, lambda e: e.stop_and_turn_target(TARGET_TURN)),
    ]
    results = []
    for name, ic_name, trial, perturb in plans:
        run = run_episode(episode, policy, jittered(ic_name, trial), name, ic_name, trial, perturb)
        summary = run.summary()
        if figures is not None:
            summary["figure"] = str(plot_rates(run, Path(figures) / f"{sim}_{name}.png", sim))
        if log:
            log(
                f"{sim} {name}: {run.outcome} at {run.capture_time_s} s, post-capture {run.post_capture_rate_deg_s} deg/s"
            )
        results.append(summary)
    return results


def plot_rates(run: Run, path: Path, sim: str) -> Path:
    """Fig. 6-style plot: base, end-effector and target angular rates [deg/s] against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    h = run.history
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(h[:, 0], np.degrees(h[:, 1]), label="chaser base")
    ax.plot(h[:, 0], np.degrees(h[:, 2]), label="end-effector")
    ax.plot(h[:, 0], np.degrees(h[:, 3]), "k--", label="target")
    if run.capture_time_s is not None:
        ax.axvline(run.capture_time_s, color="g", lw=0.8, label="capture")
        ax.axhline(run.post_capture_rate_deg_s, color="g", lw=0.8, ls="--", label="post-capture rate (h / I)")
        ax.set_title(
            f"{run.name} ({sim}): captured at {run.capture_time_s:.1f} s, "
            f"post-capture {run.post_capture_rate_deg_s:+.2f} deg/s",
            fontsize=9,
        )
    else:
        ax.set_title(f"{run.name} ({sim}): {run.outcome}", fontsize=9)
    if run.name in ("push", "stop_and_turn"):
        ax.axvline(PERTURBATION_TIME, color="r", lw=0.8, ls=":", label="perturbation")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angular rate [deg/s]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
