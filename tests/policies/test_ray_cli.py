"""Bad input to ``capturelab train --actors`` and ``capturelab sweep``: a clear error naming the
value, exit status 2, and no run or sweep folder left behind."""

from __future__ import annotations

import socket
import sys

import pytest

from app.cli import main


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fails(argv, capsys) -> str:
    """Run the command line; assert exit status 2 and return stderr."""
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse rejects the value itself
        status = exc.code
    assert status == 2
    return capsys.readouterr().err


def test_negative_actors(tmp_path, capsys):
    out = tmp_path / "run"
    err = _fails(["train", "--minutes", "1", "--out", str(out), "--actors", "-1"], capsys)
    assert "--actors" in err and "-1" in err
    assert not out.exists()


def test_too_many_actors_for_the_preset(tmp_path, capsys):
    out = tmp_path / "run"
    err = _fails(["train", "--preset", "paper", "--minutes", "1", "--out", str(out), "--actors", "11"], capsys)
    assert "--actors 11" in err and "10 envs" in err
    assert not out.exists()


@pytest.mark.ray
def test_unreachable_ray_address(tmp_path, capsys):
    pytest.importorskip("ray")
    out, address = tmp_path / "run", f"127.0.0.1:{_closed_port()}"
    err = _fails(["train", "--minutes", "1", "--out", str(out), "--actors", "1", "--ray", address], capsys)
    assert address in err and "no Ray cluster answers" in err
    assert not out.exists()
    out = tmp_path / "sweep"
    err = _fails(["sweep", "--seeds", "1", "--minutes", "1", "--out", str(out), "--ray", address], capsys)
    assert address in err
    assert not out.exists()


def test_actors_without_ray_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if it were not installed
    out = tmp_path / "run"
    err = _fails(["train", "--minutes", "1", "--out", str(out), "--actors", "2"], capsys)
    assert len(err.strip().splitlines()) == 1 and "pip install -e '.[ray]'" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("setting", "named"),
    [("foo=1,2", "'foo'"), ("critic_lr=1e-4,fast", "'fast'"), ("num_envs=0", "'0'"), ("tau", "'tau'")],
)
def test_bad_sweep_setting(tmp_path, capsys, setting, named):
    out = tmp_path / "sweep"
    err = _fails(["sweep", "--seeds", "1,2", "--minutes", "1", "--out", str(out), "--set", setting], capsys)
    assert named in err and "--set" in err
    assert not out.exists()


@pytest.mark.parametrize("seeds", ["1,x", "1.5", "", "1,1"])
def test_bad_seed_list(tmp_path, capsys, seeds):
    out = tmp_path / "sweep"
    err = _fails(["sweep", "--seeds", seeds, "--minutes", "1", "--out", str(out)], capsys)
    assert f"--seeds {seeds!r}" in err
    assert not out.exists()
