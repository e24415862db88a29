"""The ship step's order of candidates (``policies.shipping.ship.selection_rank``): the runs of the
laboratory programmes a candidate misses count before its capture rate on the selection's starts."""

from __future__ import annotations

from policies.shipping.ship import selection_rank


def _row(name, capture, ret, missed):
    return {"candidate": name, "capture_rate": capture, "mean_return": ret, "experiments_missed": missed}


def test_fewer_missed_runs_outrank_a_higher_capture_rate():
    rows = [
        _row("four missed", 0.97, 106.2, ["analytic ic1_trial0", "analytic ic1_trial1", "analytic ic1_trial4", "x"]),
        _row("two missed", 0.97, 103.7, ["analytic ic1_trial3", "analytic stop_and_turn"]),
        _row("one missed", 0.95, 101.5, ["analytic stop_and_turn"]),
    ]
    assert max(rows, key=selection_rank)["candidate"] == "one missed"
    assert [r["candidate"] for r in sorted(rows, key=selection_rank, reverse=True)] == [
        "one missed",
        "two missed",
        "four missed",
    ]


def test_a_candidate_that_misses_nothing_comes_first_then_capture_then_return():
    rows = [
        _row("missed one, best capture", 0.99, 120.0, ["pymunk push"]),
        _row("clean, lower capture", 0.95, 110.0, []),
        _row("clean, best capture, less return", 0.96, 100.0, []),
        _row("clean, best capture, more return", 0.96, 101.0, []),
    ]
    assert max(rows, key=selection_rank)["candidate"] == "clean, best capture, more return"
    ordered = [r["candidate"] for r in sorted(rows, key=selection_rank, reverse=True)]
    assert ordered[-1] == "missed one, best capture"
