"""Capture against each imperfection's strength (:mod:`policies.evaluation.strength`): every cell is
the capture rate of the same seeded starts under that condition, and the cells an imperfection does
not reach stay empty."""

import json
import math

import pytest

from policies.evaluation.rollout import run_greedy_episodes
from policies.evaluation.strength import ROWS, condition, strength_table
from policies.registry import load_policy
from policies.shipping.model_card import CARD_JSON, render
from sim.randomisation import FACTORS, Randomisation


@pytest.mark.slow  # 11 cells of full episodes
def test_each_cell_is_the_capture_rate_of_the_same_starts_under_its_condition():
    policy = load_policy("classical")
    table = strength_table(policy, 12, seed=5, strengths=(3.0,))
    assert table["strengths"] == [0.0, 3.0] and list(table["capture"]) == list(ROWS)
    ideal = run_greedy_episodes(policy, 12, seed=5).captured.mean()
    friction = run_greedy_episodes(policy, 12, seed=5, randomisation=Randomisation(fixed=True, joint_friction=3.0))
    assert all(cells[0] == ideal for cells in table["capture"].values())
    assert table["capture"]["joint_friction"][1] == friction.captured.mean()  # friction goes up to 3, RK4's bound
    assert table["capture"]["plume"][1] is None  # an efficiency above 1
    assert len(table["all_post_capture_abs_deg_s"]) == 2
    assert all(s is None or (math.isfinite(s) and s >= 0) for s in table["all_post_capture_abs_deg_s"])


def test_all_at_once_keeps_each_imperfection_at_its_largest_accepted_strength():
    everything = condition("all", 3.0, (0.5, 1.0, 2.0, 3.0))
    assert everything.plume == 2.0
    assert all(getattr(everything, f) == 3.0 for f in FACTORS if f != "plume")
    assert condition("plume", 3.0) is None and condition("joint_friction", 3.5) is None
    assert condition("sensor_noise", 0.5).sensor_noise == 0.5


@pytest.mark.slow  # 22 cells of full episodes
def test_the_card_shows_each_policys_cell_side_by_side():
    tables = {n: strength_table(load_policy(n), 4, seed=2, strengths=(1.0,)) for n in ("classical", "zero")}
    card = json.loads(CARD_JSON.read_text())
    card["evaluation"]["strength"] = tables
    text = render(card)
    assert "## Capture against each imperfection's strength" in text and "`classical` / `zero`" in text
    friction = tables["classical"]["capture"]["joint_friction"][1]
    assert f"| joint friction | {100 * tables['classical']['capture']['joint_friction'][0]:.1f} / 0.0 | " in text
    assert f"{100 * friction:.1f} / 0.0 |" in text
