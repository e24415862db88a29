"""Checks of numbers that come from outside (users, the web API, the playground).

Each returns the value as floats or raises ``ValueError`` naming the bad input, so nothing
non-finite ever reaches the physics.
"""

from __future__ import annotations

import math

import numpy as np


def finite_scalar(name: str, value) -> float:
    """``value`` as a finite float, else ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v} is not finite")
    return v


def finite_vector(name: str, value, size: int) -> np.ndarray:
    """``value`` as a finite float array of shape (size,), else ValueError naming ``name``."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} = {v.tolist()} is not finite")
    return v
