"""The guidance policy flying the live session, chosen from a fixed catalogue.

The catalogue is the registry's names (:func:`policies.registry.available_policies`: the
shipped D4PG actor, the baselines, other weights in ``policies/trained/``), ``manual`` (a
person flies, :mod:`app.session.manual`) plus, when
the server was started with ``--policy FILE``, that one file under its stem. A browser tab
or an API call can pick only a name of the catalogue, never a path: which files are loaded
is the operator's choice alone.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from app.session.limits import excerpt
from app.session.manual import MANUAL, ManualGuidance
from policies.base import Policy
from policies.registry import available_policies, load_policy
from sim import params as P

log = logging.getLogger(__name__)

DEFAULT_POLICY = "d4pg"
FALLBACK_POLICY = "zero"


def load_weights_file(path: str | Path) -> Policy:
    """A policy from a weights file the operator named; ValueError naming the file when it
    cannot be one (missing, unreadable, not torch weights, not an actor)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy weights file {path} does not exist (or is not a file)")
    try:
        return load_policy(path)
    except ValueError:
        raise
    except Exception as exc:  # torch's loader reports some non-weights files with other errors
        raise ValueError(f"policy weights file {path} is not a torch weights file ({type(exc).__name__})") from None


class Guidance:
    """The policy in use, its name and why it is not the one asked for (``notice``).

    ``initial``: a catalogue name or the operator's weights file. ``"d4pg"`` falls back to
    :data:`FALLBACK_POLICY` with a notice when no trained weights ship; anything else that
    cannot be loaded raises ``ValueError`` naming it.
    """

    def __init__(self, initial: str = DEFAULT_POLICY):
        if not isinstance(initial, (str, Path)) or not str(initial):
            raise ValueError(f"policy must be a non-empty name or path, got {initial!r}")
        self._operator_files: dict[str, Path] = {}
        self.notice = ""
        self.manual = ManualGuidance()
        """The manual command state; it flies while :attr:`name` is ``manual``."""
        initial = str(initial)
        if initial == MANUAL:
            self.policy, self.name, self.manual.active = self.manual, MANUAL, True
        elif initial in available_policies() or initial in (DEFAULT_POLICY, FALLBACK_POLICY):
            try:
                self.policy, self.name = load_policy(initial), initial
            except ValueError as exc:
                if initial != DEFAULT_POLICY:
                    raise
                self.policy, self.name = load_policy(FALLBACK_POLICY), FALLBACK_POLICY
                self.notice = (
                    f"No trained D4PG policy could be loaded ({exc}); flying the '{FALLBACK_POLICY}' baseline instead."
                )
        else:
            path = Path(initial)
            if path.suffix != ".pt" and not path.exists():
                raise ValueError(
                    f"unknown policy {excerpt(initial)}; expected one of {available_policies()} or a .pt weights file"
                )
            self.policy = load_weights_file(path)
            self.name = path.stem if path.stem not in available_policies() else f"{path.stem} ({path})"
            self._operator_files[self.name] = path

    def names(self) -> list[str]:
        """The catalogue: what a tab's dropdown offers and what :meth:`select` accepts."""
        names = available_policies() + [n for n in self._operator_files if n not in available_policies()]
        return names + [MANUAL]

    def check(self, name) -> str:
        """``name`` if it is in the catalogue, else ValueError listing the allowed names."""
        names = self.names()
        if not isinstance(name, str) or name not in names:
            raise ValueError(f"unknown policy {excerpt(name)}; allowed: {names}")
        return name

    def select(self, name: str) -> None:
        """Fly catalogue policy ``name`` (ValueError, nothing changed, when it cannot be loaded)."""
        self.check(name)
        path = self._operator_files.get(name)
        if name == MANUAL:
            self.policy = self.manual
        else:
            self.policy = load_weights_file(path) if path is not None else load_policy(name)
        self.manual.active = name == MANUAL
        self.manual.clear()
        self.name, self.notice = name, ""

    def act(self, observation: np.ndarray, apply: Callable[[np.ndarray], None]) -> np.ndarray:
        """The policy's action (6,) [m/s^2, rad/s^2] for one observation (16,), handed to
        ``apply`` (which validates it). A policy that fails or gives an action ``apply`` refuses
        (e.g. weights producing NaN) is replaced by the fallback, with a notice."""
        try:
            action = np.asarray(self.policy(observation[None]), dtype=float).reshape(len(P.ACTION_BOUNDS))
            apply(action)
            return action
        except ValueError as exc:
            self._fall_back(exc, "")
            action = np.zeros(len(P.ACTION_BOUNDS))
            apply(action)
            return action

    def act_post_capture(self, observation: np.ndarray, apply: Callable[[np.ndarray], None]) -> np.ndarray | None:
        """The policy's post-capture base effort (3,) [N, N m] for one observation (16,), handed to
        ``apply``; None (nothing applied) when the policy has no post-capture phase, or when it
        fails (then it is replaced by the fallback, with a notice, like :meth:`act`)."""
        if self.policy.post_capture is None:
            return None
        try:
            effort = np.asarray(self.policy.post_capture(observation[None]), dtype=float).reshape(3)
            apply(effort)
            return effort
        except ValueError as exc:
            self._fall_back(exc, " after the capture")
            return None

    def _fall_back(self, exc: ValueError, when: str) -> None:
        """Replace the failed policy by :data:`FALLBACK_POLICY`, with a notice saying why;
        ``when`` qualifies the failure for the notice (e.g. ``" after the capture"``)."""
        log.warning("policy %r failed%s: %s", self.name, when, exc)
        self.notice = f"Policy {self.name!r} failed{when} ({exc}); switched to '{FALLBACK_POLICY}'."
        self.policy, self.name = load_policy(FALLBACK_POLICY), FALLBACK_POLICY
        self.manual.active = False
