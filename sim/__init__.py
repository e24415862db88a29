"""The capture system's physics: parameters, the analytic training model and the pymunk twin.

Importing ``sim`` registers the Gymnasium id ``capturelab/Capture-v0``.
"""

from .gym_env import ENV_ID, register

register()

__all__ = ["ENV_ID"]
