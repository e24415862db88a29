"""Registers ``capturelab train``, ``evaluate`` and ``report`` (see :mod:`app.cli`)."""

from __future__ import annotations

import argparse

from sim.realism import REALISM

from .presets import PRESETS


def _positive(kind):
    def parse(text):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def _train(args) -> int:
    from .train import main

    return main(args)


def _evaluate(args) -> int:
    from .evaluate import main

    return main(args)


def _report(args) -> int:
    from .report import main

    return main(args)


def register(subparsers) -> None:
    train = subparsers.add_parser("train", help="train D4PG guidance on the analytic env")
    train.add_argument("--preset", choices=sorted(PRESETS), default="fast")
    train.add_argument("--minutes", type=_positive(float), required=True, help="total training wall time of the run")
    train.add_argument("--out", required=True, help="run folder, e.g. runs/NAME")
    train.add_argument("--resume", action="store_true", help="continue the run in --out")
    train.add_argument("--seed", type=int, default=0)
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
    train.set_defaults(func=_train)

    ev = subparsers.add_parser("evaluate", help="greedy evaluation of a policy")
    ev.add_argument("--policy", default="d4pg", help="d4pg, zero, random, or a .pt actor/checkpoint path")
    ev.add_argument("--episodes", type=_positive(int), default=1000)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--sim", choices=("analytic", "pymunk"), default="analytic")
    ev.add_argument(
        "--realism",
        choices=sorted(REALISM),
        default="nominal",
        help="evaluation condition of the analytic model: sensor noise, actuation delay, target mass, wide spin",
    )
    ev.add_argument("--json", action="store_true", help="print one JSON object alone on stdout")
    ev.add_argument("--experiments", action="store_true", help="also run Table 4 ICs and the perturbation runs")
    ev.add_argument("--figures", default=None, help="folder for the experiments' PNGs (default out/experiments)")
    ev.set_defaults(func=_evaluate)

    rep = subparsers.add_parser("report", help="learning-curve figures of a run (Fig. 3a/3b/3c)")
    rep.add_argument("run", help="run folder")
    rep.set_defaults(func=_report)
