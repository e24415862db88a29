"""``capturelab train`` end to end (in-process worker): a tiny real run writes a resumable
checkpoint and metrics, and ``--resume`` continues it, dropping log rows written after the
checkpoint (as a killed run leaves them) so that nothing is counted twice."""

import csv
import hashlib
import json
import signal
import subprocess
import sys
import time

import pytest
import torch
from support.run_checks import check_bookkeeping
from support.run_checks import rows as _rows

from app.cli import main
from policies.d4pg.presets import get_preset
from policies.registry import SHIPPED_WEIGHTS, load_policy
from policies.training.trainer import EPISODE_COLUMNS


@pytest.mark.slow  # trains
def test_tiny_run_checkpoints_and_resumes(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--preset", "paper", "--out", str(out), "--seed", "3", "--threads", "1", "--eval-episodes", "8"]
    assert main(args + ["--minutes", "0.15"]) == 0
    for name in (
        "checkpoint.pt",
        "replay.npz",
        "episodes.csv",
        "critic_loss.csv",
        "eval.csv",
        "best_actor.pt",
        "config.json",
    ):
        assert (out / name).is_file(), name
    first = torch.load(out / "checkpoint.pt", weights_only=True)
    assert first["env_steps"] > 0 and first["wall_time"] >= 9.0
    episodes = _rows(out / "episodes.csv")
    with open(out / "episodes.csv") as f:
        assert tuple(f.readline().strip().split(",")) == EPISODE_COLUMNS
    policy = load_policy(out / "best_actor.pt")
    assert policy(torch.zeros(3, 16).numpy()).shape == (3, 6)

    ckpt, ledger = check_bookkeeping(out)
    assert [w["worker"] for w in ledger] == [0] and ckpt["episodes"] == len(episodes)

    # A killed run may have logged past its checkpoint; --resume drops those rows.
    with open(out / "episodes.csv", "a", newline="") as f:
        csv.writer(f).writerow([len(episodes) + 1, *["0"] * (len(EPISODE_COLUMNS) - 1)])

    # A second run into the same folder without --resume is refused, not overwritten.
    assert main(args + ["--minutes", "0.1"]) == 2
    assert "--resume" in capsys.readouterr().err

    assert main(args + ["--minutes", "0.35", "--resume"]) == 0
    second = torch.load(out / "checkpoint.pt", weights_only=True)
    assert second["learner"]["updates"] > first["learner"]["updates"]
    assert second["env_steps"] > first["env_steps"] and second["wall_time"] >= 21.0
    assert second["learner"]["updates"] > 0
    more = _rows(out / "episodes.csv")
    numbers = [int(r["episode"]) for r in more]
    assert len(more) >= len(episodes) and numbers == list(range(1, len(more) + 1))
    assert second["episodes"] == len(more)
    assert len(_rows(out / "eval.csv")) >= 3
    assert len(_rows(out / "critic_loss.csv")) > 0
    check_bookkeeping(out)

    # capturelab report on the run: the Fig. 3 figures and a line on its greedy evaluations
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("fig3a_learning_curve", "fig3b_post_capture_rate", "fig3c_capture_vs_spin", "critic_loss"):
        assert (out / f"{name}.png").stat().st_size > 0 and f"{name}.png" in printed
    last = _rows(out / "eval.csv")[-1]
    assert f"last {float(last['capture_rate']):.1%}" in printed and f"{int(last['updates']):,} updates" in printed


def test_csv_log_resumes_a_log_written_before_trailing_columns_were_added(tmp_path):
    from policies.training.trainer import CsvLog

    path = tmp_path / "episodes.csv"
    old_columns = EPISODE_COLUMNS[:-2]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([old_columns, [str(i) for i in range(len(old_columns))]])
    log = CsvLog(path, EPISODE_COLUMNS, keep=lambda row: True)
    log.close()
    header, row = _rows_raw(path)
    assert tuple(header) == EPISODE_COLUMNS
    assert row == [str(i) for i in range(len(old_columns))] + ["", ""]

    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match=r"has columns \['a', 'b'\]"):
        CsvLog(other, EPISODE_COLUMNS, keep=lambda row: True)
    assert other.read_text() == "a,b\n1,2\n"


def _rows_raw(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.mark.slow  # trains
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_run_with_a_checkpoint_it_resumes_from(tmp_path, sig):
    out = tmp_path / "run"
    args = ["train", "--preset", "paper", "--out", str(out), "--seed", "4", "--threads", "1", "--eval-episodes", "8"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", *args, "--minutes", "10"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 120
    while "[eval]" not in ((out / "log.txt").read_text() if (out / "log.txt").exists() else ""):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read().decode()
        time.sleep(0.5)
    time.sleep(3.0)  # past the first evaluation, well before the first periodic checkpoint
    assert not (out / "checkpoint.pt").exists()
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr.decode()
    summary = json.loads(stdout.decode().strip().splitlines()[-1])
    assert summary["stopped"] is True
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert 3.0 <= ckpt["wall_time"] < 60.0 and ckpt["learner"]["updates"] == summary["updates"] > 0
    assert "stopped and checkpointed" in (out / "log.txt").read_text()
    check_bookkeeping(out)

    assert main(args + ["--minutes", f"{ckpt['wall_time'] / 60 + 0.05:.4f}", "--resume"]) == 0
    resumed = torch.load(out / "checkpoint.pt", weights_only=True)
    assert resumed["learner"]["updates"] > ckpt["learner"]["updates"]
    check_bookkeeping(out)


@pytest.mark.slow  # trains
def test_init_from_starts_a_new_run_from_another_runs_learner(tmp_path, capsys):
    first = tmp_path / "first"
    common = ["--seed", "3", "--threads", "1", "--eval-episodes", "8"]
    assert main(["train", "--preset", "paper", "--out", str(first), "--minutes", "0.1", *common]) == 0
    origin = torch.load(first / "checkpoint.pt", weights_only=True)
    second = tmp_path / "second"
    args = ["train", "--preset", "paper", "--out", str(second), "--init-from", str(first), *common]
    assert main(args + ["--minutes", "0.1"]) == 0
    config = json.loads((second / "config.json").read_text())
    assert config["init_from"] == {
        "run": str(first),
        "preset": "paper",
        "updates": origin["learner"]["updates"],
        "env_steps": origin["env_steps"],
    }
    state = torch.load(second / "checkpoint.pt", weights_only=True)
    assert state["learner"]["updates"] > origin["learner"]["updates"]  # it went on from the first run's count
    assert state["env_steps"] > origin["env_steps"] and state["wall_time"] < origin["wall_time"] + 7.0
    # A resume keeps the record; a second --init-from into it, and one with other networks, are refused.
    assert main(args + ["--minutes", "0.15", "--resume"]) == 2
    assert "--init-from starts a new run" in capsys.readouterr().err
    assert main(["train", "--preset", "paper", "--out", str(second), "--minutes", "0.15", "--resume", *common]) == 0
    assert json.loads((second / "config.json").read_text())["init_from"] == config["init_from"]
    third = ["train", "--out", str(tmp_path / "third"), "--minutes", "0.1", *common]
    assert main(third + ["--preset", "v2", "--init-from", str(first)]) == 2
    assert "keeps an averaged actor and the other does not" in capsys.readouterr().err
    assert main(third + ["--preset", "paper", "--init-from", str(tmp_path / "nowhere")]) == 2
    assert "no run there" in capsys.readouterr().err
    assert not (tmp_path / "third").exists()


@pytest.mark.slow  # trains
def test_init_actor_starts_a_run_from_trained_weights_and_warms_the_critic_first(tmp_path, capsys):
    """``--init-actor`` with ``v3-tune``: the run records the weights' SHA-256, and within its
    critic warm-up its actor (and the averaged actor it evaluates) are still the shipped ones."""
    shipped = SHIPPED_WEIGHTS
    out = tmp_path / "tuned"
    common = ["--seed", "3", "--threads", "1", "--eval-episodes", "8", "--minutes", "0.15"]
    assert main(["train", "--preset", "v3-tune", "--out", str(out), "--init-actor", str(shipped), *common]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["init_actor"] == {"weights": str(shipped), "sha256": hashlib.sha256(shipped.read_bytes()).hexdigest()}
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert 0 < state["learner"]["updates"] <= get_preset("v3-tune").critic_warmup_updates
    weights = torch.load(shipped, weights_only=True)
    for key in ("actor", "target_actor", "averaged_actor"):
        for name, value in weights.items():
            assert torch.equal(state["learner"][key][name], value), (key, name)
    # Refused: with --resume, together with --init-from, and a file that holds no actor.
    assert (
        main(["train", "--preset", "v3-tune", "--out", str(out), "--init-actor", str(shipped), "--resume", *common])
        == 2
    )
    assert "--init-actor starts a new run" in capsys.readouterr().err
    other = ["train", "--preset", "v3-tune", "--out", str(tmp_path / "other"), *common]
    assert main(other + ["--init-actor", str(shipped), "--init-from", str(out)]) == 2
    assert "give one" in capsys.readouterr().err
    assert main(other + ["--init-actor", str(out / "config.json")]) == 2
    assert "config.json is not a readable torch state dict" in capsys.readouterr().err
    # --set changes one preset field for the run; several values, unknown fields and a resume are refused.
    for bad, says in (
        (["--set", "anchor_alpha=1,2"], "one value per field"),
        (["--set", "nope=1"], "unknown preset field 'nope'"),
        (["--set", "anchor_alpha=nan"], "is not finite"),
    ):
        assert main(other + ["--init-actor", str(shipped), *bad]) == 2
        assert says in capsys.readouterr().err
    assert not (tmp_path / "other").exists()
    resumed = ["train", "--preset", "v3-tune", "--out", str(out), "--resume", "--set", "anchor_alpha=1", *common]
    assert main(resumed) == 2 and "a resumed run keeps its own preset" in capsys.readouterr().err
    changed = ["train", "--preset", "v3-tune", "--out", str(tmp_path / "changed"), "--set", "anchor_alpha=1.5"]
    assert main([*changed, "--init-actor", str(shipped), *common[:-2], "--minutes", "0.05"]) == 0
    assert json.loads((tmp_path / "changed" / "config.json").read_text())["preset"]["anchor_alpha"] == 1.5
