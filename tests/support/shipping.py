"""Run the ship command (``python -m policies.shipping.ship``) in this process."""

from __future__ import annotations

from policies.shipping import ship


def ship_exit(argv: list[str], capsys) -> int:
    """The exit status of the ship command with ``argv``: a refused command line (argparse exits 2)
    or ``main``'s return; what it printed stays in ``capsys`` for the caller to read."""
    try:
        return ship.main(argv)
    except SystemExit as exc:
        return int(exc.code)
