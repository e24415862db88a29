"""Registers ``capturelab train``, ``sweep``, ``evaluate`` and ``report`` (see :mod:`app.cli`)."""

from __future__ import annotations

import argparse
import math

from policies.d4pg.presets import PRESETS
from sim.controller import check_tracking_gain
from sim.realism import MAX_PLUME_AVOIDANCE, MAX_TARGET_SPIN_HALF_RANGE, REALISM, Realism


def _positive(kind):
    def parse(text):
        value = kind(text)
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
        return value

    return parse


def _non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text}")
    return value


def tracking_gain_arg(text):
    """The controller's tracking gain from the command line: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text!r}") from None
    try:
        return check_tracking_gain(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (from {text!r})") from None


def plume_avoidance_arg(text):
    """The allocation's plume-avoidance weight from the command line (the rule of ``Realism``)."""
    try:
        value = float(text)
        Realism("check", "", plume_avoidance=value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"plume avoidance must be a number in [0, {MAX_PLUME_AVOIDANCE:g}], got {text!r}"
        ) from None
    return value


def _spin_range(text):
    """The half range of the target-spin draw from the command line [deg/s] (the rule of ``Realism``)."""
    try:
        value = float(text)
        Realism("check", "", target_spin_half_range=math.radians(value))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"spin range must be a number of deg/s in [0, {math.degrees(MAX_TARGET_SPIN_HALF_RANGE):g}], got {text!r}"
        ) from None
    return value


TRACKING_GAIN_HELP = (
    "the controller's tracking feedback k in [0, 1] (docs/realism.md, 'The controller's tracking feedback'); "
    "0 is the original feed-forward controller"
)


def _train(args) -> int:
    from policies.training.trainer import main

    return main(args)


def _sweep(args) -> int:
    from policies.training.sweep import main

    return main(args)


def _evaluate(args) -> int:
    from policies.evaluation.evaluate import main

    return main(args)


def _report(args) -> int:
    from policies.reports.report import main

    return main(args)


def register(subparsers) -> None:
    """Add ``train``, ``sweep``, ``evaluate`` and ``report`` to the ``capturelab`` command line."""
    for add in (_add_train, _add_sweep, _add_evaluate, _add_report):
        add(subparsers)


def _add_train(subparsers) -> None:
    train = subparsers.add_parser("train", help="train D4PG guidance on the analytic env")
    train.add_argument("--preset", choices=sorted(PRESETS), default="fast")
    train.add_argument("--minutes", type=_positive(float), required=True, help="total training wall time of the run")
    train.add_argument("--out", required=True, help="run folder, e.g. runs/NAME")
    train.add_argument("--resume", action="store_true", help="continue the run in --out")
    train.add_argument(
        "--init-from",
        default=None,
        metavar="RUN",
        help="start a new run from the learner, env-step count and replay of the run folder RUN (a curriculum stage)",
    )
    train.add_argument(
        "--init-actor",
        default=None,
        metavar="WEIGHTS",
        help="start a new run from a trained actor's weights file (fresh critic and replay; "
        "meant with a preset whose critic warms up first, e.g. v3-tune)",
    )
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one preset field for this run (e.g. anchor_alpha=1.0; the fields capturelab sweep --set takes)",
    )
    train.add_argument("--threads", type=_positive(int), default=2, help="torch threads")
    train.add_argument(
        "--collision-penalty",
        type=float,
        default=None,
        help="training-only collision penalty [reward] (default: the preset's; returns stay unshaped)",
    )
    train.add_argument(
        "--eval-episodes", type=_positive(int), default=None, help="greedy evaluation episodes (default: the preset's)"
    )
    train.add_argument(
        "--tracking-gain",
        type=tracking_gain_arg,
        default=None,
        help=TRACKING_GAIN_HELP + " (default: the preset's tracking_gain; training and its evaluations fly it)",
    )
    train.add_argument(
        "--actors",
        type=_non_negative_int,
        default=0,
        help="rollout workers as Ray actors (0: in this process, no Ray)",
    )
    train.add_argument(
        "--ray",
        default=None,
        metavar="auto|HOST:PORT",
        help="join this Ray cluster (default: start Ray locally on 127.0.0.1)",
    )
    train.set_defaults(func=_train)


def _add_sweep(subparsers) -> None:
    sweep = subparsers.add_parser("sweep", help="train one run per seed (x grid point) as parallel Ray trials")
    sweep.add_argument("--preset", choices=sorted(PRESETS), default=None, help="(default: fast)")
    sweep.add_argument("--seeds", default=None, help="comma-separated integer seeds, e.g. 1,2,3")
    sweep.add_argument("--minutes", type=_positive(float), default=None, help="training wall time of each trial")
    sweep.add_argument("--out", required=True, help="sweep folder, e.g. runs/NAME")
    sweep.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="grid over a preset field (repeatable; trials = seeds x every combination)",
    )
    sweep.add_argument("--threads", type=_positive(int), default=None, help="CPUs (torch threads) per trial (1)")
    sweep.add_argument("--actors", type=_non_negative_int, default=None, help="Ray rollout workers per trial (0)")
    sweep.add_argument("--eval-episodes", type=_positive(int), default=None, help="(default: the preset's)")
    sweep.add_argument("--resume", action="store_true", help="continue every unfinished trial of --out")
    sweep.add_argument("--ray", default=None, metavar="auto|HOST:PORT", help="join this Ray cluster")
    sweep.set_defaults(func=_sweep)


def _add_evaluate(subparsers) -> None:
    ev = subparsers.add_parser("evaluate", help="greedy evaluation of a policy")
    ev.add_argument("--policy", default="d4pg", help="d4pg, classical, zero, random, or a .pt actor/checkpoint path")
    ev.add_argument("--episodes", type=_positive(int), default=1000)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--sim", choices=("analytic", "pymunk"), default="analytic")
    ev.add_argument(
        "--realism",
        choices=sorted(REALISM),
        default="ideal",
        help="evaluation condition (sim/realism.py, docs/realism.md): sensor noise, delay, target mass, wide spin "
        "in either sim; thrusters, pressure drop, plume, slope, bearing drag, joint friction, centre-of-mass "
        "offsets and spot-lab (all of the lab's) in the pymunk twin",
    )
    ev.add_argument(
        "--tracking-gain", type=tracking_gain_arg, default=0.0, help=TRACKING_GAIN_HELP + ", in either sim (default 0)"
    )
    ev.add_argument(
        "--plume-avoidance",
        type=plume_avoidance_arg,
        default=0.0,
        help=f"the twin's thruster allocation weighs against the jets whose cone can meet the target, with this "
        f"weight lambda in [0, {MAX_PLUME_AVOIDANCE:g}] (docs/realism.md, 'Plume avoidance'; default 0: off)",
    )
    ev.add_argument(
        "--spin-range",
        type=_spin_range,
        default=None,
        metavar="DEG_S",
        help="draw the target's spin over +/-DEG_S deg/s in place of the condition's (e.g. 2 for a target that "
        f"hardly turns; at most {math.degrees(MAX_TARGET_SPIN_HALF_RANGE):g}; default: the condition's, +/-10 "
        "but for wide_spin)",
    )
    ev.add_argument("--json", action="store_true", help="print one JSON object alone on stdout")
    ev.add_argument("--experiments", action="store_true", help="also run Table 4 ICs and the perturbation runs")
    ev.add_argument("--figures", default=None, help="folder for the experiments' PNGs (default out/experiments)")
    ev.set_defaults(func=_evaluate)


def _add_report(subparsers) -> None:
    rep = subparsers.add_parser(
        "report",
        help="learning-curve figures of a run (Fig. 3a/3b/3c), or the aggregate of a sweep or of several runs",
    )
    rep.add_argument("run", nargs="+", help="run folder or sweep folder; several run folders: their aggregate")
    rep.add_argument("--out", default=None, help="folder for the aggregate of several run folders")
    rep.add_argument(
        "--at-minutes",
        type=_positive(float),
        default=None,
        help="aggregate: cut every run at this much training wall time",
    )
    rep.add_argument(
        "--at-updates", type=_positive(int), default=None, help="aggregate: cut every run at this many updates"
    )
    rep.add_argument(
        "--averaging-ablation",
        type=int,
        default=None,
        metavar="EPISODES",
        help="also fly each run's final averaged and raw actors on EPISODES seeded analytic starts (1000 in the card)",
    )
    rep.set_defaults(func=_report)
