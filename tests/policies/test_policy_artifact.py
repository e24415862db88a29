"""The shipped policy guards itself against its model card (runs whenever the artifact is
shipped; it is, so this never skips)."""

import json
import subprocess
import sys

import pytest

from policies.evaluation.evaluate import evaluate
from policies.evaluation.experiments import TwinEpisode, jittered, run_episode
from policies.registry import TRAINED_DIR, available_policies, load_policy
from policies.shipping.model_card import CARD_MARKDOWN, render

CARD = json.loads((TRAINED_DIR / "model_card.json").read_text())


def test_card_describes_the_shipped_weights():
    assert "d4pg" in available_policies()
    assert (TRAINED_DIR / CARD["weights"]).stat().st_size < 5_000_000
    for key in ("preset", "seed", "machine", "training", "evaluation"):
        assert key in CARD


def test_markdown_card_is_exactly_the_rendering_of_the_json():
    """MODEL_CARD.md holds nothing that model_card.json does not: rerunning the renderer loses no word."""
    assert CARD_MARKDOWN.read_text(encoding="utf-8") == render(CARD)
    assert "## Notes" in CARD_MARKDOWN.read_text(encoding="utf-8")


def test_analytic_capture_rate_matches_the_card():
    """200 seeded analytic episodes: within 5 points of the card's figure for the same draw."""
    guard = CARD["evaluation"]["analytic_guard"]
    summary = evaluate("d4pg", guard["episodes"], guard["seed"], "analytic")
    assert abs(summary["capture_rate"] - guard["capture_rate"]) <= 0.05, (summary["capture_rate"], guard)
    assert abs(summary["capture_rate"] - CARD["evaluation"]["analytic"]["capture_rate"]) <= 0.10


def test_table4_ic1_pymunk_outcome_matches_the_card():
    stated = next(e for e in CARD["evaluation"]["experiments"]["pymunk"] if e["name"] == "ic1_trial0")
    run = run_episode(TwinEpisode(), load_policy("d4pg"), jittered("ic1", 0), "ic1_trial0", "ic1", 0)
    assert run.outcome == stated["outcome"]
    if run.captured:
        assert abs(run.capture_time_s - stated["capture_time_s"]) <= 1.0


@pytest.mark.slow
def test_refreshing_the_seeds_of_the_card_from_another_run_is_refused(tmp_path):
    card = (TRAINED_DIR / "model_card.json").read_bytes()
    done = subprocess.run(
        [sys.executable, "-m", "policies.shipping.ship", "--run", str(tmp_path), "--refresh-seeds"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "is not the shipped card's run" in done.stderr and str(tmp_path) in done.stderr
    assert (TRAINED_DIR / "model_card.json").read_bytes() == card


@pytest.mark.slow
def test_levers_without_their_budget_are_refused(tmp_path):
    card = (TRAINED_DIR / "model_card.json").read_bytes()
    command = [sys.executable, "-m", "policies.shipping.ship", "--run", str(tmp_path), "--refresh-seeds"]
    for budget in ([], ["--lever-updates", "0"]):
        done = subprocess.run([*command, "--lever-runs", str(tmp_path), *budget], capture_output=True, text=True)
        assert done.returncode == 2 and "--lever-runs needs --lever-updates" in done.stderr
    assert (TRAINED_DIR / "model_card.json").read_bytes() == card
