"""The run-log helpers: a training run's CSV logs read back, cut at a budget, and its figures written.

A run folder (``runs/NAME``) holds ``episodes.csv``, ``eval.csv`` and ``critic_loss.csv`` (written by
:mod:`policies.training.trainer`); the report and the sweep aggregate read them through this module.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a CSV as float arrays (empty cells -> NaN; text columns kept as str)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} holds no rows")
    cols = {}
    for key in rows[0]:
        raw = [r[key] for r in rows]
        try:
            cols[key] = np.array([float(x) if x != "" else np.nan for x in raw])
        except ValueError:
            cols[key] = np.array(raw)
    return cols


def minutes_to(evals: dict, capture_rate: float) -> float | None:
    """Wall time [min] of a run's first greedy evaluation at or above ``capture_rate`` (None: never)."""
    reached = np.flatnonzero(evals["capture_rate"] >= capture_rate)
    return float(evals["wall_time"][reached[0]]) / 60 if len(reached) else None


BUDGETS = {"minutes": ("wall_time", 60.0), "updates": ("updates", 1.0)}
"""Budget kinds: the eval.csv column each cuts and the column's units per budget unit."""
END_SLACK = {"minutes": 1.0, "updates": 1e-6}
"""How far past a budget [the column's units] an evaluation still counts as within it: a run trained
for ``--minutes M`` stops at the first training iteration past M (a fraction of a second) and makes its
last evaluation there, which belongs to the M minutes."""


def within_budget(evals: dict, budget: tuple[str, float] | None, where: str) -> dict:
    """``evals`` (eval.csv columns) without the rows past ``budget`` (``("minutes" | "updates",
    amount)``; None: all rows). ValueError naming ``where`` when no evaluation is within it."""
    if budget is None:
        return evals
    kind, amount = budget
    column, scale = BUDGETS[kind]
    keep = evals[column] <= amount * scale + END_SLACK[kind]
    if not keep.any():
        raise ValueError(f"{where} has no evaluation within {amount:g} {kind}")
    return {key: values[keep] for key, values in evals.items()}


def check_budget(budget) -> tuple[str, float] | None:
    """``budget`` if it is None or ``(kind, amount)`` with a known kind and amount > 0, else ValueError."""
    if budget is None:
        return None
    kind, amount = budget
    if kind not in BUDGETS or not (isinstance(amount, (int, float)) and math.isfinite(amount) and amount > 0):
        raise ValueError(f"a budget is {list(BUDGETS)} and an amount > 0, got {kind!r} {amount!r}")
    return kind, float(amount)


def save_figure(fig, path: Path, plt) -> Path:
    """Write ``fig`` as a PNG at ``path`` and close it."""
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
