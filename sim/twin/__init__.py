"""The pymunk physics twin of the capture table, chaser arm and target (docs/twin.md).

``TwinWorld`` flies one episode of the task in pymunk; ``TwinConfig`` holds its solver settings.
Modules: ``world`` (the episode: the guidance step and the physics loop, composing the rest),
``config`` (``TwinConfig``), ``scene`` (the pymunk bodies built from a generalised state and read
back), ``capture`` (the capture pin and the grab joint), ``perturbations`` (grab, drag, set a pose,
impulse, spin, stop), ``telemetry`` (contact log, episode record, the plain-data read views),
``measures`` (fuel and the detumble verdict), ``lab`` (the laboratory's physics: thrusters,
plumes, slope, drag, friction, centre-of-mass offsets).
"""

from sim.twin.config import TwinConfig
from sim.twin.perturbations import ASSEMBLIES
from sim.twin.world import TwinWorld

__all__ = ["ASSEMBLIES", "TwinConfig", "TwinWorld"]
