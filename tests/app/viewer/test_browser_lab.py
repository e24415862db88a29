"""The Lab tab in real Debian Chromium (Playwright): switching the discrete thrusters on shows the
chaser's jets firing in the scene and changes how the chaser moves; plumes on show their cones.
Every check reads the physics back from Python and the scene from the page's three.js nodes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from support.waiting import wait_until

from app.viewer.scene.lab import jet_name, plume_name
from sim import params as P

pytestmark = pytest.mark.browser

JS_SHOWN = "(names) => names.map((n) => window.__viserMutable?.nodeRefFromName?.[n]?.visible === true)"


def shown(page, names: list[str]) -> tuple[bool, ...]:
    """Whether each scene node of ``names`` is visible in the page now."""
    return tuple(page.evaluate(JS_SHOWN, names))


def watch(page, names: list[str], seconds: float, until=lambda seen: False) -> set[tuple[bool, ...]]:
    """The distinct visibility patterns of ``names`` seen in the page over ``seconds`` (or until
    ``until(seen)`` holds)."""
    seen, end = set(), time.monotonic() + seconds
    while time.monotonic() < end and not until(seen):
        seen.add(shown(page, names))
        time.sleep(0.02)
    return seen


def chaser_path(session, steps: int) -> np.ndarray:
    """The chaser's coordinates after each of ``steps`` guidance steps from a fresh IC 1 (paused)."""
    session.reset("ic1")
    path = []
    for _ in range(steps):
        session.step_once()
        path.append(session.generalised_state()[0].copy())
    return np.array(path)


@pytest.mark.playground(policy="d4pg")
def test_switching_the_thrusters_on_fires_the_jets_and_changes_the_chasers_motion(playground, open_page):
    session = playground.session
    jets = [jet_name(k) for k in range(P.THRUSTERS_PER_PLATFORM)]
    plumes = [plume_name(k) for k in range(P.THRUSTERS_PER_PLATFORM)]
    page = open_page(playground.viewer_url, ready_node=jets[0])
    assert session.snapshot()["policy"] == "d4pg"
    ideal = chaser_path(session, 8)
    assert watch(page, jets, 0.5) == {(False,) * len(jets)}  # the ideal twin's force is continuous: no jets

    page.get_by_role("tab", name="Lab").click()
    page.get_by_text(f"Discrete thrusters ({P.THRUSTERS_PER_PLATFORM} on/off)", exact=True).click()
    assert wait_until(lambda: session.realism.name == "thrusters", timeout=10)
    thrusters = chaser_path(session, 8)
    assert np.abs(thrusters - ideal).max() > 1e-6  # on/off pulses do not fly the ideal force's path
    assert np.abs(thrusters - ideal)[:, :2].max() < 0.05  # ... but the allocation tracks it closely

    session.reset("ic1")
    session.resume()
    k = len(jets)

    def firing_and_changing(seen) -> bool:
        patterns = {p[:k] for p in seen}
        return len(patterns) >= 3 and any(any(p) for p in patterns)

    seen = watch(page, jets + plumes, 30.0, firing_and_changing)
    assert firing_and_changing(seen), f"the jets never fired or never changed: {seen}"
    assert not any(any(p[k:]) for p in seen)  # no plume cones without plumes

    session.set_realism(None, {"plume_efficiency": 0.5})  # as the tab's "Thruster plumes" does
    seen = watch(page, jets + plumes, 30.0, lambda seen: any(any(p[k:]) for p in seen))
    assert any(any(p[k:]) for p in seen), "no plume cone was shown"
    later = watch(page, jets + plumes, 1.0)  # the plumes are on in the page now: jets and cones change together
    assert all(p[k:] == p[:k] for p in later), later  # a cone in front of each open jet only
