"""Run recording: finished episodes' telemetry as CSV or JSON, and ``--record DIR`` on disk.

The session keeps the last ``history_limit`` finished episodes with their per-control-step
records (:meth:`app.session.live.LiveSession.episode`); this module turns one into a download and,
with :class:`EpisodeRecorder`, writes every episode to a directory as it completes, so
nothing is lost when the server stops. The columns are the keys of
:class:`app.session.telemetry.StepRecord` (SI units, radians); ``None`` is written as an empty cell.
"""

from __future__ import annotations

import csv
import io
import logging
import queue
import threading
import time
from pathlib import Path

from app.session.live import LiveSession
from app.session.telemetry import RECORD_KEYS

log = logging.getLogger(__name__)


def records_csv(records: list[dict]) -> str:
    """Per-control-step records as CSV text: a header of the record keys, one row per step.

    Floats are written with full precision (``repr``), so the rows parse back to the same numbers."""
    if not records:
        return ""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=RECORD_KEYS, lineterminator="\n")
    writer.writeheader()
    for record in records:
        writer.writerow({k: ("" if v is None else v) for k, v in record.items()})
    return out.getvalue()


def episode_filename(episode: dict, prefix: str = "") -> str:
    """``<prefix>episode-<id>-<outcome>.csv`` (the outcome is ``unfinished`` while running)."""
    return f"{prefix}episode-{episode['id']:05d}-{episode['outcome'] or 'unfinished'}.csv"


class EpisodeRecorder:
    """Writes each finished episode of ``session`` to ``directory`` as CSV, from a worker thread.

    An episode is written once it is complete: when the next episode starts (a capture keeps
    recording through its post-capture time) or when :meth:`close` is called. File names
    carry the server's start time, so several runs can share one directory.
    """

    def __init__(self, session: LiveSession, directory: str | Path):
        self.session = session
        self.directory = Path(directory)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"--record {directory}: cannot make that folder ({exc.strerror})") from None
        self.prefix = time.strftime("%Y%m%d-%H%M%S-")
        self.written: list[Path] = []
        """Files written so far, oldest first."""
        self._pending: list[int] = []
        self._closed = False
        self._jobs: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._work, name="capturelab-recorder", daemon=True)
        self._thread.start()
        self._unsubscribe = session.subscribe(self._on_event)

    def _on_event(self, event: dict) -> None:
        with self._lock:
            if event["type"] == "episode_end":
                self._pending.append(event["episode"]["id"])
            elif event["type"] == "reset" and self._pending:
                ids, self._pending = self._pending, []
                self._jobs.put(ids)

    def _work(self) -> None:
        while True:
            ids = self._jobs.get()
            if ids is None:
                return
            for episode_id in ids:
                try:
                    self._write_finished(episode_id)
                except Exception:  # a full disk must not take the live server down
                    log.exception("could not record episode %s", episode_id)

    def _write_finished(self, episode_id: int) -> None:
        try:
            kept = self.session.episode(episode_id)
        except KeyError:
            log.warning("episode %s left the history before it was recorded", episode_id)
            return
        self._write(kept["episode"], kept["records"])

    def _write(self, episode: dict, records: list[dict]) -> None:
        path = self.directory / episode_filename(episode, self.prefix)
        tmp = path.with_suffix(".csv.part")
        tmp.write_text(records_csv(records), encoding="utf-8")
        tmp.replace(path)
        self.written.append(path)

    def close(self, timeout: float = 10.0) -> None:
        """Write what is still pending (the last finished episode, and the unfinished one as
        ``...-unfinished.csv``) and stop the worker (once; later calls do nothing)."""
        if self._closed:
            return
        self._closed = True
        self._unsubscribe()
        with self._lock:
            ids, self._pending = self._pending, []
        if ids:
            self._jobs.put(ids)
        self._jobs.put(None)
        self._thread.join(timeout)
        with self.session.lock:
            snapshot, records = self.session.snapshot(), self.session.records()
        if records and snapshot["outcome"] is None:
            self._write({"id": snapshot["episode_id"], "outcome": None}, records)
