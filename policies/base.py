"""The guidance policy interface every policy of the registry implements."""

from __future__ import annotations

import numpy as np


class Policy:
    """A named guidance policy: ``policy(obs (N,16)) -> actions (N,6)`` [SI]; ``post_capture``
    is None, or the detumble law ``obs (N,16) -> base effort (N,3)`` [N, N m]."""

    name: str = "policy"
    post_capture = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError
