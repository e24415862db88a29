"""``capturelab train --actors K --ray ADDRESS`` on a real two-node Ray cluster simulated on this
machine (one CPU per node, loopback only): rollout workers on both nodes, checkpoint and CSVs,
``--resume``, a worker killed mid-run, and replay bookkeeping that counts every transition once."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest
import torch

ray = pytest.importorskip("ray")
pytestmark = [pytest.mark.ray, pytest.mark.slow]  # a real Ray instance, and training

from support.ray_cluster import two_node_cluster  # noqa: E402
from support.run_checks import check_bookkeeping, rows  # noqa: E402

from app.cli import main  # noqa: E402
from policies.d4pg.presets import get_preset  # noqa: E402
from policies.training.raycluster import connect  # noqa: E402

PRESET = get_preset("fast")


@pytest.fixture(scope="module")
def cluster():
    """The cluster's address, this process connected to it as the driver (the commands reuse
    that connection and leave it open)."""
    with two_node_cluster() as address:
        connect(address, num_cpus=2)
        yield address
        ray.shutdown()


def _train(address, out, minutes, *extra):
    args = ["train", "--preset", PRESET.name, "--actors", "2", "--ray", address, "--out", str(out)]
    args += ["--seed", "5", "--threads", "1", "--eval-episodes", "8", "--minutes", str(minutes), *extra]
    return main(args)


@pytest.fixture(scope="module")
def first_run(cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("ray") / "run"
    assert _train(cluster, out, 0.25) == 0
    return out


def test_workers_on_both_nodes_write_checkpoint_and_csvs(first_run):
    out = first_run
    for name in ("checkpoint.pt", "replay.npz", "episodes.csv", "critic_loss.csv", "eval.csv", "best_actor.pt"):
        assert (out / name).is_file(), name
    assert json.loads((out / "config.json").read_text())["actors"] == 2
    ckpt, ledger = check_bookkeeping(out)
    assert ckpt["wall_time"] >= 15.0 and ckpt["learner"]["updates"] > 0
    assert len({w["node"] for w in ledger}) == 2, ledger  # one worker per node
    assert {w["ip"] for w in ledger} == {"127.0.0.1"}  # loopback only
    assert all(w["blocks"] > 0 and w["restarts"] == 0 for w in ledger)
    # The update-to-data ratio of the preset holds: updates earned by the env steps after warm-up.
    ratio = ckpt["learner"]["updates"] / ckpt["env_steps"]
    assert 0 < ratio <= PRESET.updates_per_step / PRESET.num_envs
    assert len(rows(out / "eval.csv")) >= 2


def test_resume_goes_on_after_a_worker_is_killed(cluster, first_run):
    out = first_run
    before = torch.load(out / "checkpoint.pt", weights_only=True)
    old = json.loads((out / "workers.json").read_text())["workers"][0]
    killed = {}

    def kill_worker_0():
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:  # wait for this session's worker 0 to deliver a block
            entry = json.loads((out / "workers.json").read_text())["workers"][0]
            if entry["start"] == old["start"] + 1 and entry["pid"] != old["pid"]:
                os.kill(entry["pid"], signal.SIGKILL)
                killed["pid"] = entry["pid"]
                return
            time.sleep(0.2)

    killer = threading.Thread(target=kill_worker_0)
    killer.start()
    assert _train(cluster, out, 0.9, "--resume") == 0
    killer.join()
    assert "pid" in killed, "worker 0 never delivered a block"

    after, ledger = check_bookkeeping(out)
    assert after["wall_time"] >= 54.0
    assert after["learner"]["updates"] > before["learner"]["updates"]
    assert after["env_steps"] > before["env_steps"]
    worker0 = ledger[0]
    # The new pid comes from a block's placement: the restarted worker delivered.
    assert worker0["restarts"] == 1 and worker0["pid"] not in (killed["pid"], None)
    assert worker0["start"] == old["start"] + 2
    log = (out / "log.txt").read_text()
    assert "Ray restarted it (restart 1)" in log
    if "worker 0 died while idle" in log:
        # Killed between calls: Ray restarts it unnoticed, and its first block (still under the
        # old start number) is what shows the new life; a later call moves it to the bumped one.
        assert worker0["began"] in (old["start"] + 1, old["start"] + 2)
    else:
        # Killed with a call in flight: the failed call bumps the start number before the next block.
        assert "worker 0 died (" in log and worker0["began"] == old["start"] + 2
