"""``capturelab report runs/NAME`` on a sweep folder: the trials aggregated across seeds.

For every grid point of the sweep (one without ``--set`` has a single point):

* learning curves, greedy capture rate against wall time and against env steps: each seed's
  ``eval.csv`` interpolated onto a common grid (up to the shortest seed's end), drawn as the
  median across seeds with a 95 % percentile-bootstrap band (seeds resampled);
* the final greedy capture rate of each seed (its last evaluation), and their interquartile
  mean (IQM, the mean of the middle 50 %) with a 95 % stratified-bootstrap interval:
  runs are resampled with replacement within each task, the IQM is taken over all resampled
  runs (the method of Agarwal et al., NeurIPS 2021). The sweep has one task, the capture task
  of the preset's variant, so the strata are that one task's seeds.

A budget (``capturelab report ... --at-minutes M`` or ``--at-updates N``) cuts every run at that
much training first: its evaluations after the budget are ignored, so its "final" capture is its
last evaluation within the budget. Runs trained for different totals (a long run and shorter
ablation runs, or seeds still in progress) are then compared at the same budget; a run whose
last evaluation falls short of it is listed under ``short_of_budget``.

Writes ``sweep_capture_vs_wall_time.png``, ``sweep_capture_vs_env_steps.png``,
``sweep_final_capture.png`` and ``sweep_report.json`` into the sweep folder.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from policies.reports.runlog import BUDGETS, check_budget, minutes_to, read_csv, save_figure, within_budget

CONFIDENCE = 0.95
RESAMPLES = 10_000
GRID_POINTS = 100
"""Points of the common x grid of the learning curves."""
BOOTSTRAP_SEED = 0
AXES = {"wall_time": ("wall_time", 1 / 60.0, "wall time [min]"), "env_steps": ("env_steps", 1.0, "env steps")}
"""Learning-curve x axes: eval.csv column, scale, label."""


def iqm(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50 % along ``axis`` (25 % trimmed each side)."""
    from scipy.stats import trim_mean

    return trim_mean(scores, 0.25, axis=axis)


def stratified_bootstrap_iqm(scores_by_task: list[np.ndarray]) -> tuple[float, float, float]:
    """IQM over all runs of all tasks and its :data:`CONFIDENCE` interval, resampling the runs
    of each task independently (percentile bootstrap). The interval is NaN with < 2 runs a task."""
    from scipy.stats import bootstrap

    data = tuple(np.asarray(s, dtype=float) for s in scores_by_task)
    point = float(iqm(np.concatenate(data)))
    if min(len(d) for d in data) < 2:
        return point, math.nan, math.nan
    res = bootstrap(
        data,
        lambda *samples, axis=-1: iqm(np.concatenate(samples, axis=axis), axis=axis),
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def median_band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median across seeds of ``curves`` (S, G) and its :data:`CONFIDENCE` percentile-bootstrap
    band, each (G,); the band is NaN with fewer than 2 seeds."""
    from scipy.stats import bootstrap

    median = np.median(curves, axis=0)
    if len(curves) < 2:
        return median, np.full_like(median, np.nan), np.full_like(median, np.nan)
    res = bootstrap(
        (curves,),
        np.median,
        axis=0,
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return median, res.confidence_interval.low, res.confidence_interval.high


def point_label(point: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items()) or "preset"


def _curves(evals: list[dict], column: str, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Common grid (G,) and each seed's capture rate interpolated onto it (S, G)."""
    end = min(float(e[column][-1]) for e in evals) * scale
    grid = np.linspace(0.0, end, GRID_POINTS)
    return grid, np.array([np.interp(grid, e[column] * scale, e["capture_rate"]) for e in evals])


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def sweep_trials(sweep: Path) -> tuple[dict, list[dict]]:
    """A sweep folder's definition and its trials as ``{"point", "seed", "dir"}`` (``dir`` absolute)."""
    definition = json.loads((sweep / "sweep.json").read_text())
    trials = [{"point": t["point"], "seed": t["seed"], "dir": sweep / t["dir"]} for t in definition["trials"]]
    return {"preset": definition["preset"]["name"], "minutes": definition["minutes"]}, trials


def run_trials(runs: list[Path]) -> tuple[dict, list[dict]]:
    """Separately trained run folders as the trials of one comparison: each run's point is its
    preset's name, the fields it changed from that named preset and, for a run whose rollout
    workers were Ray actors, their number ``actors`` (its ``config.json``)."""
    from policies.d4pg.presets import get_preset

    trials, names, minutes = [], set(), []
    for run in runs:
        config_path = run / "config.json"
        if not config_path.is_file():
            raise ValueError(f"{run} is not a training run: {config_path} does not exist")
        config = json.loads(config_path.read_text())
        preset = config["preset"]
        named = get_preset(preset["name"]).as_dict()
        changed = {k: v for k, v in preset.items() if k != "name" and _plain(named.get(k)) != _plain(v)}
        workers = {"actors": config["actors"]} if config.get("actors") else {}
        point = {"preset": preset["name"], **changed, **workers}
        trials.append({"point": point, "seed": config["seed"], "dir": run})
        names.add(preset["name"])
        if (run / "eval.csv").is_file():
            minutes.append(float(read_csv(run / "eval.csv")["wall_time"][-1]) / 60)
    return {"preset": "+".join(sorted(names)), "minutes": max(minutes, default=None)}, trials


def _plain(value):
    return list(value) if isinstance(value, tuple) else value


def aggregate(sweep: str | Path | list, budget: tuple[str, float] | None = None) -> dict:
    """The report's numbers for every grid point (see the module docstring) of a sweep folder,
    or of a list of run folders (:func:`run_trials`), each run cut at ``budget`` (None: whole runs)."""
    budget = check_budget(budget)
    if isinstance(sweep, list):
        where = ", ".join(str(r) for r in sweep)
        meta, trials = run_trials([Path(r) for r in sweep])
    else:
        sweep = where = Path(sweep)
        meta, trials = sweep_trials(sweep)
    groups: dict[str, dict] = {}
    missing, short = [], []
    for trial in trials:
        eval_csv = trial["dir"] / "eval.csv"
        if not eval_csv.is_file():
            missing.append(str(trial["dir"]))
            continue
        evals = read_csv(eval_csv)
        cut = within_budget(evals, budget, str(trial["dir"]))
        if budget is not None:
            column, scale = BUDGETS[budget[0]]
            if evals[column][-1] < budget[1] * scale - 1e-6:
                short.append(str(trial["dir"]))
        group = groups.setdefault(point_label(trial["point"]), {"point": trial["point"], "seeds": [], "evals": []})
        group["seeds"].append(trial["seed"])
        group["evals"].append(cut)
    if not groups:
        raise ValueError(f"{where} holds no trial with evaluations yet")
    points = []
    for label, g in groups.items():
        final = np.array([e["capture_rate"][-1] for e in g["evals"]])
        value, low, high = stratified_bootstrap_iqm([final])
        curves = {}
        for axis, (column, scale, _) in AXES.items():
            grid, ys = _curves(g["evals"], column, scale)
            median, lo, hi = median_band(ys)
            curves[axis] = {
                "x": grid.tolist(),
                "median": median.tolist(),
                "low": [_finite(v) for v in lo],
                "high": [_finite(v) for v in hi],
            }
        seeds = list(map(str, g["seeds"]))
        points.append(
            {
                "label": label,
                "point": g["point"],
                "seeds": g["seeds"],
                "final_capture_rate": dict(zip(seeds, final.tolist(), strict=True)),
                "best_capture_rate": dict(
                    zip(seeds, [float(e["capture_rate"].max()) for e in g["evals"]], strict=True)
                ),
                "updates": dict(zip(seeds, [int(e["updates"][-1]) for e in g["evals"]], strict=True)),
                "minutes": dict(zip(seeds, [float(e["wall_time"][-1]) / 60 for e in g["evals"]], strict=True)),
                "minutes_to_95": dict(zip(seeds, [minutes_to(e, 0.95) for e in g["evals"]], strict=True)),
                "iqm": value,
                "iqm_ci95": [_finite(low), _finite(high)],
                "curves": curves,
            }
        )
    return {
        "sweep": str(where),
        "preset": meta["preset"],
        "minutes": meta["minutes"],
        "budget": None if budget is None else {"kind": budget[0], "amount": budget[1]},
        "short_of_budget": short,
        "confidence": CONFIDENCE,
        "interval": "stratified percentile bootstrap of the IQM over seeds, one task "
        f"({RESAMPLES} resamples); curve bands: percentile bootstrap of the median",
        "points": points,
        "missing_trials": missing,
    }


def table(report: dict) -> str:
    """Final greedy capture rate per seed and the IQM with its interval, as text."""
    lines = []
    for p in report["points"]:
        lo, hi = p["iqm_ci95"]
        interval = f"[{lo:.1%}, {hi:.1%}]" if lo is not None else "(n/a: < 2 seeds)"
        seeds = "  ".join(
            f"seed {s}: {v:.1%} ({p['updates'][s]:,} updates, {p['minutes'][s]:.0f} min)"
            for s, v in p["final_capture_rate"].items()
        )
        lines.append(f"{p['label']}: {seeds}  |  IQM {p['iqm']:.1%}  95 % CI {interval}")
    if report.get("budget"):
        lines.insert(0, f"each run cut at {report['budget']['amount']:g} {report['budget']['kind']} of training")
    if report.get("short_of_budget"):
        lines.append(f"short of the budget (their last evaluation is earlier): {', '.join(report['short_of_budget'])}")
    return "\n".join(lines)


def make_sweep_report(
    sweep: str | Path | list, out: str | Path | None = None, budget: tuple[str, float] | None = None
) -> list[Path]:
    """Write the figures and ``sweep_report.json`` into ``out`` (default: the sweep folder; a
    list of run folders needs ``out``), each run cut at ``budget``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    report = aggregate(sweep, budget)
    if out is None:
        if isinstance(sweep, list):
            raise ValueError("several run folders need an output folder (--out)")
        out = sweep
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for axis, (_, _, xlabel) in AXES.items():
        fig, ax = plt.subplots(figsize=(7, 4))
        for i, p in enumerate(report["points"]):
            c = p["curves"][axis]
            x = np.array(c["x"])
            ax.plot(x, 100 * np.array(c["median"]), color=f"C{i}", label=f"{p['label']} (median of {len(p['seeds'])})")
            low = np.array([np.nan if v is None else v for v in c["low"]])
            high = np.array([np.nan if v is None else v for v in c["high"]])
            ax.fill_between(x, 100 * low, 100 * high, color=f"C{i}", alpha=0.25, lw=0)
        ax.set_ylim(0, 100)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("greedy capture rate [%]")
        ax.set_title(f"{report['preset']}: median across seeds, 95 % bootstrap band", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        written.append(save_figure(fig, out / f"sweep_capture_vs_{axis}.png", plt))

    fig, ax = plt.subplots(figsize=(7, 1.2 + 0.5 * len(report["points"])))
    for i, p in enumerate(report["points"]):
        values = 100 * np.array(list(p["final_capture_rate"].values()))
        ax.plot(values, np.full(len(values), i), "o", color="0.5", ms=4)
        lo, hi = p["iqm_ci95"]
        if lo is not None:
            ax.plot([100 * lo, 100 * hi], [i, i], color=f"C{i}", lw=3, alpha=0.6)
        ax.plot([100 * p["iqm"]], [i], "D", color=f"C{i}", ms=7)
    ax.set_yticks(range(len(report["points"])), [p["label"] for p in report["points"]], fontsize=7)
    ax.set_xlim(0, 100)
    ax.set_xlabel("final greedy capture rate [%]: seeds (dots), IQM (diamond), 95 % CI (bar)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    written.append(save_figure(fig, out / "sweep_final_capture.png", plt))

    path = out / "sweep_report.json"
    path.write_text(json.dumps(report, indent=2))
    written.append(path)
    return written
