"""The package as a user installs it: a wheel built from the checkout holds every file the product
reads from disk, and installed outside the checkout it serves the landing page with every file it
links, the viewer's style sheet, the OpenAPI docs and the model card, and evaluates and renders.

The wheel is installed with ``pip install --no-deps --target`` into a folder of its own and run
with this virtualenv's Python and dependencies (the same pinned versions a fresh install gets);
``PYTHONPATH`` puts the installed copy before the editable checkout, and the test checks that
``app``, ``policies`` and ``sim`` were imported from it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import httpx
import pytest
from support.serve_process import ServeProcess, free_port

from app.web.model_card import figures, model_card_path
from app.web.pages import STATIC_DIR
from policies.registry import SHIPPED_WEIGHTS, TRAINED_DIR

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "policies", "app")
CLI = "import sys; from app.cli import main; sys.exit(main())"


def checkout_files() -> list[str]:
    """The checkout's files as git sees them (tracked, and new ones not ignored)."""
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    return [name for name in listed if (REPO / name).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the checkout (the build writes nothing into the checkout)."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "source"
    for name in checkout_files():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, source / name)
    build = [
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "--no-build-isolation",
        "-q",
        "-w",
        str(root),
        str(source),
    ]
    subprocess.run(build, check=True, capture_output=True, timeout=300)
    (built,) = root.glob("capturelab-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> dict:
    """The wheel installed into a folder of its own: the environment and working directory to run it."""
    site = tmp_path_factory.mktemp("site")
    install = [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)]
    subprocess.run(install, check=True, capture_output=True, timeout=300)
    return {"env": {"PYTHONPATH": str(site)}, "cwd": tmp_path_factory.mktemp("elsewhere"), "site": site}


def run_cli(installed: dict, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", CLI, *args],
        env={**os.environ, **installed["env"]},
        cwd=installed["cwd"],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def product_data_files() -> set[str]:
    """Every file of the product packages that is not Python source: what the product reads from disk."""
    return {n for n in checkout_files() if n.split("/")[0] in PACKAGES and not n.endswith(".py")}


def test_the_wheel_holds_every_file_the_server_and_the_commands_read_from_disk(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    card = model_card_path("d4pg")
    served = {
        *(p for p in STATIC_DIR.iterdir() if p.is_file()),  # /static/*
        SHIPPED_WEIGHTS,  # the d4pg policy
        card,  # /model-card/
        *figures(card).values(),  # the figures it shows
        *(TRAINED_DIR / "figures").iterdir(),  # the figures it names
        TRAINED_DIR / "model_card.json",  # /api/model-card
    }
    wanted = {str(p.relative_to(REPO)) for p in served} | product_data_files()
    assert "app/web/static/index.html" in wanted and "app/viewer/panel/learn.md" in wanted
    assert sorted(wanted - names) == []
    assert not [n for n in names if n.split("/")[0] in ("tests", "bench", "docs", "runs")]


def test_the_installed_wheel_serves_every_page_and_file_from_another_directory(installed):
    where = run_cli(installed, "--help")  # the copy that runs is the installed one, not the checkout
    assert where.returncode == 0, where.stderr
    probe = subprocess.run(
        [sys.executable, "-c", "import app, policies, sim; print(app.__file__, policies.__file__, sim.__file__)"],
        env={**os.environ, **installed["env"]},
        cwd=installed["cwd"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert all(Path(f).is_relative_to(installed["site"]) for f in probe.stdout.split()), probe.stdout
    command = [sys.executable, "-c", CLI]
    with ServeProcess("--port", str(free_port()), command=command, env=installed["env"], cwd=installed["cwd"]) as serve:
        url = serve.wait_for_url().rstrip("/")
        landing = httpx.get(url + "/", timeout=30)
        assert landing.status_code == 200
        linked = set(re.findall(r'(?:href|src)="(/[^"#?]*)', landing.text))
        assert {"/static/app.js", "/static/style.css", "/docs", "/model-card/"} <= linked
        docs = httpx.get(url + "/docs", timeout=30)
        linked |= set(re.findall(r'(?:href|src)="(/[^"#?]*)', docs.text))
        card = httpx.get(url + "/model-card/", timeout=30)
        linked |= set(re.findall(r"(?:href|src)='(/[^'#?]*)", card.text))
        for path in sorted(linked | {"/static/viewer.css", "/viser/", "/openapi.json", "/api/model-card"}):
            assert httpx.get(url + path, timeout=30).status_code == 200, path
        assert "Model card" in card.text
        assert serve.stop() == 0, serve.stderr


def test_the_installed_wheel_evaluates_and_renders_from_another_directory(installed):
    evaluation = run_cli(installed, "evaluate", "--policy", "d4pg", "--episodes", "2", "--seed", "1", "--json")
    assert evaluation.returncode == 0, evaluation.stderr
    assert json.loads(evaluation.stdout)["episodes"] == 2
    out = Path(installed["cwd"]) / "replay.html"
    render = run_cli(installed, "render", "--policy", "d4pg", "--duration", "1", "--out", str(out))
    assert render.returncode == 0, render.stderr
    assert out.stat().st_size > 100_000 and b"</html>" in out.read_bytes()[-2000:]
