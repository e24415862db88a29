"""Interactive 3-D replays: one self-contained HTML file that plays a recorded episode offline.

The playground's own scene (:class:`app.viewer.scene.bodies.PlaygroundScene`) is built on a private viser
server, viser's scene recorder (``get_scene_serializer``) is started after the top view is set,
and the scene is posed frame by frame from a :class:`app.export.frames.RecordedEpisode`, the
recorder's clock moved on by each frame's simulated time step (``insert_sleep``: it only moves
the clock, nothing waits). viser's bundled playback client, with the recording embedded, is
the file: it needs no server and no network, and has its own play/pause, time slider, speed
and orbiting camera.

The page also has a heads-up box (:func:`hud_html`): its title (the policy, the start and the
outcome), the time and the status at the instant shown (read from the player's time slider
every tenth of a second, the status from the recording's frames) and the legend of the colours.

The private server listens on a free loopback port only while the recording is made (well
under a second per simulated minute); it sends nothing anywhere and no tab steers anything
through it.
"""

from __future__ import annotations

import contextlib
import html
import io
import json
import os
import re
from pathlib import Path

from app.export.frames import RecordedEpisode

SUFFIX = ".html"
HUD_ID = "capturelab-replay-hud"
"""Id of the replay page's heads-up box (tests find it by this name)."""
STATUS_WORDS = {"mid_way": "mid-way", "off_table": "off the table", "timeout": "timed out"}
HUD_SCRIPT = """<script>(function () {
  const times = %(times)s, statuses = %(statuses)s, now = document.getElementById("%(id)s-now");
  setInterval(function () {
    const slider = document.querySelector("input[type=hidden]");
    const t = slider ? parseFloat(slider.value) || 0 : 0;
    let i = 0;
    while (i + 1 < times.length && times[i + 1] <= t + 1e-9) i++;
    now.textContent = "t = " + t.toFixed(1) + "\u00a0s \u00b7 " + statuses[i];
  }, 100);
})();</script>"""


def title(episode: RecordedEpisode) -> str:
    """The page's title: what was flown, from where, and how it ended."""
    ending = STATUS_WORDS.get(episode.outcome, episode.outcome) if episode.outcome else "cut short"
    when = episode.capture_time if episode.outcome == "captured" else episode.frames[-1].time
    return f"capturelab replay: {episode.policy} from {episode.start}, {ending} at t = {when:.1f}\u00a0s"


def hud_html(episode: RecordedEpisode) -> str:
    """The heads-up box of the replay page (see the module docstring), with its script."""
    from app.viewer.scene.bodies import COLOURS, LEGEND

    legend = "".join(
        f"<div><span style='color:#{r:02x}{g:02x}{b:02x}'>&#9632;</span> {html.escape(text)}</div>"
        for key, text in LEGEND
        for r, g, b in [COLOURS[key]]
    )
    statuses = [STATUS_WORDS.get(f.status, f.status.replace("_", " ")) for f in episode.frames]
    script = HUD_SCRIPT % {
        "times": json.dumps([round(f.time, 4) for f in episode.frames]),
        "statuses": json.dumps(statuses),
        "id": HUD_ID,
    }
    return (
        f"<div id='{HUD_ID}' style='position:fixed;top:8px;left:8px;z-index:10000;max-width:30em;padding:8px 12px;"
        "background:rgba(16,20,28,0.85);color:#fff;font:14px/1.35 sans-serif;border-radius:6px;pointer-events:none'>"
        f"<div style='font-weight:700'>{html.escape(title(episode))}</div>"
        f"<div id='{HUD_ID}-now'>t = {episode.frames[0].time:.1f}\u00a0s \u00b7 {statuses[0]}</div>"
        f"<details style='pointer-events:auto'><summary>Legend</summary>{legend}</details></div>{script}"
    )


def with_hud(page: str, episode: RecordedEpisode) -> str:
    """viser's playback page with the episode's title and heads-up box."""
    named = f"<title>{html.escape(title(episode))}</title>"
    page, found = re.subn(r"<title>.*?</title>", lambda m: named, page, count=1, flags=re.S)
    if not found:
        page = page.replace("<head>", "<head>" + named, 1)
    return page.replace("</body>", hud_html(episode) + "</body>", 1)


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
        return with_hud(recorder.as_html(), episode)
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
