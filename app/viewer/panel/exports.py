"""The Episodes tab's downloads: pick a finished episode, then download it as an mp4 video or
as an interactive 3-D replay page (:mod:`app.export.files`, the same files as the web API's
``/api/episodes/{id}/video.mp4`` and ``/replay.html``).

The choice of episode is shared by the tabs (a control, like the panel's others); a download
goes to the tab that pressed the button alone, and any tab may press it (watching tabs too:
downloading changes nothing).
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from app.export.files import EXPORTS, ExportBusy, episode_key, export_bytes
from app.export.frames import episode_from_records
from app.session.limits import excerpt
from app.session.live import LiveSession

NONE_YET = "no finished episode yet"
DOWNLOADS = {".mp4": "Download mp4 video", ".html": "Download 3-D replay"}
"""Button labels per file format."""


def episode_label(summary: dict) -> str:
    """The dropdown's text for one finished episode."""
    return f"Episode {summary['id']} · {summary['outcome']} · {summary['duration']:.1f} s"


class EpisodeDownloads:
    """The download controls, built where the panel's context is (inside the Episodes tab)."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession):
        self.session = session
        self._ids: dict[str, int] = {}
        self.choice = gui.add_dropdown("Episode", (NONE_YET,), hint="The finished episode to download")
        self.buttons = {
            suffix: gui.add_button(label, icon=viser.Icon.DOWNLOAD, disabled=True)
            for suffix, label in DOWNLOADS.items()
        }

    @property
    def ids(self) -> dict[str, int]:
        """The dropdown's labels of the finished episodes listed, with their ids."""
        return dict(self._ids)

    def _checked_choice(self, value) -> str:
        """The rule of the dropdown: one of the episodes listed."""
        if value not in self._ids:
            raise ValueError(f"Episode: {excerpt(value)} is not a finished episode listed")
        return value

    def inputs(self) -> list[tuple[viser.GuiInputHandle, Callable[[object], object]]]:
        return [(self.choice, self._checked_choice)]

    def per_tab_inputs(self, pressed: Callable[[object], object]) -> list[tuple]:
        """The buttons, with the button rule ``pressed`` and their action on the pressing tab."""
        return [(button, pressed, self._downloader(suffix)) for suffix, button in self.buttons.items()]

    def refresh(self, episodes: list[dict]) -> None:
        """List the finished episodes (newest first), keeping the choice while it is listed."""
        labels = {episode_label(e): e["id"] for e in reversed(episodes)}
        if labels == self._ids:
            return
        self._ids = labels
        chosen = self.choice.value
        self.choice.options = tuple(labels) or (NONE_YET,)
        self.choice.value = chosen if chosen in labels else (next(iter(labels)) if labels else NONE_YET)
        for button in self.buttons.values():
            button.disabled = not labels

    def _downloader(self, suffix: str) -> Callable[[viser.ClientHandle], None]:
        def download(client: viser.ClientHandle) -> None:
            episode_id = self._ids.get(self.choice.value)
            if episode_id is None:
                client.add_notification("Nothing to download", NONE_YET, auto_close_seconds=4.0, color="yellow")
                return
            notice = client.add_notification(
                f"Preparing episode {episode_id}", DOWNLOADS[suffix], loading=True, with_close_button=False
            )
            try:
                data = self.session.episode(episode_id)
                summary, records = data["episode"], data["records"]
                content = EXPORTS.get_or_make(
                    episode_key(summary, records, suffix),
                    lambda: export_bytes(episode_from_records(summary, records), suffix),
                    wait=False,
                )
            except ExportBusy:
                notice.remove()
                client.add_notification(
                    "Busy", "Another episode is being exported; try again shortly.", auto_close_seconds=5.0
                )
                return
            except (KeyError, ValueError) as exc:
                notice.remove()
                client.add_notification("Not exported", str(exc), auto_close_seconds=6.0, color="red")
                return
            notice.remove()
            name = f"episode-{episode_id}-{data['episode']['outcome']}{suffix}"
            client.send_file_download(name, content, save_immediately=True)

        return download
