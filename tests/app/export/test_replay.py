"""Interactive 3-D replays and the episode downloads: ``capturelab render --out FILE.html`` opens
from a file:// URL in Chromium with the network cut off, shows the scene and viser's time slider,
and seeking moves the bodies to the recorded state; the web API's video.mp4 and replay.html of a
finished live episode are playable files, and bad ids or names are refused."""

from __future__ import annotations

import io
import math
import re
import threading
import time
from pathlib import Path

import av
import httpx
import numpy as np
import pytest
from support.browser import choose, new_context, number_box
from support.sessions import NEAR_THE_EDGE, TEST_SESSION, finish_an_episode
from support.waiting import wait_until

from app.cli import main
from app.export.files import EXPORT_SLOT, export_format
from app.export.frames import FRAME_RATE, episode_from_records, record_episode
from app.export.replay3d import HUD_ID, title
from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_STEPS_PER_REQUEST
from app.viewer.panel.exports import episode_label
from policies.registry import load_policy
from sim import params as P

DURATION = 6.0
"""Simulated seconds of the replayed IC 2 episode [s]."""
EMBED = "window.__VISER_EMBED_DATA__"
JS_NODE_XY = "(name) => { const n = window.__viserMutable?.nodeRefFromName?.[name]; return n ? [n.position.x, n.position.y] : null; }"


@pytest.fixture(scope="module")
def replay_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "ic2.html"
    assert main(["render", "--policy", "d4pg", "--start", "ic2", "--duration", str(DURATION), "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def recorded():
    return record_episode(load_policy("d4pg"), "ic2", frame_period=1 / FRAME_RATE, duration=DURATION)


def test_the_replay_is_one_page_with_the_recording_embedded(replay_file):
    html = replay_file.read_text()
    assert html.count(EMBED) == 1
    assert not re.search(r"""(src|href)=["']https?://""", html), "the page must load nothing from the network"
    assert replay_file.stat().st_size < 5e6
    assert not list(replay_file.parent.glob(".*")), "no temporary file left beside it"


@pytest.mark.browser
def test_replay_opens_offline_and_seeking_shows_the_recorded_state(chromium, replay_file, recorded):
    context = new_context(chromium, viewport={"width": 1000, "height": 700}, offline=True)
    remote = []
    context.route("http*://**", lambda route: (remote.append(route.request.url), route.abort()))
    try:
        page = context.new_page()
        page.goto(replay_file.resolve().as_uri())
        page.wait_for_function(f"() => ({JS_NODE_XY})('/chaser') !== null", timeout=20_000)
        track = page.locator(".mantine-Slider-root")
        track.wait_for(state="visible", timeout=20_000)  # viser's playback bar has its time slider
        box = track.bounding_box()
        seen = []
        for share in (0.2, 0.8):

            def shown(share=share):
                """The replay's time if the bodies are drawn where the recording has them then."""
                t = float(page.locator("input[type=hidden]").first.input_value())
                frame = max((f for f in recorded.frames if f.time <= t + 1e-9), key=lambda f: f.time)
                chaser, target = page.evaluate(JS_NODE_XY, "/chaser"), page.evaluate(JS_NODE_XY, "/target")
                at = np.allclose(chaser, frame.q[:2], atol=1e-3) and np.allclose(
                    target, frame.target_pose[:2], atol=1e-3
                )
                return (t, frame) if at and abs(t - share * DURATION) < 0.15 * DURATION else None

            for _ in range(3):  # a click while the player is still starting up may be lost
                page.mouse.click(box["x"] + share * box["width"], box["y"] + box["height"] / 2)  # seeking pauses
                found = wait_until(shown, timeout=5.0)
                if found:
                    break
            t, frame = found or pytest.fail(f"the bodies never showed the state at {share:.0%}")
            seen.append((t, frame.q[:2]))
        assert seen[1][0] - seen[0][0] > 0.4 * DURATION
        assert np.linalg.norm(np.subtract(seen[1][1], seen[0][1])) > 0.02, "the chaser moved between the two times"
        now = page.locator(f"#{HUD_ID}-now")  # the heads-up box follows the player's time
        assert wait_until(lambda: now.inner_text().startswith(f"t = {seen[1][0]:.1f}"), timeout=5.0), now.inner_text()
        assert page.title() == title(recorded) and title(recorded).startswith(f"capturelab replay: {recorded.policy}")
        assert page.locator(f"#{HUD_ID} details").get_by_text("combined centre of mass").count() == 1, "the legend"
        assert remote == []
    finally:
        context.close()


def test_render_refuses_an_unsupported_name_and_leaves_nothing(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--start", "ic2", "--out", str(tmp_path / "replay.htm")])
    assert exc.value.code == 2
    assert "must end in .mp4 or .gif or .html" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert export_format(tmp_path / "Replay.HTML") == ".html"


def test_live_records_become_frames_exact_at_every_step():
    steps = 6
    t = P.CONTROL_DT * np.arange(1, steps + 1)
    records = [
        {
            **{k: float(np.sin(ti + j)) for j, k in enumerate(("x_c", "y_c", "q_c", "q1", "q2", "q3"))},
            **{k: float(np.cos(ti + j)) for j, k in enumerate(("xd_c", "yd_c", "qd_c", "qd1", "qd2", "qd3"))},
            "x_t": 2.0,
            "y_t": 1.0,
            "q_t": 0.1 * ti,
            "xd_t": 0.0,
            "yd_t": 0.0,
            "qd_t": 0.1,
            "time": float(ti),
            "status": "captured" if i == steps - 1 else "approaching",
            "measured_spin": None,
        }
        for i, ti in enumerate(t)
    ]
    summary = {
        "id": 3,
        "initial_condition": "ic1",
        "seed": None,
        "policy": "zero",
        "outcome": "captured",
        "capture_time": float(t[-1]),
        "post_capture_rate_predicted": 0.1,
    }
    episode = episode_from_records(summary, records)
    assert len(episode.frames) == round((t[-1] - t[0]) * FRAME_RATE) + 1
    by_time = {round(f.time, 6): f for f in episode.frames}
    for r in records:
        f = by_time[round(r["time"], 6)]
        np.testing.assert_allclose(f.q, [r[k] for k in ("x_c", "y_c", "q_c", "q1", "q2", "q3")], atol=1e-12)
    assert episode.frames[-1].captured and not episode.frames[0].captured
    with pytest.raises(ValueError, match="one control step apart"):
        episode_from_records(summary, [records[0], records[2]])
    with pytest.raises(ValueError, match="no control steps"):
        episode_from_records(summary, [])


@pytest.mark.slow
@pytest.mark.playground()
def test_api_serves_a_finished_episode_as_mp4_and_replay(playground):
    with httpx.Client(base_url=playground.url, timeout=120.0) as api:
        summary = finish_an_episode(api)
        base = f"/api/episodes/{summary['id']}"

        reply = api.get(f"{base}/video.mp4")
        assert reply.status_code == 200 and reply.headers["content-type"] == "video/mp4"
        assert f"episode-{summary['id']}-off_table.mp4" in reply.headers["content-disposition"]
        with av.open(io.BytesIO(reply.content)) as container:
            stream = container.streams.video[0]
            assert (stream.width, stream.height) == (1280, 720) and stream.average_rate == FRAME_RATE
            pictures = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        span = summary["duration"] - P.CONTROL_DT  # from the first step's end to the last
        assert len(pictures) == round(span * FRAME_RATE) + 1
        assert np.abs(pictures[0].astype(int) - pictures[-1]).sum(-1).max() > 100, "the chaser moved"

        began = time.monotonic()
        again = api.get(f"{base}/video.mp4")
        assert time.monotonic() - began < 1.0 and again.content == reply.content, "the second request is kept's"

        reply = api.get(f"{base}/replay.html")
        assert reply.status_code == 200 and reply.headers["content-type"].startswith("text/html")
        assert reply.text.count(EMBED) == 1 and "attachment" in reply.headers["content-disposition"]

        for bad in ("987654", "-1"):
            assert api.get(f"/api/episodes/{bad}/video.mp4").status_code == 404
            assert api.get(f"/api/episodes/{bad}/replay.html").status_code == 404
        for bad in ("abc", "1.5", "..%2Fetc"):
            assert api.get(f"/api/episodes/{bad}/replay.html").status_code in (404, 422)
        assert api.get(base + "/video.mp4", headers={"Host": "evil.example"}).status_code == 403


@pytest.mark.browser
@pytest.mark.playground()
def test_episodes_tab_downloads_the_chosen_episode(playground, playground_page):
    page = playground_page
    with httpx.Client(base_url=playground.url, timeout=30.0) as api:
        summary = finish_an_episode(api)
    page.get_by_role("tab", name="Episodes").click()
    choice = page.get_by_role("combobox", name="Episode")
    assert wait_until(lambda: choice.input_value().startswith(f"Episode {summary['id']} · off_table"), timeout=15.0)
    button = page.get_by_role("button", name="Download 3-D replay")
    assert wait_until(button.is_enabled, timeout=5.0)
    with page.expect_download(timeout=60_000) as download:
        button.click()
    assert download.value.suggested_filename == f"episode-{summary['id']}-off_table.html"
    html = Path(download.value.path()).read_text(encoding="utf-8")
    assert html.count(EMBED) == 1


JS_PIN_SHOWN = "() => window.__viserMutable?.nodeRefFromName?.['/pin']?.visible === true"


@pytest.mark.browser
@pytest.mark.playground()
def test_scrubbing_to_the_capture_shows_the_pin_and_leaving_returns_to_the_live_world(playground, playground_page):
    page, session = playground_page, playground.session
    page.set_default_timeout(90_000)  # software WebGL on a busy machine answers clicks slowly
    session.set_policy("d4pg")
    ic2 = session.reset("ic2")["episode_id"]
    session.set_speed(10.0)
    ended = lambda: [e for e in session.episodes() if e["id"] == ic2]  # noqa: E731 (an IC 1 episode may have timed out while the tab opened)
    assert wait_until(ended, timeout=60.0), "the IC 2 episode ends"
    summary = ended()[0]
    assert summary["outcome"] == "captured"
    records = session.episode(summary["id"])["records"]
    pinned = next(r for r in records if r["status"] == "captured")  # the first step's end after the capture

    session.set_policy("zero")
    session.set_speed(1.0)
    session.reset("ic1")  # a new live episode, running
    page.get_by_role("tab", name="Episodes").click()
    choice = page.get_by_role("combobox", name="Episode")
    assert wait_until(lambda: choice.input_value().startswith("Episode "), timeout=15.0)
    choose(page, "Episode", episode_label(summary))  # the IC 1 episode may be listed too
    assert wait_until(lambda: choice.input_value().startswith(f"Episode {summary['id']} · captured"), timeout=15.0)
    page.get_by_role("button", name="Replay", exact=True).click()
    assert wait_until(lambda: session.snapshot()["paused"], timeout=10.0), "the live world pauses"
    live_time = session.snapshot()["time"]

    box = number_box(page, "Time [s]")
    box.fill(f"{pinned['time']:.3f}")
    box.press("Enter")

    def shown():
        xy = page.evaluate(JS_NODE_XY, "/chaser")
        return page.evaluate(JS_PIN_SHOWN) and np.allclose(xy, (pinned["x_c"], pinned["y_c"]), atol=1e-3)

    # the scrub is a round trip through the tab, the server and the tab's next frame: slow on a loaded machine
    assert wait_until(shown, timeout=30.0), "the scene shows the recorded state at the capture, with the pin"
    assert wait_until(page.get_by_text(f"t = {pinned['time']:.2f} s").is_visible, timeout=30.0), (
        "the time readout follows"
    )
    plots = playground.viewer.gui.plots.plots
    assert wait_until(lambda: cursor_at(plots["rates"].data) == pytest.approx(pinned["time"]), timeout=10.0)
    x, target, chaser, combined, _ = (np.asarray(c) for c in plots["rates"].data)
    at = np.flatnonzero(np.isclose(x, pinned["time"], rtol=0, atol=1e-6))
    assert len(at) == 3, "the step's sample and the cursor's two sit at the instant shown"
    np.testing.assert_allclose(chaser[at], math.degrees(pinned["qd_c"]), rtol=1e-6)
    np.testing.assert_allclose(target[at], math.degrees(pinned["qd_t"]), rtol=1e-6)
    np.testing.assert_allclose(combined[at], math.degrees(pinned["post_capture_rate"]), rtol=1e-6)
    distance = plots["distance"].data
    assert cursor_at(distance) == pytest.approx(pinned["time"])
    np.testing.assert_allclose(
        distance[1][np.isclose(distance[0], pinned["time"], rtol=0, atol=1e-6)], pinned["docking_distance"]
    )
    replayed = session.episode(summary["id"])["records"]  # with the coast after the capture
    assert len(x) == len(replayed) + 2, "the whole replayed episode is plotted"
    earlier = records[len(records) // 3]
    box.fill(f"{earlier['time']:.3f}")
    box.press("Enter")
    assert wait_until(lambda: cursor_at(plots["momentum"].data) == pytest.approx(earlier["time"]), timeout=10.0)
    m = plots["momentum"].data
    np.testing.assert_allclose(
        m[3][np.isclose(m[0], earlier["time"], rtol=0, atol=1e-6)], earlier["h_total"], rtol=1e-6
    )
    time.sleep(0.5)
    assert session.snapshot()["time"] == live_time, "the live world waits while the replay is shown"

    page.get_by_role("button", name="Back to live").click()
    assert wait_until(lambda: not session.snapshot()["paused"], timeout=10.0), "it runs again"
    if session.snapshot()["outcome"] is None:  # (on a busy machine the IC 1 episode may have timed out meanwhile)
        assert wait_until(lambda: session.snapshot()["time"] > live_time + 0.2, timeout=10.0), "it runs on from there"
    live = session.frame()
    assert wait_until(
        lambda: (
            np.allclose(page.evaluate(JS_NODE_XY, "/chaser"), live.q[:2], atol=1e-3) and not page.evaluate(JS_PIN_SHOWN)
        ),
        timeout=10.0,
    ), "the scene shows the live world again"
    assert wait_until(lambda: cursor_at(plots["rates"].data) is None, timeout=10.0), "the live plots have no cursor"


def cursor_at(columns) -> float | None:
    """Where a plot's cursor (its last column) is drawn [s], or None when it is not."""
    x, cursor = np.asarray(columns[0]), np.asarray(columns[-1])
    shown = np.flatnonzero(np.isfinite(cursor))
    if len(shown) == 0:
        return None
    assert len(shown) == 2 and x[shown[0]] == x[shown[1]] and cursor[shown[0]] < cursor[shown[1]], "one vertical line"
    return float(x[shown[0]])


@pytest.mark.playground()
def test_seeking_back_drops_the_trail_points_after_the_instant_shown(playground):
    """The end-effector's trail in a replay holds only points it passed up to the instant shown."""
    from sim.kinematics import end_effector

    viewer = playground.viewer
    with httpx.Client(base_url=playground.url, timeout=30.0) as api:
        summary = finish_an_episode(api)
    scrubber = viewer.gui.episodes.replay.scrubber
    episode = scrubber.enter(summary["id"])
    arrays = episode.arrays()
    times, ee = arrays["time"], end_effector(arrays["q"])  # (F,), (F, 2): where the trail's points come from
    trail = viewer.scene.ee_trail

    def drawn(index: int) -> bool:
        """Whether the scene shows frame ``index`` now."""
        return np.allclose(viewer.scene.bodies.chaser.position[:2], arrays["q"][index, :2], atol=1e-12)

    def sent_points() -> np.ndarray:
        """The trail's points as the browsers are sent them (segments (K, 2, 3), float32)."""
        return np.asarray(trail.handle.points).reshape(-1, 3)[:, :2]

    for index in np.linspace(0, len(times) - 1, 12).astype(int):  # scrub forward: the trail grows
        scrubber.seek(times[index])
        assert wait_until(lambda index=index: drawn(index), timeout=5.0)
    assert len(trail.points) >= 5
    grown = len(trail.points)
    back = len(times) // 3
    scrubber.seek(times[back])
    assert wait_until(lambda: drawn(back) and len(sent_points()) < 2 * grown - 2, timeout=5.0)
    assert max(trail.times) <= times[back] + 1e-9
    for point in sent_points():
        nearest = np.linalg.norm(ee[: back + 1] - point, axis=1).min()
        assert nearest < 1e-5, f"trail point {point} is not where the end-effector was up to {times[back]:.2f} s"
    scrubber.leave()


@pytest.mark.playground()
def test_playback_runs_at_the_chosen_rate_and_the_current_episode_can_be_replayed(playground):
    from app.viewer.scrubber import Scrubber

    session = playground.session
    time.sleep(1.0)  # the live IC 1 episode has a few control steps
    scrubber = Scrubber(session)
    episode = scrubber.enter(None)  # the current episode: it pauses
    assert session.snapshot()["paused"] and episode.outcome is None
    start = scrubber.scene_frame().time
    scrubber.rate = 0.25
    scrubber.play(True)
    began = time.monotonic()
    time.sleep(0.4)
    shown = scrubber.scene_frame().time
    elapsed = time.monotonic() - began
    assert shown - start == pytest.approx(0.25 * elapsed, abs=2 / FRAME_RATE)
    scrubber.seek(1e9)
    assert scrubber.scene_frame() is episode.frames[-1]
    scrubber.leave()
    assert scrubber.frame() is None and not session.snapshot()["paused"]


def test_the_instructor_waits_for_someone_elses_export_and_is_never_refused():
    token = "export-test-token"
    good = {"Authorization": f"Bearer {token}"}
    with (
        PlaygroundServer(ServerOptions(token=token), **TEST_SESSION) as server,
        httpx.Client(base_url=server.url, headers=good, timeout=180.0) as instructor,
        httpx.Client(base_url=server.url, timeout=60.0) as watcher,
    ):
        instructor.post("/api/pause")
        start = {**NEAR_THE_EDGE, "qd_t_deg_per_s": 7.0}  # an episode no other test exported
        assert instructor.post("/api/reset", json={"initial_conditions": start}).status_code == 200
        push = {"kind": "impulse", "body": "chaser", "impulse_x": -1.0, "impulse_y": 0.0}
        assert instructor.post("/api/perturb", json=push).status_code == 200
        episode_id = instructor.post("/api/step", json={"steps": MAX_STEPS_PER_REQUEST}).json()["state"]["episode_id"]
        path = f"/api/episodes/{episode_id}/replay.html"
        replies = {}
        assert EXPORT_SLOT.acquire(timeout=60), "another export (held here) is being made"
        try:
            asking = threading.Thread(target=lambda: replies.setdefault("instructor", instructor.get(path)))
            asking.start()
            busy = watcher.get(path)
            assert busy.status_code == 503 and "another episode is being exported" in busy.json()["detail"]
            time.sleep(0.5)
            assert "instructor" not in replies, "the instructor waits, not refused"
        finally:
            EXPORT_SLOT.release()
        asking.join(120)
        assert replies["instructor"].status_code == 200 and replies["instructor"].text.count(EMBED) == 1
        kept = watcher.get(path)  # made once: a watcher gets the kept file, whoever asked first
        assert kept.status_code == 200 and kept.content == replies["instructor"].content
        assert instructor.post("/api/reset", json={"preset": "ic1"}).status_code == 200
        assert instructor.post("/api/resume").status_code == 200
        t0 = server.session.time
        assert wait_until(lambda: server.session.time > t0, timeout=10), "the world still steps"
