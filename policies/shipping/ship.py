"""Choose, evaluate and ship a trained actor as ``policies/trained/d4pg.pt`` with its model card.

    .venv/bin/python -m policies.shipping.ship --run runs/NAME [--seed-runs runs/B runs/C] [--pymunk-episodes 300]
        [--lab-episodes 100] [--lever-runs runs/B runs/C runs/ARM/... --lever-updates N] [--refresh-seeds]
        [--speed-runs runs/ARM_S1 ... --speed-minutes M [--refresh-speed]] [--name NAME --role TEXT]
        [--tracking-gain K --plume-avoidance LAMBDA --select-under CONDITION --selection-episodes N
         --screen-episodes M]

``--name NAME`` ships another policy beside ``d4pg`` (e.g. ``d4pg-lab``, the one trained for the lab):
``NAME.pt`` with its card ``NAME.json`` / ``NAME.md`` and figures in ``figures-NAME/``
(:class:`policies.shipping.model_card.ShippedFiles`); ``--role`` is the card title's words on what it is for.

``--tracking-gain K`` and ``--plume-avoidance LAMBDA`` ship a policy that flies with the controller's tracking
feedback and the twin allocation's plume avoidance (:class:`policies.registry.Flight`; the policy trained for
the lab flies with both): every figure below is flown that way (plume avoidance where the allocation runs),
the card's ``flight`` says so, and the playground flies the policy that way. ``--select-under CONDITION``
(e.g. ``spot-lab``) selects on ``--selection-episodes`` seeded starts under that condition (in the twin when
it has lab physics) in place of 1000 analytic ideal ones, and adds the twin's programme under it;
``--screen-episodes M`` ranks every snapshot on the first M of those starts to pick the single candidates
(the run's own evaluations are of the ideal model).

1. Selection: candidates are the ``--candidates`` snapshots with the best greedy
   evaluations in the run's ``eval.csv`` and weight averages of k consecutive snapshots
   (``--windows``, ending at each of the last ``--ends`` snapshots; a snapshot is taken at
   every evaluation, i.e. every 3 min). Each is
   evaluated on 1000 analytic episodes with :data:`SELECTION_SEED` (or as ``--select-under`` says) and
   on the laboratory programme (Table 4 x 5 trials and both perturbations) in both simulators. Candidates that
   miss the fewest runs of the programmes come first (every run captured first of all), then the best
   capture rate, then mean return (:func:`selection_rank`).
   The reported seeded figures use another seed, so they are not inflated by this choice (the
   programme's own results are, and the card says so).
2. Evaluation of the chosen actor (the figures of the model card): analytic, 1000 episodes,
   seed 0; the 200-episode analytic check the artifact test repeats; pymunk, 300 episodes,
   seed 0; the Table 4 and perturbation experiments in both simulators (figures under
   ``policies/trained/figures/`` for the pymunk twin, ``out/experiments/`` for both).
   Robustness: the analytic evaluation conditions of :mod:`sim.realism` (sensor noise, delay,
   target mass, wide spin), 1000 episodes each, seed 0; and in the twin each of the lab's
   imperfections alone and ``spot-lab``, ``--lab-episodes`` each, seed 0. Capture against each
   imperfection's strength (0 to 3x the lab's, analytic, :mod:`policies.evaluation.strength`, 300
   episodes a cell, seed 0) for the policy, ``d4pg`` and ``classical`` on the same starts. Comparison with the
   classical baseline and ``zero`` (:func:`policies.evaluation.comparison.compare`, seed 0).
3. Seeds and ablation: ``--seed-runs`` names the other runs of the same preset (different
   seeds); with the shipped run they give the per-seed table and the IQM with its 95 %
   interval (:func:`policies.reports.aggregate.aggregate`, what ``capturelab report`` prints). For
   every such run with an averaged actor, the ablation of that lever at the same budget: its
   final checkpoint's averaged and raw actors, 1000 analytic episodes each, seed 0.
   ``--lever-runs`` (runs of the preset and of its ablation arms, e.g. the trials of a
   ``capturelab sweep --set KEY=VALUE`` on the same seeds) with ``--lever-updates N``: every
   grid point among them with each run cut at N learner updates, the same budget for all
   (what ``capturelab report RUNS --out DIR --at-updates N`` prints).
   ``--refresh-seeds`` recomputes only this step into the card already shipped from ``--run``
   (the actor, its other figures and the card's notes stay), for seeds that finished later.
   ``--speed-runs`` with ``--speed-minutes M``: the learner's arms trained from scratch, every run
   cut at M minutes of wall time (the card's ``learning_speed``); ``--refresh-speed`` recomputes only
   that table into the card already shipped from ``--run``.
4. Writes ``d4pg.pt`` (actor state dict only), ``model_card.json`` and ``MODEL_CARD.md`` (or ``NAME``'s files), which
   :mod:`policies.shipping.model_card` renders from the JSON alone. The JSON starts with no ``notes`` and
   no ``learning_curve_figures``: add them to the JSON, then rerun ``python -m policies.shipping.model_card``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

from policies.cli import plume_avoidance_arg, tracking_gain_arg
from policies.d4pg.networks import Actor
from policies.evaluation.ablation import averaging_ablation
from policies.evaluation.comparison import POLICIES, compare
from policies.evaluation.evaluate import evaluate, pymunk_episodes, summarise
from policies.evaluation.experiments import run_experiments
from policies.evaluation.rollout import run_greedy_episodes
from policies.evaluation.strength import strength_table
from policies.registry import TRAINED_DIR, ActorPolicy, Flight, load_actor, load_policy
from policies.reports.aggregate import aggregate
from policies.shipping.model_card import DEFAULT_ROLE, SHIPPED_NAME, ShippedFiles
from policies.shipping.model_card import write as write_model_card
from sim.realism import LAB_IMPERFECTIONS, REALISM, Realism, get_realism

SELECTION_SEED = 777
REPORT_SEED = 0
GUARD_EPISODES = 200
STRENGTH_EPISODES = 300
"""Episodes per cell of the capture-against-strength tables (:mod:`policies.evaluation.strength`)."""
SIMS = ("analytic", "pymunk")
ROBUSTNESS = tuple(name for name, r in REALISM.items() if name != "ideal" and not r.twin_physics)
"""The evaluation conditions the analytic model can run (the lab physics ones need the twin)."""
LAB_CONDITIONS = (*LAB_IMPERFECTIONS, "spot-lab")
"""The lab's imperfections, each alone and all together, flown in the twin."""
PAPER = {
    "capture_rate": 29 / 35,
    "mean_return": 77.4,
    "post_capture_rate_deg_s": {"mean": -1.47, "std": 2.85},
    "source": "the 35 greedy test videos shipped with the original code, the last of its training",
}


def flown(condition: str, flight: Flight) -> Realism:
    """Named condition ``condition`` as ``flight`` flies it (:meth:`policies.registry.Flight.realism`)."""
    return flight.realism(get_realism(condition))


def log(msg: str) -> None:
    print(f"[ship {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def snapshots(run: Path) -> list[Path]:
    """The run's evaluation snapshots (one actor every evaluation), oldest first."""
    return sorted((run / "actors").glob("actor_*.pt"))


def average_actor(paths: list[Path]) -> Actor:
    """An actor whose weights are the mean of the given snapshots' weights."""
    actors = [load_actor(p) for p in paths]
    mean = {k: sum(a.state_dict()[k] for a in actors) / len(actors) for k in actors[0].state_dict()}
    out = load_actor(paths[0])
    out.load_state_dict(mean)
    return out


def candidates(
    run: Path, count: int, windows: tuple[int, ...], ends: int, rank: Callable[[Path], tuple] | None = None
) -> dict[str, list[Path]]:
    """Candidates as lists of snapshots to average: the ``count`` best single snapshots by the
    run's own greedy evaluations (or by ``rank(snapshot)``, higher first, over every snapshot), and
    the means of k consecutive snapshots for k in ``windows``, ending at each of the last ``ends`` snapshots."""
    snaps = snapshots(run)
    if rank is None:
        with open(run / "eval.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        rows.sort(key=lambda r: (float(r["capture_rate"]), float(r["mean_return"])), reverse=True)
        singles = [run / "actors" / f"actor_{int(r['updates']):08d}.pt" for r in rows[:count]]
    else:
        singles = sorted(snaps, key=rank, reverse=True)[:count]
    out = {p.stem: [p] for p in singles if p.is_file()}
    for end in range(len(snaps), max(len(snaps) - ends, 0), -1):
        for k in windows:
            if 1 < k <= end:
                out[f"mean of {k} snapshots {snaps[end - k].stem} .. {snaps[end - 1].stem}"] = snaps[end - k : end]
    return out


def selection_rank(row: dict) -> tuple[int, float, float]:
    """Sort key of a selection table row (higher is better): fewest runs of the programmes missed
    (``experiments_missed``), then capture rate, then mean return. A candidate that misses one run
    ranks above one that misses four, whatever their capture rates on the selection's starts."""
    return -len(row["experiments_missed"]), row["capture_rate"], row["mean_return"]


def select(
    run: Path,
    count: int,
    windows: tuple[int, ...],
    ends: int,
    flight: Flight = Flight(),
    under: str = "ideal",
    episodes: int = 1000,
    screen: int = 0,
) -> tuple[str, Actor, list[dict]]:
    """Evaluate every candidate, flown as ``flight``, on ``episodes`` starts of :data:`SELECTION_SEED`
    under condition ``under`` (analytic, or in the twin for a condition with lab physics) and on the
    laboratory programme (Table 4 x 5 trials and both perturbations) in both simulators, and in the
    twin under ``under`` when it is not ``ideal``; return the best (name, actor, table) by
    :func:`selection_rank`. With ``screen`` > 0 the single snapshots are the ``count`` best of all of
    them on the first ``screen`` of those starts, not the run's own evaluations."""
    condition = flown(under, flight)
    sim = "pymunk" if condition.twin_physics else "analytic"
    programmes = [(s, "ideal") for s in SIMS] + ([("pymunk", under)] if under != "ideal" else [])
    k = flight.tracking_gain

    def fly(policy, n: int) -> dict:
        if sim == "analytic":
            return summarise(run_greedy_episodes(policy, n, seed=SELECTION_SEED, realism=condition, tracking_gain=k))
        return summarise(pymunk_episodes(policy, n, SELECTION_SEED, realism=condition, tracking_gain=k))

    def screened(path: Path) -> tuple[float, float]:
        s = fly(ActorPolicy(load_actor(path), path.stem), screen)
        log(f"screen {path.stem}: capture {s['capture_rate']:.1%} return {s['mean_return']:.1f}")
        return s["capture_rate"], s["mean_return"]

    table, actors = [], {}
    for name, paths in candidates(run, count, windows, ends, functools.cache(screened) if screen else None).items():
        actors[name] = average_actor(paths)
        policy = ActorPolicy(actors[name], name)
        s = fly(policy, episodes)
        missed = [
            f"{in_sim} {e['name']}" + ("" if programme == "ideal" else f" under {programme}")
            for in_sim, programme in programmes
            for e in run_experiments(policy, in_sim, realism=flown(programme, flight), tracking_gain=k)
            if not e["captured"]
        ]
        table.append(
            {
                "candidate": name,
                "snapshots": [p.name for p in paths],
                "capture_rate": s["capture_rate"],
                "mean_return": s["mean_return"],
                "experiments_missed": missed,
            }
        )
        log(f"selection {name}: capture {s['capture_rate']:.1%} return {s['mean_return']:.1f}, missed {missed}")
    best = max(table, key=selection_rank)
    return best["candidate"], actors[best["candidate"]], table


def lab_robustness(policy: str, episodes: int, flight: Flight = Flight(), conditions=LAB_CONDITIONS) -> dict:
    """``policy`` in the twin under each of ``conditions`` (by name), flown as ``flight``: ``episodes``
    greedy episodes each from the seed-0 starts (the cells of ``bench/lab_realism.py table``)."""
    out = {}
    for name in conditions:
        out[name] = evaluate(
            policy, episodes, REPORT_SEED, "pymunk", realism=flown(name, flight), tracking_gain=flight.tracking_gain
        )
        log(f"pymunk {episodes} {policy} under {name}: capture {out[name]['capture_rate']:.1%}")
    return out


def seed_table(runs: list[Path], budget: tuple[str, float] | None = None) -> dict:
    """Per-seed final greedy capture rates and their IQM with its 95 % interval (no curves), of
    every grid point among ``runs``, each run cut at ``budget`` (:func:`policies.reports.aggregate.aggregate`)."""
    report = aggregate(runs, budget)
    return {
        "runs": [str(r) for r in runs],
        "budget": report["budget"],
        "short_of_budget": report["short_of_budget"],
        "interval": report["interval"],
        "points": [{k: v for k, v in p.items() if k != "curves"} for p in report["points"]],
    }


def seeds_and_ablations(runs: list[Path], lever_runs: list[Path], lever_updates: int | None) -> dict:
    """Step 3 for ``runs`` (the shipped run first): the card's ``seeds`` and ``ablations``, and
    with ``lever_runs`` its ``levers``: those runs cut at ``lever_updates`` learner updates."""
    rows = [averaging_ablation(run, log=log) for run in runs]
    out = {"seeds": seed_table(runs), "ablations": [row for row in rows if row is not None]}
    if lever_runs:
        out["levers"] = seed_table(lever_runs, ("updates", lever_updates))
    return out


def learning_speed(speed_runs: list[Path], minutes: float | None) -> dict:
    """The card's ``learning_speed``: ``speed_runs`` cut at ``minutes`` of wall time (empty without runs)."""
    return {"learning_speed": seed_table(speed_runs, ("minutes", minutes))} if speed_runs else {}


def refresh(files: ShippedFiles, run: Path, compute: Callable[[], dict]) -> int:
    """Replace the card shipped from ``run``'s sections with what ``compute()`` returns (called only
    once the card is found); everything else in the card stays. Exit status 2 when there is no card
    or it was shipped from another run."""
    if not files.card_json.is_file():
        print(f"ship: error: policy {files.name!r} has no card to refresh ({files.card_json})", file=sys.stderr)
        return 2
    card = json.loads(files.card_json.read_text())
    if Path(card["run"]).resolve() != run.resolve():
        print(f"ship: error: --run {run} is not the shipped card's run {card['run']}", file=sys.stderr)
        return 2
    sections = compute()
    card.update(sections)
    write_model_card(card)
    log(f"refreshed {', '.join(sections)} of {files.card_json.name} and {files.card_markdown.name}")
    return 0


def machine() -> str:
    with open("/proc/cpuinfo") as f:
        cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), platform.processor())
    return (
        f"{os.cpu_count()} CPU cores ({cpu}), {platform.system()} {platform.release()}, torch {torch.__version__} CPU"
    )


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m policies.shipping.ship``."""
    parser = argparse.ArgumentParser(description="choose, evaluate and ship a trained actor")
    parser.add_argument("--run", required=True)
    parser.add_argument("--name", default=SHIPPED_NAME, help=f"ship under this policy name (default {SHIPPED_NAME})")
    parser.add_argument(
        "--role", default=DEFAULT_ROLE, help="what the policy is for, in the card's title (a few words)"
    )
    parser.add_argument(
        "--tracking-gain",
        type=tracking_gain_arg,
        default=0.0,
        help="the controller's tracking feedback k in [0, 1] that the policy flies with (default 0: the paper's)",
    )
    parser.add_argument(
        "--plume-avoidance",
        type=plume_avoidance_arg,
        default=0.0,
        help="the twin allocation's plume-avoidance weight lambda the policy flies with (default 0: off)",
    )
    parser.add_argument(
        "--select-under",
        choices=sorted(REALISM),
        default="ideal",
        help="the condition the candidates are selected under (default ideal; e.g. spot-lab for the lab's policy)",
    )
    parser.add_argument(
        "--selection-episodes", type=int, default=1000, help="seeded starts per candidate in the selection"
    )
    parser.add_argument(
        "--screen-episodes",
        type=int,
        default=0,
        help="rank every snapshot on this many of the selection's starts to pick the single candidates "
        "(default 0: by the run's own evaluations)",
    )
    parser.add_argument("--candidates", type=int, default=4)
    parser.add_argument("--pymunk-episodes", type=int, default=300)
    parser.add_argument("--lab-episodes", type=int, default=100, help="twin episodes per lab imperfection")
    parser.add_argument("--seed-runs", nargs="*", default=[], help="other seeds' run folders of the same preset")
    parser.add_argument(
        "--lever-runs",
        nargs="*",
        default=[],
        help="runs of the preset and of its ablation arms (same seeds), compared at --lever-updates",
    )
    parser.add_argument("--lever-updates", type=int, default=None, help="the learner updates the levers are cut at")
    parser.add_argument(
        "--speed-runs",
        nargs="*",
        default=[],
        help="runs of the learner's arms from scratch, compared at --speed-minutes",
    )
    parser.add_argument("--speed-minutes", type=float, default=None, help="the wall time the speed runs are cut at")
    parser.add_argument(
        "--refresh-speed", action="store_true", help="only recompute the shipped card's learning-speed table"
    )
    parser.add_argument("--windows", default="3,4,5,6,7,8", help="snapshot-average sizes to try")
    parser.add_argument("--ends", type=int, default=3, help="averages end at each of the last N snapshots")
    parser.add_argument(
        "--refresh-seeds",
        action="store_true",
        help="only recompute the shipped card's per-seed table and ablations (step 3)",
    )
    return parser


def evaluate_shipped(
    files: ShippedFiles, pymunk_episodes: int, lab_episodes: int, flight: Flight = Flight(), under: str = "ideal"
) -> tuple[dict, dict]:
    """Step 2 on the shipped weights of ``files.name``, flown as ``flight``: the card's ``evaluation``
    section and its learned-vs-classical ``comparison``; for a policy selected under a lab condition
    ``under``, also the programme in the twin under it (``lab_experiments``) and every peer under it
    (``lab_peers``)."""
    name, k = files.name, flight.tracking_gain
    analytic = evaluate(name, 1000, REPORT_SEED, "analytic", tracking_gain=k)
    log(f"analytic 1000: capture {analytic['capture_rate']:.1%}")
    guard = evaluate(name, GUARD_EPISODES, REPORT_SEED, "analytic", tracking_gain=k)
    experiments = {}
    for sim in SIMS:
        figures = files.figures if sim == "pymunk" else Path("out") / "experiments" / name
        experiments[sim] = run_experiments(load_policy(name), sim, figures, log, tracking_gain=k)
        for e in experiments[sim]:
            if "figure" in e:
                e["figure"] = str(Path(e["figure"]).relative_to(TRAINED_DIR)) if sim == "pymunk" else e["figure"]
    pymunk = evaluate(name, pymunk_episodes, REPORT_SEED, "pymunk", log, tracking_gain=k)
    log(f"pymunk {pymunk_episodes}: capture {pymunk['capture_rate']:.1%}")
    robustness = {}
    for condition in ROBUSTNESS:
        robustness[condition] = evaluate(name, 1000, REPORT_SEED, "analytic", realism=condition, tracking_gain=k)
        log(f"analytic 1000 under {condition}: capture {robustness[condition]['capture_rate']:.1%}")
    evaluation = {
        "analytic": analytic,
        "analytic_guard": {"episodes": GUARD_EPISODES, "seed": REPORT_SEED, "capture_rate": guard["capture_rate"]},
        "pymunk": pymunk,
        "experiments": experiments,
        "robustness": robustness,
        "lab_realism": lab_robustness(name, lab_episodes, flight),
    }
    peers = (name, *(p for p in POLICIES if p != name))  # the shipped one first, then d4pg and the baselines
    if under != "ideal":
        runs = run_experiments(load_policy(name), "pymunk", log=log, realism=flown(under, flight), tracking_gain=k)
        evaluation["lab_experiments"] = {"realism": under, "runs": runs}
        evaluation["lab_peers"] = {
            "realism": under,
            "rows": {p: lab_robustness(p, pymunk_episodes, flight, (under,))[under] for p in peers if p != "zero"},
        }
    evaluation["strength"] = {
        p: strength_table(load_policy(p), STRENGTH_EPISODES, REPORT_SEED, tracking_gain=k, log=log)
        for p in peers
        if p != "zero"
    }
    return evaluation, compare(peers, log=log, tracking_gain=k)


def training_record(run: Path, table: list[dict], chosen: str) -> dict:
    """The card's ``training`` section: the run's greedy evaluation at the chosen actor's last
    snapshot and the whole run's totals."""
    checkpoint = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    chosen_snapshots = next(r["snapshots"] for r in table if r["candidate"] == chosen)
    last_step = int(chosen_snapshots[-1].split("_")[-1].split(".")[0])
    with open(run / "eval.csv", newline="") as f:
        at_choice = next((r for r in csv.DictReader(f) if int(r["updates"]) == last_step), None)
    return {
        "at_last_chosen_snapshot": at_choice,
        "whole_run": {
            "wall_time_s": checkpoint["wall_time"],
            "env_steps": checkpoint["env_steps"],
            "updates": checkpoint["learner"]["updates"],
            "episodes": checkpoint["episodes"],
        },
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m policies.shipping.ship`` with ``argv`` (default: the process's arguments); a bad
    command line exits with status 2 naming the bad value, nothing written."""
    cli = parser()
    args = cli.parse_args(argv)
    if args.selection_episodes < 1:
        cli.error(f"--selection-episodes must be >= 1, got {args.selection_episodes}")
    if args.screen_episodes < 0:
        cli.error(f"--screen-episodes must be >= 0, got {args.screen_episodes}")
    if args.lever_runs and (args.lever_updates is None or args.lever_updates < 1):
        cli.error(f"--lever-runs needs --lever-updates N with N >= 1, got {args.lever_updates}")
    speed_minutes = args.speed_minutes
    if args.speed_runs and (speed_minutes is None or not math.isfinite(speed_minutes) or speed_minutes <= 0):
        cli.error(f"--speed-runs needs --speed-minutes M with M > 0, got {speed_minutes}")
    if args.refresh_speed and not args.speed_runs:
        cli.error("--refresh-speed needs --speed-runs")
    try:
        files = ShippedFiles.checked(args.name)
    except ValueError as exc:
        cli.error(str(exc))
    run = Path(args.run)
    seed_runs, lever_runs = [Path(r) for r in args.seed_runs], [Path(r) for r in args.lever_runs]
    torch.set_num_threads(1)
    speed_runs = [Path(r) for r in args.speed_runs]
    if args.refresh_speed:
        return refresh(files, run, lambda: learning_speed(speed_runs, speed_minutes))
    if args.refresh_seeds:
        return refresh(files, run, lambda: seeds_and_ablations([run, *seed_runs], lever_runs, args.lever_updates))

    windows = tuple(int(k) for k in args.windows.split(","))
    flight = Flight(args.tracking_gain, args.plume_avoidance)
    under, episodes = args.select_under, args.selection_episodes
    chosen, actor, table = select(
        run, args.candidates, windows, args.ends, flight, under, episodes, args.screen_episodes
    )
    log(f"chosen {chosen}")
    TRAINED_DIR.mkdir(exist_ok=True)
    torch.save(actor.state_dict(), files.weights)
    evaluation, comparison = evaluate_shipped(files, args.pymunk_episodes, args.lab_episodes, flight, under)
    config = json.loads((run / "config.json").read_text())
    card = {
        "policy": files.name,
        "weights": files.weights.name,
        **({} if args.role == DEFAULT_ROLE else {"role": args.role}),
        "preset": config["preset"],
        "seed": config["seed"],
        "run": str(run),
        "chosen_actor": chosen,
        "chosen_snapshots": next(r["snapshots"] for r in table if r["candidate"] == chosen),
        "training": training_record(run, table, chosen),
        "machine": machine(),
        **({} if flight == Flight() else {"flight": dataclasses.asdict(flight)}),
        "selection": {
            "seed": SELECTION_SEED,
            "episodes": episodes,
            "realism": under,
            **({"screen_episodes": args.screen_episodes} if args.screen_episodes else {}),
            "candidates": table,
        },
        "evaluation": evaluation,
        "comparison": comparison,
        **seeds_and_ablations([run, *seed_runs], lever_runs, args.lever_updates),
        **learning_speed(speed_runs, speed_minutes),
        "paper": PAPER,
        "learning_curve_figures": [],
        "notes": [],
    }
    write_model_card(card)
    log(f"wrote {files.weights.name}, {files.card_json.name} and {files.card_markdown.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
