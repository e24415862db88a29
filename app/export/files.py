"""Files made from a recorded episode, one way for the command line, the web API and the panel:
an mp4 video or animated GIF of the 2-D scene (:mod:`app.export.scene2d`, :mod:`app.export.video`) or an
interactive 3-D replay page (:mod:`app.export.replay3d`).

:func:`export_format` checks an output name, :func:`write_export` writes the file (atomically:
nothing is left at the path on failure) and :func:`export_bytes` makes one in memory for a
download. Only one export is made at a time in a process (:data:`EXPORT_SLOT`): making one
takes a core for up to a minute, and a served playground must keep flying the live world.
:data:`EXPORTS` keeps the last files made for downloads, so asking for one again costs nothing.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from app.export.frames import FRAME_RATE, RecordedEpisode
from app.export.replay3d import SUFFIX as REPLAY_SUFFIX
from app.export.replay3d import write_replay
from app.export.scene2d import DEFAULT_SIZE, SceneRenderer
from app.export.video import FORMATS as VIDEO_FORMATS
from app.export.video import output_format, write_video

FORMATS = (*VIDEO_FORMATS, REPLAY_SUFFIX)
"""Output file suffixes: the two videos and the interactive replay."""
MEDIA_TYPES = {".mp4": "video/mp4", ".gif": "image/gif", REPLAY_SUFFIX: "text/html; charset=utf-8"}
EXPORT_SLOT = threading.BoundedSemaphore(1)
"""Held while an export is made for the web API or the panel (see the module docstring)."""

Frames = Callable[[Iterable[np.ndarray]], Iterable[np.ndarray]]
"""Wraps the stream of rendered frames (a progress bar); the identity by default."""


def export_format(path: str | Path) -> str:
    """The format (``".mp4"``, ``".gif"`` or ``".html"``) of an output path whose folder exists;
    ValueError naming the path otherwise."""
    return output_format(path, FORMATS)


def frame_period(suffix: str, speed: float) -> float:
    """Simulated seconds between two recorded frames [s]: a video shows FRAME_RATE frames per
    second at ``speed``; a replay is recorded at FRAME_RATE of simulated time (its player has
    its own speed control)."""
    return (speed if suffix in VIDEO_FORMATS else 1.0) / FRAME_RATE


def write_export(
    episode: RecordedEpisode,
    path: str | Path,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    speed: float = 1.0,
    frames: Frames = lambda it: it,
) -> int:
    """Write ``episode`` (recorded every :func:`frame_period` of the format) to ``path``.

    Returns the number of video frames, or the replay's size [bytes]."""
    suffix = export_format(path)
    if suffix == REPLAY_SUFFIX:
        return write_replay(episode, path)
    renderer = SceneRenderer(*size)
    return write_video(frames(renderer.render(episode, speed)), path, FRAME_RATE, renderer.palette())


def export_bytes(episode: RecordedEpisode, suffix: str) -> bytes:
    """``episode`` as a file of format ``suffix`` (real time, default size), in memory."""
    with tempfile.TemporaryDirectory(prefix="capturelab-export-") as folder:
        path = Path(folder) / f"episode{suffix}"
        write_export(episode, path)
        return path.read_bytes()


EXPORTS_KEPT = 8
"""Downloads kept in memory (the oldest goes first): an mp4 of a 60 s episode is a few MB."""
EXPORT_WAIT_S = 180.0
"""Longest wait for the export slot of a caller that may wait [s] (an export takes up to a minute)."""


class ExportBusy(RuntimeError):
    """The export slot is taken by another export and this caller may not wait for it."""


def episode_key(summary: dict, records: list[dict], suffix: str) -> tuple[str, str]:
    """What identifies a download: its format and a digest of the episode's summary and records
    (ids repeat across worlds and a kept episode's records grow while its pair coasts)."""
    text = json.dumps([summary, len(records), records[-1] if records else None], sort_keys=True, default=str)
    return suffix, hashlib.sha256(text.encode()).hexdigest()


class ExportCache:
    """The last :data:`EXPORTS_KEPT` downloads made, by :func:`episode_key` (thread-safe)."""

    def __init__(self, kept: int = EXPORTS_KEPT):
        self.kept = kept
        self._files: OrderedDict[tuple, bytes] = OrderedDict()
        self._lock = threading.Lock()

    def _get(self, key: tuple) -> bytes | None:
        with self._lock:
            if key in self._files:
                self._files.move_to_end(key)
            return self._files.get(key)

    def get_or_make(self, key: tuple, make: Callable[[], bytes], *, wait: bool) -> bytes:
        """The file ``key`` from memory, else ``make()`` in :data:`EXPORT_SLOT` and kept. ``wait``:
        wait for the slot (up to :data:`EXPORT_WAIT_S`), else :class:`ExportBusy` while it is taken."""
        content = self._get(key)
        if content is not None:
            return content
        if not EXPORT_SLOT.acquire(blocking=wait, timeout=EXPORT_WAIT_S if wait else None):
            raise ExportBusy("another episode is being exported; try again when it is done")
        try:
            content = self._get(key)  # made by the export this one waited for
            if content is None:
                content = make()
                with self._lock:
                    self._files[key] = content
                    while len(self._files) > self.kept:
                        self._files.popitem(last=False)
            return content
        finally:
            EXPORT_SLOT.release()


EXPORTS = ExportCache()
"""The process's downloads (the web API's and the panel's)."""
