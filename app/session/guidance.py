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
from policies.registry import Flight, available_policies, flight, load_policy
from sim import params as P

log = logging.getLogger(__name__)

DEFAULT_POLICY = "d4pg"
FALLBACK_POLICY = "zero"
LAB_POLICY = "d4pg-lab"
"""The learned policy shipped for the lab's imperfections (``policies/trained/d4pg-lab.md``): where it
ships, it flies in place of :data:`DEFAULT_POLICY` while the twin runs a lab condition (:meth:`Guidance.follow`)."""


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

    ``lab_policy``: the catalogue policy that :meth:`follow` flies in place of :data:`DEFAULT_POLICY`
    under a lab condition (ignored when it is not in the catalogue, e.g. not shipped; None: never),
    as its card says it flies (:attr:`lab_flight`, :func:`policies.registry.flight`).
    """

    def __init__(self, initial: str = DEFAULT_POLICY, lab_policy: str | None = LAB_POLICY):
        if not isinstance(initial, (str, Path)) or not str(initial):
            raise ValueError(f"policy must be a non-empty name or path, got {initial!r}")
        self._operator_files: dict[str, Path] = {}
        self.notice = ""
        self.manual = ManualGuidance()
        """The manual command state; it flies while :attr:`name` is ``manual``."""
        self._lab_swapped = False
        """The lab policy flies because :meth:`follow` put it in for a lab condition."""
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
        self.lab_policy = lab_policy if lab_policy in self.names() and lab_policy != MANUAL else None
        """The policy :meth:`follow` swaps in under a lab condition (None: no swap)."""
        how = flight(self.lab_policy) if self.lab_policy else Flight()
        self.lab_flight = None if how == Flight() else how
        """How :attr:`lab_policy` flies, where its card names a controller other than the paper's:
        the tracking feedback and the plume avoidance (None: it flies the controller as it is set)."""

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
        self.name, self.notice, self._lab_swapped = name, "", False

    def follow(self, previous: str, condition: str) -> bool:
        """The twin's condition changed from ``previous`` to ``condition`` (:data:`sim.realism.REALISM`
        names, or ``custom``): going from ``ideal`` to a lab condition (anything else),
        :data:`DEFAULT_POLICY` gives way to :attr:`lab_policy`, with a notice; back to ``ideal``, a lab
        policy swapped in that way gives way to :data:`DEFAULT_POLICY` again. A policy chosen by hand
        (``d4pg`` under a lab condition included) is left alone. Returns whether the policy changed
        (ValueError, nothing changed, when the new one cannot be loaded)."""
        if self.lab_policy is None:
            return False
        changed = False
        if previous == "ideal" and condition != "ideal" and self.name == DEFAULT_POLICY:
            self.select(self.lab_policy)
            self._lab_swapped = changed = True
        elif condition == "ideal" and self._lab_swapped:
            self.select(DEFAULT_POLICY)
            return True
        if self._lab_swapped:
            how = self.lab_flight
            flown = (
                ""
                if how is None
                else f", with the tracking feedback k = {how.tracking_gain:g} and the plume avoidance "
                f"λ = {how.plume_avoidance:g} its model card was measured with"
            )
            self.notice = (
                f"The lab condition '{condition}' is on, so '{self.lab_policy}' flies in place of "
                f"'{DEFAULT_POLICY}'{flown}; choose '{DEFAULT_POLICY}' under Policy to fly it instead."
            )
        return changed

    @property
    def lab_swapped(self) -> bool:
        """:attr:`lab_policy` flies because :meth:`follow` put it in for a lab condition."""
        return self._lab_swapped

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
        self.policy, self.name, self._lab_swapped = load_policy(FALLBACK_POLICY), FALLBACK_POLICY, False
        self.manual.active = False
