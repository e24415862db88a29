"""Shared fixtures: the real playground server and real Debian Chromium driven by Playwright.

* ``chromium``: one headless Chromium for the whole session (skips when it is not installed);
* ``open_page(url, viewport=...)``: a fresh tab on ``url`` whose requests are logged in
  ``page.requests`` (every URL, websockets included), waiting until the viewer has connected
  (:func:`support.browser.page_opener`);
* ``playground``: a started :class:`app.server.PlaygroundServer` on a free loopback port
  (zero policy, Table 4 IC 1, no auto-restart; options via ``@pytest.mark.playground(**kw)``);
  ``playground_page``: a tab on its viewer;
* ``shared_playground``: the same, ``(server, page)``, shared by a module
  (see :func:`support.browser.fresh_start`);
* ``out_dir``: ``out/`` at the repository root (gitignored), for pictures a person looks at.

Helpers live in ``tests/support/`` (imported as ``support.<module>``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from support.browser import CHROMIUM, CHROMIUM_ARGS, page_opener
from support.sessions import TEST_SESSION

from app.server import PlaygroundServer

REPO_ROOT = Path(__file__).resolve().parents[1]
MARKER_OF_FIXTURE = {"chromium": "browser", "local_ray": "ray", "cluster": "ray"}
"""A test using one of these fixtures (real Chromium, real Ray) must carry the marker named."""


def pytest_collection_modifyitems(config, items):
    """Markers used consistently: a test that reaches real Chromium or real Ray through a fixture
    and lacks its marker (so ``make test-fast`` would run it) is a usage error naming it."""
    missing = [
        f"{item.nodeid} uses {fixture} without @pytest.mark.{marker}"
        for item in items
        for fixture, marker in MARKER_OF_FIXTURE.items()
        if fixture in getattr(item, "fixturenames", ()) and item.get_closest_marker(marker) is None
    ]
    if missing:
        raise pytest.UsageError("unmarked tests:\n" + "\n".join(missing))
    # Under pytest-xdist (``make test`` runs ``-n 2 --dist loadgroup``): a module's tests share one
    # worker, so its module-scoped servers and runs are built once, and every test on real Ray
    # shares one worker, so one local Ray cluster runs at a time.
    for item in items:
        group = "ray" if item.get_closest_marker("ray") else item.module.__name__
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def chromium():
    """A headless Debian Chromium shared by the session's browser tests."""
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed (make test installs it when run as root)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture()
def open_page(chromium):
    """Factory: ``open_page(url, viewport=VIEWPORT, ready_node="/chaser/body")`` -> a connected page."""
    contexts: list = []
    yield page_opener(chromium, contexts)
    for context in contexts:
        context.close()


@pytest.fixture(scope="module")
def shared_playground(chromium):
    """``(server, page)``: one playground (zero policy, Table 4 IC 1, no auto-restart) and one tab on
    its viewer, shared by a module's tests (opening a tab costs seconds under software WebGL)."""
    contexts: list = []
    with PlaygroundServer(**TEST_SESSION) as server:
        try:
            page = page_opener(chromium, contexts)(server.viewer_url)
            yield server, page
        finally:
            for context in contexts:
                context.close()


@pytest.fixture()
def playground(request):
    """A started playground on a free loopback port; options via ``@pytest.mark.playground(**kw)``."""
    marker = request.node.get_closest_marker("playground")
    options = dict(TEST_SESSION, **(marker.kwargs if marker else {}))
    with PlaygroundServer(**options) as server:
        yield server


@pytest.fixture()
def playground_page(playground, open_page):
    return open_page(playground.viewer_url)


@pytest.fixture()
def out_dir() -> Path:
    """``out/`` at the repository root (gitignored): pictures for a person to look at."""
    path = REPO_ROOT / "out"
    path.mkdir(exist_ok=True)
    return path
