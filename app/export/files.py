"""Files made from a recorded episode, one way for the command line, the web API and the panel:
an mp4 video or animated GIF of the 2-D scene (:mod:`app.export.scene2d`, :mod:`app.export.video`) or an
interactive 3-D replay page (:mod:`app.export.replay3d`).

:func:`export_format` checks an output name, :func:`write_export` writes the file (atomically:
nothing is left at the path on failure) and :func:`export_bytes` makes one in memory for a
download. Only one export is made at a time in a process (:data:`EXPORT_SLOT`): making one
takes a core for up to a minute, and a served playground must keep flying the live world.
"""

from __future__ import annotations

import tempfile
import threading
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
