"""The panel's text from a real session (no browser): fuel in one unit everywhere, the thruster
impulse as ``capturelab evaluate`` counts it."""

from __future__ import annotations

import pytest

from app.session.live import LiveSession
from app.viewer.panel.ghost import ghost_readout
from app.viewer.panel.readouts import detumble_text, readouts_markdown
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
