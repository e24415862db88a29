"""The score of a run, term by term, and the leaderboard of the manual runs.

The score is the task's return (paper Eq. 5), split into the terms of
:data:`sim.task.REWARD_TERMS` by the task's own reward code (the twin sums them per episode).

:class:`Leaderboard` lists the manual episodes finished since the server started, best return
first, each under the pilot's name (:func:`app.session.manual.check_pilot`) and beside the learned
policy's return from the same start: the shipped D4PG actor flown headless from the episode's
recorded start (:class:`app.session.runs.RunStart`, target spin override included) in a fresh pymunk
twin with the live world's physics and lab condition (:mod:`sim.realism`) at the episode's end,
once per start and condition (cached), in a worker thread so the live loop never waits.
"""

from __future__ import annotations

import logging
import queue
import threading

from app.session.ghost import GhostRun
from app.session.manual import MANUAL
from app.session.runs import RecordedRun
from policies.registry import available_policies
from sim.realism import Realism
from sim.task import REWARD_TERMS
from sim.twin import TwinConfig

log = logging.getLogger(__name__)

TERM_LABELS = {
    "approach": "approach bonus (mid-way)",
    "capture": "capture",
    "docking_angle": "docking-angle penalty",
    "ee_velocity": "end-effector velocity penalty",
    "ee_rate": "end-effector rate penalty",
    "post_capture_spin": "post-capture spin penalty (|h|)",
    "joint_limit": "joint-limit penalty",
    "off_table": "off-table penalty",
    "collision": "collision penalty",
}
"""How a person reads each of :data:`sim.task.REWARD_TERMS` (in that order)."""
LEARNED_POLICY = "d4pg"
"""The learned policy the manual runs are compared with."""
LEADERBOARD_LIMIT = 100
"""Manual runs kept on the leaderboard (the lowest returns are dropped)."""
LEADERBOARD_SHOWN = 10
"""Rows the panel shows."""


def cell(text: str) -> str:
    """``text`` inside a Markdown table cell (a ``|`` in it would end the cell)."""
    return text.replace("|", "\\|")


def score_markdown(terms: dict[str, float] | None, total: float) -> str:
    """The return so far, term by term (``terms``: :data:`sim.task.REWARD_TERMS` -> sum)."""
    terms = terms or {}
    rows = "\n".join(f"| {cell(TERM_LABELS[key])} | {terms.get(key, 0.0):+.2f} |" for key in REWARD_TERMS)
    return f"**Score (the task's return)**\n\n| term | so far |\n|---|---:|\n{rows}\n| **total** | **{total:+.2f}** |"


def start_key(run: RecordedRun, realism: Realism) -> tuple:
    """What identifies a reference run: the episode's start and the lab condition it flew in."""
    start = run.start.as_dict()
    fields = tuple(sorted(start["fields"].items())) if start["fields"] else None
    return start["label"], start["seed"], fields, start["target_spin"], repr(realism)


def learned_run(run: RecordedRun, config: TwinConfig, realism: Realism, policy_name: str = LEARNED_POLICY) -> dict:
    """Fly ``policy_name`` headless from ``run``'s start in a fresh twin with physics ``config``
    and lab condition ``realism`` to the episode's end: ``{policy, outcome, episode_return,
    return_terms}``."""
    world = GhostRun(run, policy_name, 0, config, realism).fly()
    episode = world.telemetry()["episode"]
    return {
        "policy": policy_name,
        "outcome": world.status,
        "episode_return": episode["return"],
        "return_terms": episode["return_terms"],
    }


class Leaderboard:
    """The manual runs of ``session`` (a :class:`app.session.live.LiveSession`) and the learned policy's
    return from each one's start (see the module docstring)."""

    def __init__(self, session, learned_policy: str = LEARNED_POLICY):
        self._session = session
        self.learned_policy = learned_policy if learned_policy in available_policies() else None
        self._lock = threading.Lock()
        self._entries: list[dict] = []
        self._learned: dict[tuple, dict | None] = {}
        """Start key -> the learned run (None while it is being flown)."""
        self._jobs: queue.Queue = queue.Queue()
        self._worker: threading.Thread | None = None
        self.version = 0
        """Bumped at every change (the panel redraws on it)."""
        session.subscribe(self._on_event)

    def _on_event(self, event: dict) -> None:
        if event["type"] != "episode_end" or event["episode"]["policy"] != MANUAL:
            return
        summary = event["episode"]
        run, config, realism = self._session.recorded_run(summary["id"]), self._session.config, self._session.realism
        key = start_key(run, realism)
        entry = {
            "pilot": self._session.manual.pilot,
            "episode_id": summary["id"],
            "start": summary["initial_condition"],
            "seed": summary["seed"],
            "outcome": summary["outcome"],
            "duration": summary["duration"],
            "episode_return": summary["episode_return"],
            "return_terms": summary["return_terms"],
            "key": key,
        }
        with self._lock:
            self._entries.append(entry)
            self._entries.sort(key=lambda e: -e["episode_return"])
            del self._entries[LEADERBOARD_LIMIT:]
            due = self.learned_policy is not None and key not in self._learned
            if due:
                self._learned[key] = None
            self.version += 1
        if due:
            self._jobs.put((key, run, config, realism))
            self._ensure_worker()

    def _ensure_worker(self) -> None:
        with self._lock:
            if self._worker is None or not self._worker.is_alive():
                self._worker = threading.Thread(target=self._work, name="capturelab-leaderboard", daemon=True)
                self._worker.start()

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            key, *flight = job
            try:
                run = learned_run(*flight, self.learned_policy)
            except Exception as exc:  # a reference run must never take the server down
                log.exception("the learned policy's run from %s failed", key)
                run = {"policy": self.learned_policy, "error": str(exc)}
            with self._lock:
                self._learned[key] = run
                self.version += 1

    def close(self) -> None:
        """Stop the worker (runs not yet flown stay pending)."""
        if self._worker is not None and self._worker.is_alive():
            self._jobs.put(None)
            self._worker.join(10.0)

    def entries(self) -> list[dict]:
        """The runs, best return first: ``rank``, ``pilot``, ``episode_id``, ``start``, ``seed``,
        ``outcome``, ``duration`` [s], ``episode_return``, ``return_terms``, and ``learned``
        (the learned policy's run from the same start: ``{policy, outcome, episode_return,
        return_terms}``; None while it is flown or when no learned policy ships)."""
        with self._lock:
            return [
                {
                    "rank": i + 1,
                    **{k: v for k, v in e.items() if k != "key"},
                    "learned": self._learned.get(e["key"]),
                }
                for i, e in enumerate(self._entries)
            ]

    def markdown(self) -> str:
        """The leaderboard for the panel (names are validated on entry: no markup)."""
        entries = self.entries()[:LEADERBOARD_SHOWN]
        if not entries:
            return "**Leaderboard**: no manual run finished yet. Choose the `manual` policy and fly one."
        learned = self.learned_policy or "learned"
        lines = [
            "**Leaderboard** (manual runs since the server started)",
            "",
            f"| # | pilot | start | outcome | return | {learned} from the same start |",
            "|---|---|---|---|---:|---:|",
        ]
        for e in entries:
            ref = e["learned"]
            if self.learned_policy is None:
                ref_text = "no learned policy ships"
            elif ref is None:
                ref_text = "flying…"
            elif "error" in ref:
                ref_text = "failed"
            else:
                ref_text = f"{ref['episode_return']:+.1f} ({ref['outcome']})"
            start = f"seed {e['seed']}" if e["start"] == "random" else e["start"]
            lines.append(
                f"| {e['rank']} | {e['pilot']} | {start} | {e['outcome']} | {e['episode_return']:+.1f} | {ref_text} |"
            )
        return "\n".join(lines)
