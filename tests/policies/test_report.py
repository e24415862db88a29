"""``capturelab report`` over several separately trained run folders: seeds grouped by preset."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
import torch
from support.shipping import ship_exit

from app.cli import main
from policies.d4pg.presets import get_preset
from policies.evaluation.ablation import ABLATION_SEED
from policies.evaluation.evaluate import evaluate
from policies.reports.aggregate import iqm
from policies.shipping.model_card import CARD_JSON, render
from policies.shipping.ship import learning_speed, seed_table
from policies.training.trainer import EVAL_COLUMNS, Trainer


def _run(folder, preset, seed, captures, minutes_per_eval=3.0, actors=0):
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"preset": preset, "seed": seed, "threads": 1, "actors": actors}))
    with open(folder / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EVAL_COLUMNS)
        for i, c in enumerate(captures):
            row = dict.fromkeys(EVAL_COLUMNS, 0.0)
            row.update(
                episodes=100 * i,
                env_steps=1000 * (i + 1),
                updates=500 * (i + 1),
                wall_time=60 * minutes_per_eval * (i + 1),
            )
            row.update(capture_rate=c, mean_return=100 * c)
            w.writerow([row[k] for k in EVAL_COLUMNS])
    return folder


def test_several_runs_are_grouped_by_preset_and_changed_fields(tmp_path, capsys):
    v2 = get_preset("v2").as_dict()
    finals = [0.90, 0.95, 0.80, 0.99]
    runs = [_run(tmp_path / f"v2_s{i}", v2, i, [0.1, 0.5, f]) for i, f in enumerate(finals, 1)]
    ablation = _run(tmp_path / "no_avg", {**v2, "actor_average_tau": 0.0}, 1, [0.2, 0.6, 0.7])
    on_ray = _run(tmp_path / "ray_s1", v2, 1, [0.3, 0.6, 0.85], actors=1)  # same preset, a Ray worker collecting

    assert main(["report", *map(str, runs), str(ablation), str(on_ray), "--out", str(tmp_path / "agg")]) == 0
    out = capsys.readouterr().out
    assert "preset=v2, actor_average_tau=0.0: seed 1: 70.0%" in out
    assert "preset=v2, actors=1: seed 1: 85.0%" in out
    assert (tmp_path / "agg" / "sweep_final_capture.png").stat().st_size > 0
    report = json.loads((tmp_path / "agg" / "sweep_report.json").read_text())
    points = {p["label"]: p for p in report["points"]}
    assert set(points) == {"preset=v2", "preset=v2, actor_average_tau=0.0", "preset=v2, actors=1"}
    main_point = points["preset=v2"]
    assert main_point["final_capture_rate"] == {str(i): f for i, f in enumerate(finals, 1)}
    assert main_point["iqm"] == pytest.approx(float(iqm(finals)))
    lo, hi = main_point["iqm_ci95"]
    assert min(finals) <= lo <= main_point["iqm"] <= hi <= max(finals)
    assert main_point["minutes_to_95"] == {"1": None, "2": 9.0, "3": None, "4": 9.0}
    assert main_point["updates"]["1"] == 1500


def test_several_runs_need_an_output_folder_and_real_runs(tmp_path, capsys):
    run = _run(tmp_path / "a", get_preset("v2").as_dict(), 1, [0.5])
    assert main(["report", str(run), str(run)]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["report", str(run), str(tmp_path / "nothing"), "--out", str(tmp_path / "agg")]) == 2
    assert "nothing is not a training run" in capsys.readouterr().err
    assert not (tmp_path / "agg").exists()


def test_a_budget_cuts_every_run_before_aggregating(tmp_path, capsys):
    v2 = get_preset("v2").as_dict()
    long_runs = [_run(tmp_path / f"v2_s{i}", v2, i, [0.1, 0.5, 0.8, f]) for i, f in enumerate([0.9, 0.97], 1)]
    ablation = _run(tmp_path / "no_avg", {**v2, "actor_average_tau": 0.0}, 1, [0.2, 0.6])
    agg = tmp_path / "agg"

    assert main(["report", *map(str, long_runs), str(ablation), "--out", str(agg), "--at-minutes", "6"]) == 0
    out = capsys.readouterr().out
    assert "each run cut at 6 minutes of training" in out and "short of the budget" not in out
    points = {p["label"]: p for p in json.loads((agg / "sweep_report.json").read_text())["points"]}
    assert points["preset=v2"]["final_capture_rate"] == {"1": 0.5, "2": 0.5}
    assert points["preset=v2"]["updates"] == {"1": 1000, "2": 1000}
    assert points["preset=v2, actor_average_tau=0.0"]["final_capture_rate"] == {"1": 0.6}

    assert main(["report", *map(str, long_runs), str(ablation), "--out", str(agg), "--at-updates", "1500"]) == 0
    out = capsys.readouterr().out
    report = json.loads((agg / "sweep_report.json").read_text())
    assert report["budget"] == {"kind": "updates", "amount": 1500.0}
    assert report["short_of_budget"] == [str(ablation)] and str(ablation) in out
    assert {p["label"]: p for p in report["points"]}["preset=v2"]["final_capture_rate"] == {"1": 0.8, "2": 0.8}


def test_the_evaluation_a_run_makes_at_the_end_of_its_minutes_is_within_them(tmp_path, capsys):
    """A run trained for --minutes M stops at its first iteration past M and evaluates there."""
    v2 = get_preset("v2").as_dict()
    runs = [_run(tmp_path / f"v2_s{i}", v2, i, [0.1, 0.4, 0.9], minutes_per_eval=3.0005) for i in (1, 2)]
    assert main(["report", *map(str, runs), "--out", str(tmp_path / "agg"), "--at-minutes", "6"]) == 0
    points = json.loads((tmp_path / "agg" / "sweep_report.json").read_text())["points"]
    assert points[0]["final_capture_rate"] == {"1": 0.4, "2": 0.4}


def test_a_bad_budget_is_refused_naming_it(tmp_path, capsys):
    runs = [_run(tmp_path / f"r{i}", get_preset("v2").as_dict(), i, [0.5, 0.6]) for i in (1, 2)]
    agg = str(tmp_path / "agg")
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(SystemExit) as exit_:
            main(["report", *map(str, runs), "--out", agg, "--at-minutes", bad])
        assert (
            exit_.value.code == 2 and f"--at-minutes: must be a finite number > 0, got {bad}" in capsys.readouterr().err
        )
    assert main(["report", *map(str, runs), "--out", agg, "--at-minutes", "1"]) == 2
    assert "no evaluation within 1 minutes" in capsys.readouterr().err
    assert main(["report", *map(str, runs), "--out", agg, "--at-minutes", "3", "--at-updates", "5"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["report", str(runs[0]), "--at-minutes", "3"]) == 2
    assert "aggregate" in capsys.readouterr().err
    assert not (tmp_path / "agg").exists()


def test_the_model_card_shows_the_levers_cut_at_the_same_updates(tmp_path):
    v2 = get_preset("v2").as_dict()
    seeds = [_run(tmp_path / f"v2_s{i}", v2, i, [0.1, 0.5, 0.8, f]) for i, f in ((2, 0.9), (3, 0.97))]
    arm = [_run(tmp_path / f"abl_s{i}", {**v2, "collision_penalty": 0.0}, i, [0.2, 0.6]) for i in (2, 3)]
    card = json.loads(CARD_JSON.read_text())
    card["levers"] = seed_table([*seeds, *arm], ("updates", 1000))

    text = " ".join(render(card).split())  # the prose is wrapped
    assert "## Ablation: the preset's levers at equal budget" in text
    assert "--at-updates 1000` prints it." in text
    assert "| preset=v2 | 3 | 50.0 % | 50.0 % | 1,000 |" in text
    assert "| preset=v2, collision_penalty=0.0 | 2 | 60.0 % | 60.0 % | 1,000 |" in text
    assert "IQM of the final capture rate, preset=v2, collision_penalty=0.0, 2 seeds: 60.0 %" in text
    card["levers"] = seed_table([*seeds, *arm], ("updates", 1500))
    assert f"short of the budget: {arm[0]}, {arm[1]}." in " ".join(render(card).split())


def test_the_model_card_shows_the_learning_speed_arms_at_equal_wall_time(tmp_path):
    v2 = {**get_preset("v2").as_dict(), "bf16": False}
    base = [_run(tmp_path / f"base_s{i}", v2, i, [0.1, 0.3, f], 3.0005) for i, f in ((1, 0.2), (2, 0.4))]
    crossq = {**v2, "critic_norm": "batch_renorm", "target_networks": False}
    arm = [_run(tmp_path / f"crossq_s{i}", crossq, i, [0.2, 0.5, 0.6], 3.0005) for i in (1, 2)]
    card = json.loads(CARD_JSON.read_text())
    card.update(learning_speed([*base, *arm], 6.0))

    text = " ".join(render(card).split())
    assert "## Learning speed: the learner's arms at equal wall time" in text
    assert "every run cut at 6 minutes of wall time" in text and "--at-minutes 6` prints it." in text
    assert "| preset=v2, bf16=False | 2 | 30.0 % |" in text
    label = "preset=v2, bf16=False, critic_norm=batch_renorm, target_networks=False"
    assert f"| {label} | 1 | 50.0 % |" in text and f"IQM of the final capture rate, {label}, 2 seeds: 50.0 %" in text


def test_learning_speed_runs_need_their_minutes_and_refresh_only_the_shipped_runs_card(tmp_path, capsys):
    card = CARD_JSON.read_bytes()
    command = ["--run", str(tmp_path), "--refresh-speed"]
    for budget, says in (([], "got None"), (["--speed-minutes", "0"], "got 0.0"), (["--speed-minutes", "nan"], "nan")):
        assert ship_exit([*command, "--speed-runs", str(tmp_path), *budget], capsys) == 2
        err = capsys.readouterr().err
        assert "--speed-runs needs --speed-minutes" in err and says in err
    assert ship_exit(command, capsys) == 2 and "--refresh-speed needs --speed-runs" in capsys.readouterr().err
    assert ship_exit([*command, "--speed-runs", str(tmp_path), "--speed-minutes", "30"], capsys) == 2
    assert "is not the shipped card's run" in capsys.readouterr().err
    assert CARD_JSON.read_bytes() == card


def _checkpoint(folder, preset_name, scratch):
    """A real trainer checkpoint in ``folder`` whose online actor has moved off its average."""
    trainer = Trainer(
        get_preset(preset_name).with_changes(bf16=False, replay_capacity=1000), scratch, threads=1, progress=False
    )
    with torch.no_grad():
        for p in trainer.learner.actor.parameters():
            p.add_(0.05 * torch.randn_like(p))
    trainer.checkpoint()
    shutil.copy(scratch / "checkpoint.pt", folder / "checkpoint.pt")


@pytest.mark.slow
def test_the_averaging_ablation_flies_both_actors_of_each_final_checkpoint(tmp_path, capsys):
    runs = [_run(tmp_path / f"v2_s{i}", get_preset("v2").as_dict(), i, [0.4, 0.6]) for i in (1, 2)]
    plain = _run(tmp_path / "fast_s1", get_preset("fast").as_dict(), 1, [0.5])
    for i, run in enumerate([*runs, plain]):
        _checkpoint(run, "fast" if run == plain else "v2", tmp_path / f"scratch{i}")
    agg = tmp_path / "agg"
    assert main(["report", *map(str, runs), str(plain), "--out", str(agg), "--averaging-ablation", "12"]) == 0
    assert "averaged-actor ablation" in capsys.readouterr().out
    ablation = json.loads((agg / "averaging_ablation.json").read_text())
    assert ablation["episodes"] == 12 and [r["run"] for r in ablation["runs"]] == list(map(str, runs))
    for row, run in zip(ablation["runs"], runs, strict=True):
        # the averaged actor is what the checkpoint flies as a policy (the run's own evaluations)
        flown = evaluate(str(run / "checkpoint.pt"), 12, ABLATION_SEED, "analytic")
        assert row["averaged"]["mean_return"] == pytest.approx(flown["mean_return"])
        assert row["raw"]["mean_return"] != row["averaged"]["mean_return"]

    assert main(["report", *map(str, runs), "--out", str(agg), "--averaging-ablation", "0"]) == 2
    assert "at least 1 episode, got 0" in capsys.readouterr().err


def test_the_model_card_shows_the_start_bearing_bins_of_an_evaluation_that_has_them():
    card = json.loads(CARD_JSON.read_text())
    card["evaluation"]["analytic"].pop("capture_rate_by_start_bearing", None)
    assert "start bearing [deg]" not in render(card)
    summary = evaluate("classical", 40, 0, "analytic")
    card["evaluation"]["analytic"]["capture_rate_by_start_bearing"] = summary["capture_rate_by_start_bearing"]
    lines = render(card).splitlines()
    row = next(i for i, line in enumerate(lines) if line.startswith("| start bearing [deg] |"))
    assert lines[row].count("|") == 10 and "-180..-135" in lines[row] and "+135..+180" in lines[row]
    rates = lines[row + 2]
    assert rates.startswith("| capture |") and rates.count("%") == sum(
        b["capture_rate"] is not None for b in summary["capture_rate_by_start_bearing"]
    )
