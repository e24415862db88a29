"""The panel's text from a real session (no browser): fuel in one unit everywhere, the thruster
impulse as ``capturelab evaluate`` counts it; the grab pad the size the help and the README say."""

from __future__ import annotations

import contextlib
import io
import re
import time
from pathlib import Path

import httpx
import pytest
import viser
from support.sessions import TEST_SESSION, finish_an_episode
from support.viewer_client import gui_update, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer
from app.session.live import LiveSession
from app.viewer.panel.control import GESTURES_HELP
from app.viewer.panel.ghost import ghost_readout
from app.viewer.panel.readouts import detumble_text, readouts_markdown
from app.viewer.presentation import hud_html
from app.viewer.scene.bodies import GRAB_MARGIN, LINK_WIDTH, PlaygroundScene
from app.viewer.scene.ghost import GhostScene
from sim import params as P
from sim.controller import thruster_impulse


def test_fuel_is_the_thruster_impulse_in_every_readout():
    session = LiveSession("classical", initial_condition="ic1", auto_restart=False)
    session.pause()
    for _ in range(15):
        session.step_once()
    snap = session.snapshot()
    fuel = snap["fuel"]
    assert fuel["thruster_impulse"] > fuel["force"] > 0, "the base's torque impulse counts too"
    row = next(line for line in readouts_markdown(snap).splitlines() if line.startswith("| Fuel"))
    assert row == f"| Fuel used (thruster impulse) | {fuel['thruster_impulse']:.3f} N·s |"
    base_torque = (fuel["thruster_impulse"] - fuel["force"]) * P.THRUSTER_LEVER_ARM  # undo the sum
    assert fuel["thruster_impulse"] == pytest.approx(thruster_impulse(fuel["force"], base_torque), rel=1e-12)
    assert 0 < base_torque <= fuel["torque"] + 1e-12, "the base's share of every torque's impulse"
    detumble = {"active": False, "elapsed": 0.0, "rest_time": 1.0, "fuel": 0.123}
    assert detumble_text(detumble).endswith("fuel 0.123 N·s")
    ghost = {
        "episode_id": 1,
        "guidance": "classical",
        "time": 1.0,
        "status": "approaching",
        "detumbling": False,
        "rest_time": None,
        "perturbations": 0,
        "fuel": 0.5,
    }
    assert "fuel 0.500 N·s" in ghost_readout(ghost)


def test_the_grab_pad_is_the_size_the_help_and_the_readme_say():
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = PlaygroundScene(server)
        pads = {name: nodes[1] for name, nodes in scene.nodes.items()}
        for name in ("chaser", "target"):
            assert pads[name].dimensions[:2] == pytest.approx((P.PLATFORM_SIDE + 2 * GRAB_MARGIN,) * 2)
        assert pads["link1"].dimensions[1] == pytest.approx(LINK_WIDTH + 2 * GRAB_MARGIN)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    said = f"within {100 * GRAB_MARGIN:.0f} cm (on the table) of a body grabs it"
    assert said in GESTURES_HELP.format(force=10.0, grab_cm=100 * GRAB_MARGIN)
    readme = (Path(__file__).parents[3] / "README.md").read_text(encoding="utf-8")
    platform_px = re.search(r"a platform (\d+) px instead of (\d+) px", readme)  # measured by bench.presentation_sizes
    presenting, docked = (int(platform_px[i]) * GRAB_MARGIN / P.PLATFORM_SIDE for i in (1, 2))
    assert f"within {100 * GRAB_MARGIN:.0f} cm (on the table) of a body grabs it: about {docked:.0f} px" in readme
    assert f"{presenting:.0f} px in presentation mode" in readme


def test_the_ghost_is_labelled_with_what_it_flies_and_the_overlay_names_the_condition():
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        ghost = GhostScene(server)
        assert ghost.label.name.startswith("/ghost/chaser/"), "the label rides on the ghost's chaser"
        ghost.name({"guidance": "classical"})
        assert ghost.label.text == "ghost: flies classical"
        ghost.name({"guidance": "recorded"})
        assert ghost.label.text == "ghost: flies its own commands"
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    session = LiveSession("zero", initial_condition="ic1")
    session.set_realism("spot-lab")
    text = hud_html(session.snapshot(), "approaching", None, session.realism.name)
    assert "<div data-hud='condition'>Lab condition: <b>spot-lab</b></div>" in text
    assert re.search(r"t = \d+\.\d\xa0s", text) and "\xa0°/s" in text, "numbers keep their units"
    assert "data-hud='spotlight'" not in text, "the class world's own figures name no world"
    spotlit = hud_html(session.snapshot(), "approaching", None, "ideal", "world 2 (Ada <3)")
    assert "<div data-hud='spotlight'>Spotlight on <b>world 2 (Ada &lt;3)</b></div>" in spotlit


def test_the_first_episode_waits_at_t_0_for_the_first_tab():
    with PlaygroundServer(first_tab_starts=True, **TEST_SESSION) as server:
        time.sleep(1.0)
        snap = server.session.snapshot()
        assert snap["paused"] and snap["time"] == 0.0, "nobody watches yet: the episode waits at its start"
        with viewer(server):
            assert wait_until(lambda: server.session.time > 0.1, timeout=10), "the first tab starts it"
        assert server.session.snapshot()["episode_id"] == snap["episode_id"], "the same first episode"


def test_a_finished_episode_offers_run_again_in_the_overlay():
    with (
        PlaygroundServer(**TEST_SESSION) as server,
        httpx.Client(base_url=server.url, timeout=30) as api,
        viewer(server) as ws,
    ):
        (tab,) = server.viewer.server.get_clients()
        ws.send(gui_update(server.viewer.gui.control.present, value=True))
        assert wait_until(lambda: server.viewer.presentation.active(tab), timeout=10)
        buttons = server.viewer.gui.control.overlay(tab)
        assert (
            set(buttons) == {"start", "policy", "again", "pause", "reset", "push", "stop"}
            and not buttons["again"].visible
        )
        summary = finish_an_episode(api)
        assert wait_until(lambda: buttons["again"].visible, timeout=10), "offered once the episode is over"
        ws.send(gui_update(buttons["again"], value=True))
        assert wait_until(lambda: server.session.snapshot()["episode_id"] > summary["id"], timeout=10)
        assert server.session.snapshot()["outcome"] is None
        assert wait_until(lambda: not buttons["again"].visible, timeout=10)
