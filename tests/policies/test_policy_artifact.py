"""Each shipped policy guards itself against its model card: ``d4pg`` (always shipped, so this
never skips) and every policy shipped beside it with ``ship --name`` (its ``NAME.json``)."""

import json
import subprocess
import sys

import pytest

from policies.evaluation.evaluate import evaluate
from policies.evaluation.experiments import TwinEpisode, jittered, run_episode
from policies.registry import TRAINED_DIR, available_policies, load_policy
from policies.shipping.model_card import CARD_JSON, NAME_PATTERN, SHIPPED_NAME, ShippedFiles, render

CARD = json.loads(CARD_JSON.read_text())
SHIPPED = [SHIPPED_NAME] + sorted(
    p.stem
    for p in TRAINED_DIR.glob("*.json")
    if NAME_PATTERN.fullmatch(p.stem) and (TRAINED_DIR / f"{p.stem}.pt").is_file()
)
"""Every shipped policy with a card."""


def card_of(name: str) -> dict:
    return json.loads(ShippedFiles(name).card_json.read_text())


@pytest.mark.parametrize("name", SHIPPED)
def test_card_describes_the_shipped_weights(name):
    card = card_of(name)
    assert name in available_policies() and card["policy"] == name
    assert (TRAINED_DIR / card["weights"]) == ShippedFiles(name).weights
    assert ShippedFiles(name).weights.stat().st_size < 5_000_000
    for key in ("preset", "seed", "machine", "training", "evaluation"):
        assert key in card


@pytest.mark.parametrize("name", SHIPPED)
def test_markdown_card_is_exactly_the_rendering_of_the_json(name):
    """The Markdown card holds nothing that its JSON does not: rerunning the renderer loses no word."""
    markdown = ShippedFiles(name).card_markdown.read_text(encoding="utf-8")
    assert markdown == render(card_of(name))
    assert "## Notes" in markdown


@pytest.mark.parametrize("name", SHIPPED)
def test_analytic_capture_rate_matches_the_card(name):
    """200 seeded analytic episodes: within 5 points of the card's figure for the same draw."""
    card = card_of(name)
    guard = card["evaluation"]["analytic_guard"]
    summary = evaluate(name, guard["episodes"], guard["seed"], "analytic")
    assert abs(summary["capture_rate"] - guard["capture_rate"]) <= 0.05, (summary["capture_rate"], guard)
    assert abs(summary["capture_rate"] - card["evaluation"]["analytic"]["capture_rate"]) <= 0.10


@pytest.mark.parametrize("name", SHIPPED)
def test_table4_ic1_pymunk_outcome_matches_the_card(name):
    stated = next(e for e in card_of(name)["evaluation"]["experiments"]["pymunk"] if e["name"] == "ic1_trial0")
    run = run_episode(TwinEpisode(), load_policy(name), jittered("ic1", 0), "ic1_trial0", "ic1", 0)
    assert run.outcome == stated["outcome"]
    if run.captured:
        assert abs(run.capture_time_s - stated["capture_time_s"]) <= 1.0


@pytest.mark.slow
def test_refreshing_the_seeds_of_the_card_from_another_run_is_refused(tmp_path):
    card = CARD_JSON.read_bytes()
    done = subprocess.run(
        [sys.executable, "-m", "policies.shipping.ship", "--run", str(tmp_path), "--refresh-seeds"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "is not the shipped card's run" in done.stderr and str(tmp_path) in done.stderr
    assert CARD_JSON.read_bytes() == card


@pytest.mark.slow
def test_levers_without_their_budget_are_refused(tmp_path):
    card = CARD_JSON.read_bytes()
    command = [sys.executable, "-m", "policies.shipping.ship", "--run", str(tmp_path), "--refresh-seeds"]
    for budget in ([], ["--lever-updates", "0"]):
        done = subprocess.run([*command, "--lever-runs", str(tmp_path), *budget], capture_output=True, text=True)
        assert done.returncode == 2 and "--lever-runs needs --lever-updates" in done.stderr
    assert CARD_JSON.read_bytes() == card


def test_a_policy_cannot_ship_under_a_baselines_name_or_a_bad_one(tmp_path):
    for name, says in (("classical", "built-in"), ("zero", "built-in"), ("manual", "built-in"), ("../x", "lower-case")):
        done = subprocess.run(
            [sys.executable, "-m", "policies.shipping.ship", "--run", str(tmp_path), "--name", name],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and says in done.stderr and repr(name) in done.stderr, done.stderr
    assert ShippedFiles("d4pg-lab").card_markdown == TRAINED_DIR / "d4pg-lab.md"
    assert ShippedFiles("d4pg").card_markdown.name == "MODEL_CARD.md"
