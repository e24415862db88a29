"""The Gymnasium id of the capture task, registered on demand.

``import sim`` must stay light (``sim.params`` is read by every layer), so it never imports
Gymnasium itself: :func:`install` registers the id at once when Gymnasium is already imported,
and otherwise as soon as it is, through a one-shot import hook. Either way
``gym.make("capturelab/Capture-v0")`` works after ``import sim`` (the entry points are strings, so
registering imports neither :mod:`sim.env` nor :mod:`sim.gym_env`).
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys

ENV_ID = "capturelab/Capture-v0"


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent)."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="sim.gym_env:CaptureGymEnv",
            vector_entry_point="sim.gym_env:CaptureVectorEnv",
            max_episode_steps=None,
        )


class _RegisterOnImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: when ``gymnasium`` is first imported, it wraps that module's loader so
    that :func:`register` runs right after the module has executed, then removes itself."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        execute = spec.loader.exec_module

        def execute_then_register(module):
            execute(module)
            register()

        spec.loader.exec_module = execute_then_register
        return spec


def install() -> None:
    """Register :data:`ENV_ID` now if Gymnasium is imported, else when it is."""
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(finder, _RegisterOnImport) for finder in sys.meta_path):
        sys.meta_path.insert(0, _RegisterOnImport())
