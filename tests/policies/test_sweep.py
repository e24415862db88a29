"""``capturelab sweep`` on a real local Ray instance (started by the command, on 127.0.0.1): two
seeds as parallel trials, resumable as a whole, and ``capturelab report`` aggregating them (median
learning curves with bootstrap bands, per-seed final capture rates, IQM with its interval)."""

from __future__ import annotations

import csv
import json

import pytest

ray = pytest.importorskip("ray")
pytestmark = [pytest.mark.ray, pytest.mark.slow]  # a real Ray instance, and training

from app.cli import main  # noqa: E402
from policies.training.raycluster import connect  # noqa: E402


def _last_eval(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))[-1]


@pytest.fixture
def local_ray():
    """Ray started locally (on 127.0.0.1) the way the commands start it; they reuse it."""
    _, started = connect(None, num_cpus=2)
    assert started
    yield
    ray.shutdown()


def test_two_seed_sweep_is_aggregated_and_resumable(tmp_path, capsys, local_ray):
    out = tmp_path / "sweep"
    args = ["sweep", "--preset", "paper", "--seeds", "1,2", "--minutes", "0.1", "--out", str(out)]
    assert main([*args, "--eval-episodes", "8"]) == 0
    definition = json.loads((out / "sweep.json").read_text())
    assert [t["dir"] for t in definition["trials"]] == ["trials/seed1", "trials/seed2"]
    for seed in (1, 2):
        trial = out / "trials" / f"seed{seed}"
        assert (trial / "checkpoint.pt").is_file() and (trial / "eval.csv").is_file()
        assert json.loads((trial / "config.json").read_text())["seed"] == seed
        assert json.loads((trial / "result.json").read_text())["wall_time_s"] >= 6.0
    capsys.readouterr()

    # Resuming a finished sweep runs nothing; a longer --minutes continues every trial.
    assert main(["sweep", "--out", str(out), "--resume"]) == 0
    assert "2 trials (2 already finished)" in capsys.readouterr().err
    assert main(["sweep", "--out", str(out), "--resume", "--minutes", "0.13"]) == 0
    for seed in (1, 2):
        assert json.loads((out / "trials" / f"seed{seed}" / "result.json").read_text())["wall_time_s"] >= 7.8

    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "seed 1:" in printed and "IQM" in printed
    for name in ("sweep_capture_vs_wall_time.png", "sweep_capture_vs_env_steps.png", "sweep_final_capture.png"):
        assert (out / name).stat().st_size > 5_000, name
    report = json.loads((out / "sweep_report.json").read_text())
    (point,) = report["points"]
    finals = {s: float(_last_eval(out / "trials" / f"seed{s}" / "eval.csv")["capture_rate"]) for s in (1, 2)}
    assert point["final_capture_rate"] == {"1": finals[1], "2": finals[2]}
    low, high = point["iqm_ci95"]
    assert min(finals.values()) <= low <= point["iqm"] <= high <= max(finals.values())
    assert point["iqm"] == pytest.approx(sum(finals.values()) / 2)  # IQM of two runs: their mean
    curve = point["curves"]["wall_time"]
    assert len(curve["x"]) == len(curve["median"]) == len(curve["low"]) == 100
