"""What the panel's three plots show, defined once for the live plots and for a replay: the
columns of each plot from a control step's record, and a replay's columns with a cursor.

Plots (:data:`PLOTS`): ``rates`` (angular rates [deg/s]: the target, the chaser base and the
combined h/I), ``momentum`` (angular momentum about the combined centre of mass [N m s]) and
``distance`` (end-effector to docking port [m], with the capture radius). Each has an x column
``t`` [s] first and a ``cursor`` column last: NaN in the live plots; in a replay, a vertical
line at the instant shown (two samples at that time spanning the plotted values).
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P

PLOTS = {
    "rates": ("t", "target", "chaser", "combined", "cursor"),
    "momentum": ("t", "chaser", "target", "total", "cursor"),
    "distance": ("t", "distance", "capture", "cursor"),
}
"""Each plot's columns, in the order its uPlot series are declared."""


def _deg(x: float | None) -> float:
    return math.nan if x is None else math.degrees(x)


def plot_values(record: dict) -> dict[str, dict[str, float]]:
    """Each plot's values of one control step's record (:class:`app.session.telemetry.StepRecord`), cursor left out."""
    t = record["time"]
    return {
        "rates": {
            "t": t,
            "target": _deg(record["qd_t"]),
            "chaser": _deg(record["qd_c"]),
            "combined": _deg(record["post_capture_rate"]),
        },
        "momentum": {"t": t, "chaser": record["h_chaser"], "target": record["h_target"], "total": record["h_total"]},
        "distance": {"t": t, "distance": record["docking_distance"], "capture": P.DOCKING_RADIUS},
    }


def plot_columns(records: list[dict]) -> dict[str, tuple[np.ndarray, ...]]:
    """Each plot's columns (K,) over ``records`` (one per control step, oldest first), cursor all NaN."""
    rows = [plot_values(r) for r in records]
    return {
        name: tuple(
            np.array([math.nan if c == "cursor" else _number(row[name][c]) for row in rows], dtype=float)
            for c in columns
        )
        for name, columns in PLOTS.items()
    }


def _number(x) -> float:
    return math.nan if x is None else float(x)


def with_cursor(columns: tuple[np.ndarray, ...], t: float) -> tuple[np.ndarray, ...]:
    """``columns`` (x first, cursor last, each (K,)) with the cursor drawn at time ``t`` [s]
    (clamped to the x range): two samples at ``t`` are inserted, where the other series take
    their interpolated value and the cursor runs from their lowest to their highest value.
    Returns columns of length K + 2."""
    x, *series, _ = columns
    if len(x) == 0:
        return columns
    t = min(max(float(t), float(x[0])), float(x[-1]))
    i = int(np.searchsorted(x, t, side="right"))
    values = [np.interp(t, x, y) for y in series]
    finite = np.concatenate([y[np.isfinite(y)] for y in series]) if series else np.zeros(0)
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if high - low < 1e-9:
        low, high = low - 0.5, high + 0.5
    cursor = np.full(len(x) + 2, math.nan)
    cursor[i : i + 2] = (low, high)
    return (
        np.insert(x, i, (t, t)),
        *(np.insert(y, i, (v, v)) for y, v in zip(series, values, strict=True)),
        cursor,
    )
