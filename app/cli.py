"""The ``capturelab`` command line.

Subcommands are registered by the layer that owns them: :mod:`policies.cli` adds ``train``,
``sweep``, ``evaluate`` and ``report``; :mod:`app.commands.serve` adds ``serve``;
:mod:`app.commands.render` adds ``render``.
"""

from __future__ import annotations

import argparse
import sys

import policies.cli
from app.commands import render, serve

SUBCOMMANDS = (policies.cli, serve, render)
"""Modules exposing ``register(subparsers)``; each parser sets ``func(args) -> int``."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="capturelab",
        description="Learned spacecraft robotic capture: train, evaluate and explore in the browser.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
