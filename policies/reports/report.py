"""``capturelab report runs/NAME``: figures like the paper's Fig. 3 from a run's CSV logs
(a sweep folder, one with ``sweep.json``, gets the aggregate of :mod:`policies.reports.aggregate`;
so do several run folders, ``capturelab report RUN1 RUN2 ... --out DIR``, seeds trained separately;
``--at-minutes M`` or ``--at-updates N`` compares them at that budget). ``--averaging-ablation N``
adds, for every run that keeps an averaged actor, its final checkpoint's averaged and raw actors
flown on the same N seeded starts (:mod:`policies.evaluation.ablation`, the model card's ablation table).

* ``fig3a_learning_curve.png``: training episode return (unshaped), exponentially smoothed
  with factor 0.95, with the greedy evaluations on a second panel;
* ``fig3b_post_capture_rate.png``: post-capture combined angular rate of captured episodes,
  smoothed mean +/- 1 sigma;
* ``fig3c_capture_vs_spin.png``: capture rate (return > 25, the paper's definition, and
  actual capture) of the last 10,000 episodes against the target spin rate;
* ``critic_loss.png``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from policies.reports.runlog import minutes_to, read_csv, save_figure
from sim import params as P

SMOOTHING = 0.95
"""Exponential smoothing factor of the learning curves (paper Fig. 3)."""
LAST_EPISODES = 10_000
SUCCESS_RETURN = P.MIDWAY_REWARD
"""The paper's Fig. 3c success criterion: episode return above 25."""


def smooth(values: np.ndarray, factor: float = SMOOTHING) -> np.ndarray:
    """Exponential moving average, y_i = factor y_{i-1} + (1 - factor) x_i, started at x_0."""
    out = np.empty(len(values))
    acc = values[0] if len(values) else 0.0
    for i, v in enumerate(values):
        acc = factor * acc + (1 - factor) * v
        out[i] = acc
    return out


def make_report(run: str | Path) -> list[Path]:
    """Write the figures into the run folder; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    episodes_csv = run / "episodes.csv"
    if not episodes_csv.is_file():
        raise ValueError(f"{run} is not a training run: {episodes_csv} does not exist")
    ep = read_csv(episodes_csv)
    written = [
        _learning_curve(ep, run, plt),
        _post_capture_rate(ep, run, plt),
        _capture_against_spin(ep, run, plt),
    ]
    if (run / "critic_loss.csv").is_file():
        written.append(_critic_loss(read_csv(run / "critic_loss.csv"), run, plt))
    return written


def _learning_curve(ep: dict, run: Path, plt) -> Path:
    """Fig. 3a: training episode returns (smoothed), and the greedy evaluations below."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=False)
    axes[0].plot(ep["episode"], ep["return"], color="0.85", lw=0.3, label="episode return")
    axes[0].plot(ep["episode"], smooth(ep["return"]), color="C0", label="smoothed (0.95)")
    axes[0].axhline(P.RETURN_MAX, color="k", ls=":", lw=0.8, label="maximum 125")
    axes[0].set_ylim(max(-300, np.nanmin(smooth(ep["return"])) - 20), P.RETURN_MAX + 10)
    axes[0].set_xlabel("training episode")
    axes[0].set_ylabel("return (unshaped)")
    axes[0].legend(fontsize=7)
    axes[0].grid(alpha=0.3)
    if (run / "eval.csv").is_file():
        ev = read_csv(run / "eval.csv")
        axes[1].plot(ev["wall_time"] / 60, 100 * ev["capture_rate"], "o-", ms=3, label="greedy capture [%]")
        axes[1].plot(ev["wall_time"] / 60, ev["mean_return"], "s-", ms=3, label="greedy mean return")
        axes[1].set_ylim(-50, 130)
        axes[1].set_xlabel("wall time [min]")
        axes[1].legend(fontsize=7)
        axes[1].grid(alpha=0.3)
    fig.suptitle("Fig. 3a: learning curve")
    fig.tight_layout()
    return save_figure(fig, run / "fig3a_learning_curve.png", plt)


def _post_capture_rate(ep: dict, run: Path, plt) -> Path:
    """Fig. 3b: the post-capture rate of the captured training episodes, smoothed mean +/- 1 sigma."""
    captured = ep["captured"] == 1
    rate = ep["post_capture_rate_deg_s"][captured]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    if len(rate):
        mean = smooth(rate)
        std = np.sqrt(np.maximum(smooth(rate**2) - mean**2, 0))
        x = ep["episode"][captured]
        ax.fill_between(x, mean - std, mean + std, color="C1", alpha=0.3, label="+/- 1 sigma")
        ax.plot(x, mean, color="C1", label="smoothed mean")
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no captured training episode yet", ha="center", va="center", transform=ax.transAxes)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("training episode (captured only)")
    ax.set_ylabel("post-capture rate [deg/s]")
    ax.set_title("Fig. 3b: post-capture angular rate of the combined system")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, run / "fig3b_post_capture_rate.png", plt)


def _capture_against_spin(ep: dict, run: Path, plt) -> Path:
    """Fig. 3c: success and capture of the last episodes in bins of the target spin."""
    captured = ep["captured"] == 1
    last = slice(-LAST_EPISODES, None)
    spin, ret, cap = ep["target_spin_deg_s"][last], ep["return"][last], captured[last]
    half = np.degrees(P.RESET_HALF_RANGE["qd_t"])
    edges = np.linspace(-half, half, 21)
    centres = (edges[:-1] + edges[1:]) / 2
    which = np.clip(np.digitize(spin, edges) - 1, 0, len(centres) - 1)
    success = [np.mean(ret[which == b] > SUCCESS_RETURN) if (which == b).any() else np.nan for b in range(len(centres))]
    capture = [np.mean(cap[which == b]) if (which == b).any() else np.nan for b in range(len(centres))]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(centres, 100 * np.array(success), "o-", label="return > 25 (paper's criterion)")
    ax.plot(centres, 100 * np.array(capture), "s-", label="captured")
    ax.set_ylim(0, 100)
    ax.set_xlabel("target spin rate [deg/s]")
    ax.set_ylabel(f"success over the last {min(LAST_EPISODES, len(ret))} episodes [%]")
    ax.set_title("Fig. 3c: capture rate against target spin")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, run / "fig3c_capture_vs_spin.png", plt)


def _critic_loss(loss: dict, run: Path, plt) -> Path:
    """The critic's cross-entropy against learner updates."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(loss["updates"], loss["critic_loss"], lw=0.5)
    ax.set_xlabel("learner updates")
    ax.set_ylabel("critic cross-entropy [nats]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, run / "critic_loss.png", plt)


def run_summary(evals: dict) -> str:
    """One run's greedy evaluations in a line: the last, the best and the first at >= 95 %."""
    last, best = -1, int(np.argmax(evals["capture_rate"]))
    reached = minutes_to(evals, 0.95)

    def at(i: int) -> str:
        return (
            f"{evals['capture_rate'][i]:.1%} (return {evals['mean_return'][i]:.1f}) at "
            f"{int(evals['updates'][i]):,} updates, {evals['wall_time'][i] / 60:.0f} min"
        )

    return f"greedy evaluation: last {at(last)}; best {at(best)}; " + (
        "never at 95 %" if reached is None else f"first at >= 95 % after {reached:.0f} min"
    )


def main(args) -> int:
    runs = list(args.run)
    try:
        episodes = args.averaging_ablation
        if episodes is not None and episodes < 1:
            raise ValueError(f"--averaging-ablation needs at least 1 episode, got {episodes}")
        sweep = len(runs) == 1 and (Path(runs[0]) / "sweep.json").is_file()
        if len(runs) > 1 or sweep:
            from policies.reports.aggregate import make_sweep_report, sweep_trials, table

            if len(runs) > 1 and args.out is None:
                raise ValueError("several run folders need --out, the folder for their aggregate")
            budget = None
            if args.at_minutes is not None or args.at_updates is not None:
                if args.at_minutes is not None and args.at_updates is not None:
                    raise ValueError("give one budget: --at-minutes or --at-updates, not both")
                budget = ("minutes", args.at_minutes) if args.at_minutes is not None else ("updates", args.at_updates)
            paths = make_sweep_report(runs if len(runs) > 1 else runs[0], args.out, budget)
            print(table(json.loads(paths[-1].read_text())))
            folders = [t["dir"] for t in sweep_trials(Path(runs[0]))[1]] if sweep else [Path(r) for r in runs]
        else:
            if args.at_minutes is not None or args.at_updates is not None:
                raise ValueError("--at-minutes and --at-updates cut the runs of an aggregate (several runs or a sweep)")
            paths = make_report(runs[0])
            if (Path(runs[0]) / "eval.csv").is_file():
                print(run_summary(read_csv(Path(runs[0]) / "eval.csv")))
            folders = [Path(runs[0])]
        if episodes is not None:
            paths.append(write_averaging_ablation(folders, episodes, Path(args.out or runs[0])))
        for path in paths:
            print(path)
    except ValueError as exc:
        print(f"capturelab report: error: {exc}", file=sys.stderr)
        return 2
    return 0


def write_averaging_ablation(folders: list[Path], episodes: int, out: Path) -> Path:
    """:func:`policies.evaluation.ablation.averaging_ablation` of each run in ``folders``: printed, and
    written to ``out/averaging_ablation.json``; returns that path."""
    from policies.evaluation.ablation import ABLATION_SEED, ablation_table, averaging_ablation

    rows = [row for row in (averaging_ablation(f, episodes) for f in folders) if row is not None]
    print(ablation_table(rows))
    path = out / "averaging_ablation.json"
    path.write_text(json.dumps({"episodes": episodes, "seed": ABLATION_SEED, "runs": rows}, indent=2))
    return path
