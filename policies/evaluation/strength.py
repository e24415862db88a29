"""Capture against the strength of each lab imperfection, in the analytic model.

Each imperfection of :class:`sim.randomisation.Randomisation` is applied alone at a fixed factor f
on the laboratory's value (``fixed=True``: every episode at exactly f; f = 1 is the lab, 0 the ideal
model), and all of them at once at the same f. Every cell flies the same seeded Table 3 starts, so
policies and strengths differ only in what is measured (``bench/imperfection_strength.py`` prints the
table, the model card holds it).

The delay is ``round(f x 1)`` guidance steps, so f = 0.5 rounds to none (Python rounds half to
even) and the row's 0.5 column is the ideal model's. A cell an imperfection does not reach is None:
joint friction goes up to f = 3, where the smoothed Coulomb term reaches RK4's stability bound
(:data:`sim.randomisation.MAX_FRICTION_FACTOR`), and plumes up to f = 2 (an efficiency of 1); in the
``all`` row an imperfection stays at the largest it accepts.
"""

from __future__ import annotations

import numpy as np

from policies.base import Policy
from policies.evaluation.rollout import run_greedy_episodes
from sim.randomisation import FACTORS, Randomisation

STRENGTHS = (0.5, 1.0, 2.0, 3.0)
"""The factors on the lab's values beside 0 (the ideal model)."""
ROWS = (*FACTORS, "all")
"""One row per imperfection, then all of them at once."""


def accepted(name: str, strength: float) -> bool:
    """Whether ``name`` may be set to ``strength`` (each imperfection has a largest accepted factor)."""
    try:
        Randomisation(fixed=True, **{name: strength})
    except ValueError:
        return False
    return True


def condition(name: str, strength: float, strengths=STRENGTHS) -> Randomisation | None:
    """One imperfection (or ``all`` of them) at ``strength`` times the lab's value, in every episode;
    None when that imperfection does not go so far. In ``all`` such an imperfection stays at the
    largest of ``strengths`` it accepts (plumes at 2: an efficiency of 1)."""
    if name != "all":
        return Randomisation(fixed=True, **{name: strength}) if accepted(name, strength) else None
    factors = {}
    for f in FACTORS:
        factors[f] = max([s for s in [0.0, *strengths] if s <= strength and accepted(f, s)])
    return Randomisation(fixed=True, **factors)


def strength_table(
    policy: Policy, episodes: int, seed: int = 0, strengths=STRENGTHS, tracking_gain: float = 0.0, log=None
) -> dict:
    """``policy``'s capture rate in every cell: ``{"episodes", "seed", "strengths" (0 first), "capture":
    {row: [rate or None per strength]}, "all_post_capture_abs_deg_s": [mean |post-capture spin| of the
    captures of the ``all`` row, per strength, or None]}``."""

    def fly(randomisation: Randomisation):
        return run_greedy_episodes(
            policy, episodes, seed=seed, randomisation=randomisation, tracking_gain=tracking_gain
        )

    ideal = fly(Randomisation())
    capture, spins = {}, []
    for row in ROWS:
        cells = [float(ideal.captured.mean())]
        if row == "all":
            spins.append(_mean_abs_spin(ideal))
        for s in strengths:
            randomisation = condition(row, s, strengths)
            if randomisation is None:
                cells.append(None)
                continue
            res = fly(randomisation)
            cells.append(float(res.captured.mean()))
            if row == "all":
                spins.append(_mean_abs_spin(res))
        capture[row] = cells
        if log:
            log(f"strength {row}: " + " ".join("-" if c is None else f"{100 * c:.1f}" for c in cells))
    return {
        "episodes": episodes,
        "seed": seed,
        "strengths": [0.0, *strengths],
        "capture": capture,
        "all_post_capture_abs_deg_s": spins,
    }


def _mean_abs_spin(res) -> float | None:
    spin = np.degrees(np.abs(res.post_capture_rate[res.captured]))
    return float(spin.mean()) if len(spin) else None
