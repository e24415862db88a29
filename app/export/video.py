"""Writing frames to a video file: H.264 in mp4, or an animated GIF, with PyAV (which ships its
own FFmpeg libraries, so nothing is downloaded or looked up at run time).

:func:`write_video` streams RGB frames (height, width, 3) uint8 into ``path``. The file appears
only when it is complete: it is written to a hidden temporary file beside ``path`` and renamed
over it at the end; on any error (or Ctrl-C) the temporary file is removed and nothing is left.

* ``.mp4``: libx264, yuv420p (plays everywhere; width and height must be even), constant
  quality, the index at the front of the file so a browser can start playing a download early.
* ``.gif``: a 256-colour palette made of the colours the caller names (drawn exactly) plus an
  even colour cube for the rest (anti-aliased text); frame delays are whole hundredths of a
  second, spread so that the average rate is exactly ``fps``.

The checks of what a person types (:func:`output_format`, :func:`parse_size`, :func:`check_speed`)
raise ValueError naming the bad value.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from PIL import Image

FORMATS = (".mp4", ".gif")
"""Output file suffixes."""
MAX_SIZE = (3840, 2160)
"""The largest frame [px]."""
SPEED_RANGE = (0.25, 16.0)
"""Playback speeds, simulated seconds per second of video."""
MP4_CODEC = "libx264"
MP4_OPTIONS = {"preset": "veryfast", "crf": "20"}
"""x264 settings: "veryfast" keeps a 60 s episode's encoding well under a minute on one core;
constant rate factor 20 keeps thin lines and small text sharp."""
GIF_TIME_BASE = Fraction(1, 100)
"""GIF frame delays are counted in hundredths of a second."""
GIF_CUBE_LEVELS = 5
"""Levels per channel of the colour cube that fills a GIF palette after the named colours."""


def output_format(path: str | Path, formats: Sequence[str] = FORMATS) -> str:
    """The format (one of ``formats``: ``".mp4"`` or ``".gif"`` by default) of an output path
    whose folder exists."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in formats:
        raise ValueError(f"unsupported output file {str(path)!r}: its name must end in {' or '.join(formats)}")
    if not path.parent.is_dir():
        raise ValueError(f"output folder {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise ValueError(f"output file {str(path)!r} is a folder")
    return suffix


def parse_size(text: str) -> tuple[int, int]:
    """``"WIDTHxHEIGHT"`` in pixels (even numbers, at most :data:`MAX_SIZE`) as (width, height)."""
    parts = str(text).lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f"frame size {text!r} is not WIDTHxHEIGHT in pixels, e.g. 1280x720")
    width, height = (int(p) for p in parts)
    if width % 2 or height % 2:
        raise ValueError(f"frame size {text!r}: width and height must be even (H.264 halves the colour resolution)")
    if width > MAX_SIZE[0] or height > MAX_SIZE[1]:
        raise ValueError(f"frame size {text!r} is larger than {MAX_SIZE[0]}x{MAX_SIZE[1]}")
    return width, height


def check_speed(speed) -> float:
    """A playback speed within :data:`SPEED_RANGE` (simulated seconds per second of video)."""
    try:
        value = float(speed)
    except (TypeError, ValueError):
        raise ValueError(f"speed {speed!r} is not a number") from None
    if not (math.isfinite(value) and SPEED_RANGE[0] <= value <= SPEED_RANGE[1]):
        raise ValueError(f"speed {speed!r} is outside {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g}")
    return value


def gif_palette(colours: Sequence[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """256 palette colours: ``colours`` first (at most 256 - 5^3), then an even colour cube."""
    levels = np.linspace(0, 255, GIF_CUBE_LEVELS).round().astype(int)
    cube = [(int(r), int(g), int(b)) for r in levels for g in levels for b in levels]
    chosen = list(dict.fromkeys([tuple(int(v) for v in c) for c in colours] + cube))
    if len(chosen) > 256:
        raise ValueError(f"{len(colours)} named colours do not fit a GIF palette with the colour cube")
    return chosen + [chosen[-1]] * (256 - len(chosen))


def write_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    fps: float,
    palette: Sequence[tuple[int, int, int]] = (),
) -> int:
    """Encode ``frames`` (each (height, width, 3) uint8 RGB, all one size) into ``path`` (.mp4 or
    .gif, see the module docstring) at ``fps`` frames per second; ``palette`` names colours a GIF
    keeps exactly. Returns the number of frames written. ValueError for a bad path, a frame of
    another size or no frames at all; the file at ``path`` is then left as it was."""
    path = Path(path)
    suffix = output_format(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.part")
    count = 0
    try:
        with av.open(str(temporary), "w", format=suffix[1:], options=_muxer_options(suffix)) as container:
            encoder = _Mp4Encoder(container, fps) if suffix == ".mp4" else _GifEncoder(container, fps, palette)
            for frame in frames:
                encoder.add(np.ascontiguousarray(frame, dtype=np.uint8))
                count += 1
            if not count:
                raise ValueError(f"no frames to write to {str(path)!r}")
            encoder.finish()
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return count


def _muxer_options(suffix: str) -> dict[str, str]:
    return {"movflags": "+faststart"} if suffix == ".mp4" else {}


class _Encoder:
    """One video stream of ``container``, sized by the first frame."""

    def __init__(self, container, fps: float):
        self.container, self.fps = container, fps
        self.stream = None
        self.index = 0

    def _open(self, width: int, height: int) -> None:
        raise NotImplementedError

    def _frame(self, image: np.ndarray) -> av.VideoFrame:
        raise NotImplementedError

    def add(self, image: np.ndarray) -> None:
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"a frame must be (height, width, 3) RGB, got shape {image.shape}")
        height, width = image.shape[:2]
        if self.stream is None:
            self._open(width, height)
        elif (width, height) != (self.stream.width, self.stream.height):
            raise ValueError(
                f"frame {self.index} is {width}x{height}, the video {self.stream.width}x{self.stream.height}"
            )
        frame = self._frame(image)
        self.container.mux(self.stream.encode(frame))
        self.index += 1

    def finish(self) -> None:
        self.container.mux(self.stream.encode(None))


class _Mp4Encoder(_Encoder):
    def _open(self, width: int, height: int) -> None:
        if width % 2 or height % 2:
            raise ValueError(f"an mp4 frame must have an even width and height, got {width}x{height}")
        self.stream = self.container.add_stream(
            MP4_CODEC, rate=Fraction(self.fps).limit_denominator(1001), options=MP4_OPTIONS
        )
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "yuv420p"

    def _frame(self, image: np.ndarray) -> av.VideoFrame:
        frame = av.VideoFrame.from_ndarray(image, format="rgb24")
        frame.pts, frame.time_base = self.index, 1 / self.stream.average_rate
        return frame


class _GifEncoder(_Encoder):
    def __init__(self, container, fps: float, palette: Sequence[tuple[int, int, int]]):
        super().__init__(container, fps)
        colours = gif_palette(palette)
        self.palette_image = Image.new("P", (1, 1))
        self.palette_image.putpalette([v for c in colours for v in c])
        self.argb = np.column_stack([np.full(256, 255), np.array(colours)]).astype(np.uint8)

    def _open(self, width: int, height: int) -> None:
        self.stream = self.container.add_stream("gif", rate=Fraction(self.fps).limit_denominator(1001))
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "pal8"
        self.stream.time_base = self.stream.codec_context.time_base = GIF_TIME_BASE

    def _frame(self, image: np.ndarray) -> av.VideoFrame:
        indices = Image.fromarray(image).quantize(palette=self.palette_image, dither=Image.Dither.NONE)
        frame = av.VideoFrame.from_ndarray((np.asarray(indices), self.argb), format="pal8")
        frame.pts, frame.time_base = round(self.index / self.fps / GIF_TIME_BASE), GIF_TIME_BASE
        return frame
