"""``--tracking-gain`` on ``capturelab evaluate`` and ``train`` (policies/cli.py): it reaches the
controller of both simulators and the preset, off is the default, and bad values are refused naming them;
``--spin-range`` on ``evaluate``: the target's spin drawn over it in both simulators, bad values refused."""

from __future__ import annotations

import json

import pytest

import sim.env
import sim.twin.world
from app.cli import build_parser
from app.cli import main as capturelab
from policies.d4pg.presets import get_preset
from policies.training import trainer
from sim.controller import TrackingController


class Built(Exception):
    """Raised once the controller is built: the gain has arrived, no episode needs to fly."""


@pytest.fixture
def gains(monkeypatch):
    """The tracking gains of every controller built, analytic and twin (each build then stops the command)."""
    built = {"analytic": [], "pymunk": []}

    def recording(kind):
        class Recording(TrackingController):
            def __init__(self, n, gain=0.0, *args, **kwargs):
                super().__init__(n, gain, *args, **kwargs)
                built[kind].append(self.gain)
                raise Built

        return Recording

    monkeypatch.setattr(sim.env, "TrackingController", recording("analytic"))
    monkeypatch.setattr(sim.twin.world, "TrackingController", recording("pymunk"))
    return built


@pytest.mark.parametrize("sim_name", ["analytic", "pymunk"])
def test_evaluate_flies_the_tracking_gain_in_either_sim(sim_name, gains):
    base = ["evaluate", "--policy", "zero", "--episodes", "1", "--sim", sim_name]
    for flag, expected in (([], 0.0), (["--tracking-gain", "0.25"], 0.25), (["--tracking-gain", "1"], 1.0)):
        with pytest.raises(Built):
            capturelab(base + flag)
        assert gains[sim_name][-1] == expected
    from policies.evaluation.experiments import run_experiments

    with pytest.raises(Built):
        run_experiments(None, sim_name, tracking_gain=0.5)  # what --experiments runs with the flag's gain
    assert gains[sim_name][-1] == 0.5


def test_the_summary_names_a_gain_that_is_on():
    from policies.evaluation.evaluate import evaluate

    assert "tracking_gain" not in evaluate("zero", 1, 0, "analytic")
    assert evaluate("zero", 1, 0, "analytic", tracking_gain=0.25)["tracking_gain"] == 0.25


@pytest.mark.parametrize("command", ["evaluate", "train"])
@pytest.mark.parametrize("bad", ["-0.1", "nan", "inf", "1.5", "fast", "0.5x"])
def test_bad_tracking_gains_are_refused_naming_the_value(command, bad, capsys):
    extra = ["--minutes", "1", "--out", "unused"] if command == "train" else []
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args([command, *extra, "--tracking-gain", bad])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--tracking-gain" in err and repr(bad) in err


def test_train_puts_the_tracking_gain_in_the_preset_and_a_resume_keeps_its_own(tmp_path, monkeypatch, capsys):
    seen = []

    class Stop(trainer.Trainer):
        def __init__(self, preset, *args, **kwargs):
            seen.append(preset)
            raise ValueError("stopped before training")

    monkeypatch.setattr(trainer, "Trainer", Stop)
    out = tmp_path / "run"
    train = ["train", "--preset", "v3", "--minutes", "1", "--out", str(out)]
    assert capturelab(train) == 2 and seen[-1] == get_preset("v3")
    assert seen[-1].tracking_gain == 0.0 and seen[-1].env_kwargs()["tracking_gain"] == 0.0
    assert capturelab(train + ["--tracking-gain", "0.2"]) == 2
    assert seen[-1] == get_preset("v3").with_changes(tracking_gain=0.2)
    assert seen[-1].env_kwargs()["tracking_gain"] == 0.2
    out.mkdir()
    old = get_preset("v3").as_dict()
    old.pop("tracking_gain")  # a run folder written before the field
    (out / "config.json").write_text(json.dumps({"preset": old, "seed": 1, "threads": 1, "actors": 0}))
    capsys.readouterr()
    assert capturelab(train + ["--resume", "--tracking-gain", "0.2"]) == 2
    assert "--tracking-gain 0.2 differs from the resumed run's tracking_gain 0" in capsys.readouterr().err
    calls = len(seen)
    assert capturelab(train + ["--resume", "--tracking-gain", "0"]) == 2 and len(seen) == calls + 1


@pytest.mark.parametrize("sim_name, episodes", [("analytic", 40), ("pymunk", 3)])
def test_evaluate_draws_the_spin_over_the_spin_range_in_either_sim(sim_name, episodes, capsys):
    import math

    from policies.evaluation.evaluate import pymunk_episodes, with_spin_range
    from policies.evaluation.rollout import run_greedy_episodes
    from policies.registry import load_policy
    from sim.realism import get_realism

    condition = with_spin_range(get_realism("ideal"), 2.0)
    assert condition.target_spin_half_range == pytest.approx(math.radians(2.0))
    if sim_name == "analytic":
        res = run_greedy_episodes(load_policy("zero"), episodes, seed=4, realism=condition)
    else:
        res = pymunk_episodes(load_policy("zero"), episodes, 4, realism=condition)
    assert res.target_spin.std() > 0 and abs(res.target_spin).max() <= math.radians(2.0)
    base = ["evaluate", "--policy", "zero", "--episodes", str(episodes), "--sim", sim_name, "--json"]
    assert capturelab(base + ["--spin-range", "2"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["realism"] == "ideal, spin +/-2 deg/s"
    assert [b["spin_deg_s"] for b in summary["capture_rate_by_spin_bin"]] == [[-2.0, 0.0], [0.0, 2.0]]
    assert sum(b["episodes"] for b in summary["capture_rate_by_spin_bin"]) == episodes


@pytest.mark.parametrize("bad", ["-1", "31", "nan", "inf", "slow"])
def test_bad_spin_ranges_are_refused_naming_the_value(bad, capsys):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["evaluate", "--spin-range", bad])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--spin-range" in err and repr(bad) in err
