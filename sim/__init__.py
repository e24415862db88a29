"""The capture system's physics: parameters, the analytic training model and the pymunk twin.

Importing ``sim`` makes the Gymnasium id ``capturelab/Capture-v0`` available without importing
Gymnasium itself (:mod:`sim.registration`).
"""

from sim.registration import ENV_ID, install

install()

__all__ = ["ENV_ID"]
