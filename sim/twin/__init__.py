"""The pymunk physics twin of the capture table, chaser arm and target (docs/twin.md).

``TwinWorld`` flies one episode of the task in pymunk; ``TwinConfig`` holds its solver settings.
Modules: ``world`` (the episode), ``scene`` (the pymunk bodies built from a generalised state and
read back), ``measures`` (fuel and the detumble verdict), ``lab`` (the laboratory's physics:
thrusters, plumes, slope, drag, friction, centre-of-mass offsets).
"""

from sim.twin.world import ASSEMBLIES, TwinConfig, TwinWorld

__all__ = ["ASSEMBLIES", "TwinConfig", "TwinWorld"]
