"""Each shipped policy guards itself against its model card: ``d4pg`` (always shipped, so this
never skips) and every policy shipped beside it with ``ship --name`` (its ``NAME.json``), each flown
as its card says (``policies.registry.flight``)."""

import json

import pytest
from support.shipping import ship_exit

from policies.evaluation.evaluate import evaluate
from policies.evaluation.experiments import TwinEpisode, jittered, run_episode
from policies.registry import TRAINED_DIR, available_policies, flight, load_policy
from policies.shipping.model_card import CARD_JSON, NAME_PATTERN, SHIPPED_NAME, ShippedFiles, render
from sim.realism import get_realism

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
    summary = evaluate(name, guard["episodes"], guard["seed"], "analytic", tracking_gain=flight(name).tracking_gain)
    assert abs(summary["capture_rate"] - guard["capture_rate"]) <= 0.05, (summary["capture_rate"], guard)
    assert abs(summary["capture_rate"] - card["evaluation"]["analytic"]["capture_rate"]) <= 0.10


@pytest.mark.parametrize("name", SHIPPED)
def test_table4_ic1_pymunk_outcome_matches_the_card(name):
    stated = next(e for e in card_of(name)["evaluation"]["experiments"]["pymunk"] if e["name"] == "ic1_trial0")
    episode = TwinEpisode(tracking_gain=flight(name).tracking_gain)
    run = run_episode(episode, load_policy(name), jittered("ic1", 0), "ic1_trial0", "ic1", 0)
    assert run.outcome == stated["outcome"]
    if run.captured:
        assert abs(run.capture_time_s - stated["capture_time_s"]) <= 1.0


LAB_SELECTED = [name for name in SHIPPED if "lab_experiments" in card_of(name)["evaluation"]]
"""The shipped policies selected under a lab condition, whose cards have the programme under it."""


def test_a_policy_for_the_lab_ships_with_its_flight_and_its_programme_under_the_lab():
    assert LAB_SELECTED, "no shipped policy was selected under a lab condition"
    for name in LAB_SELECTED:
        card = card_of(name)
        assert (
            flight(name) != flight("d4pg")
            and card["selection"]["realism"] == card["evaluation"]["lab_experiments"]["realism"]
        )


@pytest.mark.parametrize("name", LAB_SELECTED)
def test_table4_ic1_under_the_lab_condition_matches_the_card(name):
    """The programme's first run under the card's lab condition, flown as the card says, in the twin."""
    programme = card_of(name)["evaluation"]["lab_experiments"]
    stated = next(e for e in programme["runs"] if e["name"] == "ic1_trial0")
    how = flight(name)
    episode = TwinEpisode(
        realism=how.realism(get_realism(programme["realism"])), seed=0, tracking_gain=how.tracking_gain
    )
    run = run_episode(episode, load_policy(name), jittered("ic1", 0), "ic1_trial0", "ic1", 0)
    assert run.outcome == stated["outcome"]
    if run.captured:
        assert abs(run.capture_time_s - stated["capture_time_s"]) <= 1.0


def test_refreshing_the_seeds_of_the_card_from_another_run_is_refused(tmp_path, capsys):
    card = CARD_JSON.read_bytes()
    assert ship_exit(["--run", str(tmp_path), "--refresh-seeds"], capsys) == 2
    err = capsys.readouterr().err
    assert "is not the shipped card's run" in err and str(tmp_path) in err
    assert CARD_JSON.read_bytes() == card


def test_levers_without_their_budget_are_refused(tmp_path, capsys):
    card = CARD_JSON.read_bytes()
    command = ["--run", str(tmp_path), "--refresh-seeds"]
    for budget in ([], ["--lever-updates", "0"]):
        assert ship_exit([*command, "--lever-runs", str(tmp_path), *budget], capsys) == 2
        assert "--lever-runs needs --lever-updates" in capsys.readouterr().err
    assert CARD_JSON.read_bytes() == card


def test_a_policy_cannot_ship_under_a_baselines_name_or_a_bad_one(tmp_path, capsys):
    for name, says in (("classical", "built-in"), ("zero", "built-in"), ("manual", "built-in"), ("../x", "lower-case")):
        assert ship_exit(["--run", str(tmp_path), "--name", name], capsys) == 2
        err = capsys.readouterr().err
        assert says in err and repr(name) in err, err
    for flags, says in (
        (["--tracking-gain", "2"], "--tracking-gain"),
        (["--plume-avoidance", "-1"], "--plume-avoidance"),
        (["--select-under", "moon"], "--select-under"),
        (["--selection-episodes", "0"], "--selection-episodes must be >= 1, got 0"),
        (["--screen-episodes", "-3"], "--screen-episodes must be >= 0, got -3"),
    ):
        assert ship_exit(["--run", str(tmp_path), *flags], capsys) == 2
        assert says in capsys.readouterr().err, flags
    assert ShippedFiles("d4pg-lab").card_markdown == TRAINED_DIR / "d4pg-lab.md"
    assert ShippedFiles("d4pg").card_markdown.name == "MODEL_CARD.md"
