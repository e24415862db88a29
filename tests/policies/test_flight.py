"""How a shipped policy flies (``policies.registry.Flight``): the card's entry, its checks, and the
conditions it flies (plume avoidance only where the twin's thruster allocation runs, the name kept)."""

import pytest

from policies.registry import Flight, flight
from sim.realism import REALISM, configured_realism, get_realism


def test_a_card_without_a_flight_flies_the_papers_controller():
    assert Flight.of_card({"policy": "x"}, "x.json") == Flight() == Flight(0.0, 0.0)
    assert flight("classical") == Flight()  # no card at all
    assert flight("d4pg") == Flight()  # the shipped d4pg's card names none


def test_a_cards_flight_is_read_and_checked():
    assert Flight.of_card({"flight": {"tracking_gain": 0.5, "plume_avoidance": 1.5}}, "a.json") == Flight(0.5, 1.5)
    bad = (
        ({"tracking_gain": 2.0}, "tracking_gain"),
        ({"tracking_gain": "fast"}, "fast"),
        ({"plume_avoidance": -1.0}, "plume_avoidance"),
        ({"plume_avoidance": float("nan")}, "plume_avoidance"),
        ({"thrust": 1.0}, "thrust"),
        ([0.5, 1.5], r"\[0.5, 1.5\]"),
    )
    for entry, named in bad:
        with pytest.raises(ValueError, match=f"model card lab.json has a bad flight entry.*{named}"):
            Flight.of_card({"flight": entry}, "lab.json")


def test_plume_avoidance_flies_only_where_the_allocation_runs_and_keeps_the_conditions_name():
    how = Flight(0.5, 1.5)
    for name, condition in REALISM.items():
        flown = how.realism(condition)
        assert flown.name == name and flown.description == condition.description
        assert flown.plume_avoidance == (1.5 if condition.thrusters_used else 0.0), name
        others = {k: v for k, v in flown.settings().items() if k != "plume_avoidance"}
        assert others == {k: v for k, v in condition.settings().items() if k != "plume_avoidance"}
    assert how.realism(get_realism("ideal")) is REALISM["ideal"]


def test_a_named_condition_keeps_its_name_with_plume_avoidance_but_not_with_another_imperfection():
    spot = configured_realism(REALISM["ideal"], "spot-lab", {"plume_avoidance": 1.5})
    assert (spot.name, spot.plume_avoidance) == ("spot-lab", 1.5)
    back = configured_realism(spot, None, {"plume_avoidance": 0.0})
    assert back is REALISM["spot-lab"]
    assert configured_realism(spot, None, {"bearing_drag_rate": 0.0}).name == "custom"
