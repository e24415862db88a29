"""Interactive 3-D replays: one self-contained HTML file that plays a recorded episode offline.

The playground's own scene (:class:`app.viewer.scene.bodies.PlaygroundScene`) is built on a private viser
server, viser's scene recorder (``get_scene_serializer``) is started after the top view is set,
and the scene is posed frame by frame from a :class:`app.export.frames.RecordedEpisode`, the
recorder's clock moved on by each frame's simulated time step (``insert_sleep``: it only moves
the clock, nothing waits). viser's bundled playback client, with the recording embedded, is
the file: it needs no server and no network, and has its own play/pause, time slider, speed
and orbiting camera.

The private server listens on a free loopback port only while the recording is made (well
under a second per simulated minute); it sends nothing anywhere and no tab steers anything
through it.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

from app.export.frames import RecordedEpisode

SUFFIX = ".html"


def replay_html(episode: RecordedEpisode) -> str:
    """The episode as one HTML page playing it in 3-D at real time (simulated seconds)."""
    import viser  # the viewer's packages load only when a replay is made

    from app.viewer.scene.bodies import PlaygroundScene

    with contextlib.redirect_stdout(io.StringIO()):  # viser prints its URL banner even when not verbose
        server = viser.ViserServer(host="127.0.0.1", port=0, label="capturelab replay", verbose=False)
    try:
        scene = PlaygroundScene(server)
        scene.set_top_view()
        recorder = server.get_scene_serializer()
        previous = episode.frames[0].time
        for frame in episode.frames:
            recorder.insert_sleep(max(frame.time - previous, 0.0))
            previous = frame.time
            scene.update(frame, now=frame.time)
        return recorder.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def write_replay(episode: RecordedEpisode, path: str | Path) -> int:
    """Write :func:`replay_html` of ``episode`` to ``path`` atomically (a hidden temporary file
    beside it, renamed over it; removed on any error). Returns the file's size [bytes]."""
    path = Path(path)
    data = replay_html(episode).encode()
    partial = path.with_name(f".{path.name}.partial")
    try:
        partial.write_bytes(data)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return len(data)
