"""Video export: the headless recorder (frames at a fixed rate, the same episode as the simulators'
own stepping), the 2-D renderer (the bodies drawn where they are, the capture pin), the mp4 and GIF
files decoded with PyAV (frame count, size, rate, duration, motion), nothing left behind on
failure, and ``capturelab render``'s checks of what is typed."""

from __future__ import annotations

import math

import av
import numpy as np
import pytest
from PIL import Image, ImageDraw

from app.cli import main
from app.export.frames import FRAME_RATE, hermite, parse_start, record_episode
from app.export.scene2d import SQUARE, SceneRenderer, posed
from app.export.video import write_video
from app.viewer.scene.bodies import COLOURS
from policies.registry import load_policy
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.kinematics import end_effector, end_effector_velocity
from sim.twin import TwinWorld

SPEED = 4.0
"""The shared episode plays at 4x: 14 simulated seconds in 3.5 s of video."""
SHARED_START = "4"
"""The shared episode's start, a Table 3 draw the shipped policy captures at about 11 s in the twin
(from Table 4 IC 2 it lets the port pass once and captures at about 41 s)."""


@pytest.fixture(scope="module")
def policy():
    return load_policy("d4pg")


@pytest.fixture(scope="module")
def episode(policy):
    return record_episode(policy, SHARED_START, sim="pymunk", frame_period=SPEED / FRAME_RATE, duration=14.0)


@pytest.fixture(scope="module")
def renderer():
    return SceneRenderer()


@pytest.fixture(scope="module")
def pictures(episode, renderer):
    return [frame.copy() for frame in renderer.render(episode, SPEED)]


def decode(path):
    """(frames: the first and the last as (H, W, 3) uint8, frame count, the stream's rate, the
    container's duration [s])."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        count, first, last = 0, None, None
        for frame in container.decode(video=0):
            first = first if first is not None else frame.to_ndarray(format="rgb24")
            last, count = frame, count + 1
        return (first, last.to_ndarray(format="rgb24")), count, stream.average_rate, container.duration / 1e6


def region_mask(renderer: SceneRenderer, corners_m: np.ndarray) -> np.ndarray:
    """Pixels inside the polygon with table-frame corners (K, 2) [m], as an (H, W) bool mask."""
    mask = Image.new("1", (renderer.width, renderer.height), 0)
    ImageDraw.Draw(mask).polygon([tuple(p) for p in renderer.to_pixels(corners_m)], fill=1)
    return np.asarray(mask)


def share_of_colour(picture: np.ndarray, mask: np.ndarray, colour, tolerance: int = 60) -> float:
    """The share of the masked pixels within ``tolerance`` (sum of |dRGB|) of ``colour``."""
    distance = np.abs(picture[mask].astype(int) - np.array(colour)).sum(-1)
    return float((distance <= tolerance).mean())


def inner_square(pose) -> np.ndarray:
    """The middle 70 % of a platform square at ``pose`` (3,) [m, rad], corners (4, 2) [m]."""
    return posed(np.asarray(pose, dtype=float)[None], 0.7 * SQUARE)[0]


# ---------------------------------------------------------------------------------------
# recording
def test_twin_frames_are_the_episode_that_step_flies(policy):
    """Sampling at 30 fps splits the physics at guidance boundaries: every 6th frame is bit for bit the
    state TwinWorld.step reaches after that many 0.2 s steps."""
    recorded = record_episode(policy, "ic2", sim="pymunk", duration=2.0)
    assert len(recorded.frames) == 61
    times = np.array([f.time for f in recorded.frames])
    assert np.abs(times - np.arange(61) / FRAME_RATE).max() <= 0.5e-3 + 1e-12
    world = TwinWorld()
    obs = world.reset(InitialConditions.table4("ic2"))
    for step in range(1, 11):
        obs, *_ = world.step(policy(obs[None])[0])
        frame = recorded.frames[6 * step]
        q, qd, tp, tv = world.generalised_state()
        assert frame.time == pytest.approx(step * P.CONTROL_DT, abs=1e-12)
        np.testing.assert_array_equal(frame.q, q)
        np.testing.assert_array_equal(frame.qd, qd)
        np.testing.assert_array_equal(frame.target_pose, tp)
        np.testing.assert_array_equal(frame.target_vel, tv)
    assert recorded.outcome is None  # cut short by the duration


def test_analytic_frames_interpolate_between_the_env_steps(policy):
    recorded = record_episode(policy, "7", sim="analytic", duration=3.0)
    assert len(recorded.frames) == 91 and recorded.start == "seed 7"
    env = CaptureEnv(1)
    obs = env.reset(seed=7)
    for step in range(1, 16):
        obs, *_ = env.step(policy(obs))
        np.testing.assert_allclose(recorded.frames[6 * step].q, env.q[0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(recorded.frames[6 * step].qd, env.qd[0], rtol=1e-12, atol=1e-15)
    # in between, the end-effector moves smoothly: no frame-to-frame step beyond what its recorded speed at
    # the two frames covers in one frame period (a frame held and then jumped at the env steps would be ~6x)
    arrays = recorded.arrays()
    ee = end_effector(arrays["q"])
    speed = np.linalg.norm(end_effector_velocity(arrays["q"], arrays["qd"]), axis=-1)
    step = np.linalg.norm(np.diff(ee, axis=0), axis=-1)
    assert (step <= 1.25 * np.maximum(speed[:-1], speed[1:]) / FRAME_RATE + 1e-9).all()


def test_hermite_is_exact_for_a_cubic():
    t = np.linspace(0.0, 1.0, 31)
    samples = np.arange(6) * 0.2

    def f(x):
        return (x**3 - 2 * x + 1)[:, None]

    def fd(x):
        return (3 * x**2 - 2)[:, None]

    value, rate = hermite(t, 0.2, f(samples), fd(samples))
    np.testing.assert_allclose(value, f(t), atol=1e-12)
    np.testing.assert_allclose(rate, fd(t), atol=1e-12)


@pytest.mark.slow
def test_a_captured_twin_episode_coasts_then_stops(policy):
    recorded = record_episode(policy, "ic2", sim="pymunk", frame_period=0.5, post_capture_s=2.0)
    assert recorded.outcome == "captured"
    assert recorded.frames[-1].time == pytest.approx(recorded.capture_time + 2.0, abs=0.5)
    after = [f for f in recorded.frames if f.captured]
    assert after and all(f.status == "captured" and f.measured_spin is not None for f in after)
    assert after[-1].measured_spin == pytest.approx(recorded.capture_spin, abs=math.radians(0.05))


def test_parse_start_names_the_bad_value():
    assert parse_start("IC3")[0] == "ic3"
    assert parse_start("12")[1:] == (None, 12)
    for bad in ("ic4", "-1", "1.5", ""):
        with pytest.raises(ValueError, match=repr(bad).replace("(", r"\(")):
            parse_start(bad)


# ---------------------------------------------------------------------------------------
# drawing
def test_frames_show_the_bodies_where_they_are(episode, renderer, pictures):
    assert len(pictures) == len(episode.frames) and pictures[0].shape == (720, 1280, 3)
    first, last = episode.frames[0], episode.frames[-1]
    moved = np.linalg.norm(last.q[:2] - first.q[:2])
    assert moved > P.PLATFORM_SIDE  # the chaser has left the square it started in
    for picture, frame in ((pictures[0], first), (pictures[-1], last)):
        assert share_of_colour(picture, region_mask(renderer, inner_square(frame.q[:3])), COLOURS["chaser"], 0) > 0.8
        assert (
            share_of_colour(picture, region_mask(renderer, inner_square(frame.target_pose)), COLOURS["target"], 0) > 0.8
        )
    start_region = region_mask(renderer, inner_square(first.q[:3]))
    assert share_of_colour(pictures[-1], start_region, COLOURS["chaser"], 0) < 0.2


def test_the_pin_appears_at_the_end_effector_on_capture(episode, renderer, pictures):
    captured = [i for i, f in enumerate(episode.frames) if f.captured]
    assert captured and captured[0] > 0
    for i in (captured[0] - 1, captured[0], len(pictures) - 1):
        x, y = np.round(renderer.to_pixels(end_effector(episode.frames[i].q[None])[0])).astype(int)
        expected = COLOURS["pin"] if episode.frames[i].captured else COLOURS["end_effector"]
        assert tuple(pictures[i][y, x]) == expected


def test_the_panel_follows_time_and_status(renderer, pictures):
    panel = np.s_[:, renderer.panel_x :]
    assert np.any(pictures[0][panel] != pictures[1][panel])  # the clock
    assert np.any(pictures[-1][panel] != pictures[0][panel])


def test_renderer_refuses_a_frame_too_small_or_narrow_for_its_panel():
    with pytest.raises(ValueError, match="100x60"):
        SceneRenderer(100, 60)
    with pytest.raises(ValueError, match="720x1280 px leaves the readout panel too narrow"):
        SceneRenderer(720, 1280)


# ---------------------------------------------------------------------------------------
# encoding
@pytest.mark.slow
def test_mp4_decodes_to_the_recorded_frames(tmp_path, episode, renderer, pictures):
    path = tmp_path / "episode.mp4"
    assert write_video(iter(pictures), path, FRAME_RATE) == len(pictures)
    (start, end), count, rate, duration = decode(path)
    assert count == len(pictures) and start.shape == end.shape == (720, 1280, 3)
    assert rate == 30 and duration == pytest.approx(count / FRAME_RATE, abs=1.01 / FRAME_RATE)
    first, last = episode.frames[0], episode.frames[-1]
    for picture, frame in ((start, first), (end, last)):
        assert share_of_colour(picture, region_mask(renderer, inner_square(frame.q[:3])), COLOURS["chaser"]) > 0.8
        assert share_of_colour(picture, region_mask(renderer, inner_square(frame.target_pose)), COLOURS["target"]) > 0.8
    assert share_of_colour(end, region_mask(renderer, inner_square(first.q[:3])), COLOURS["chaser"]) < 0.2
    for decoded, drawn in ((start, pictures[0]), (end, pictures[-1])):
        assert np.abs(decoded.astype(int) - drawn).mean() < 3  # close to what was drawn


def test_gif_decodes_to_the_recorded_frames(tmp_path, episode):
    small = SceneRenderer(640, 360)
    path = tmp_path / "episode.gif"
    assert write_video(small.render(episode, SPEED), path, FRAME_RATE, small.palette()) == len(episode.frames)
    (start, end), count, _, duration = decode(path)
    assert count == len(episode.frames) and start.shape == end.shape == (360, 640, 3)
    assert duration == pytest.approx(count / FRAME_RATE, abs=0.011)  # delays in hundredths, 30 fps on average
    first, last = episode.frames[0], episode.frames[-1]
    for picture, frame in ((start, first), (end, last)):
        assert share_of_colour(picture, region_mask(small, inner_square(frame.q[:3])), COLOURS["chaser"], 0) > 0.8
    assert share_of_colour(end, region_mask(small, inner_square(first.q[:3])), COLOURS["chaser"], 0) < 0.2


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_failed_write_leaves_no_file_and_the_old_one_intact(tmp_path, suffix):
    path = tmp_path / f"clip{suffix}"
    path.write_bytes(b"an earlier video")

    def frames():
        for _ in range(5):
            yield np.zeros((180, 320, 3), np.uint8)
        raise RuntimeError("the renderer failed")

    with pytest.raises(RuntimeError, match="renderer failed"):
        write_video(frames(), path, FRAME_RATE)
    with pytest.raises(ValueError, match="frame 1 is 322x180"):
        write_video(iter([np.zeros((180, 320, 3), np.uint8), np.zeros((180, 322, 3), np.uint8)]), path, FRAME_RATE)
    with pytest.raises(ValueError, match="no frames"):
        write_video(iter([]), path, FRAME_RATE)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    assert path.read_bytes() == b"an earlier video"


# ---------------------------------------------------------------------------------------
# the command
@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--policy", "no-such-policy"], "no-such-policy"),
        (["--start", "ic4"], "ic4"),
        (["--start", "-3"], "-3"),
        (["--speed", "0"], "0"),
        (["--speed", "nan"], "nan"),
        (["--speed", "fast"], "fast"),
        (["--size", "1281x720"], "1281x720"),
        (["--size", "big"], "big"),
        (["--size", "600x400"], "600x400"),
        (["--size", "720x1280"], "720x1280"),
        (["--size", "8000x4000"], "8000x4000"),
        (["--duration", "-1"], "-1"),
        (["--sim", "mujoco"], "mujoco"),
        (["--out", "{tmp}/clip.avi"], "clip.avi"),
        (["--out", "{tmp}/clip.htm"], "clip.htm"),
        (["--out", "{tmp}/missing/clip.html"], "missing"),
        (["--out", "{tmp}/missing/clip.mp4"], "missing"),
    ],
)
def test_render_refuses_bad_input_with_status_2(tmp_path, capsys, args, named):
    argv = ["render", "--start", "ic2", "--duration", "1", "--out", str(tmp_path / "clip.mp4")]
    argv += [a.replace("{tmp}", str(tmp_path)) for a in args]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert named in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_render_writes_a_gif_with_a_progress_bar(tmp_path, capsys):
    path = tmp_path / "slide.gif"
    argv = ["render", "--policy", "zero", "--start", "3", "--sim", "analytic", "--speed", "2"]
    assert main([*argv, "--size", "640x360", "--duration", "2", "--out", str(path)]) == 0
    out = capsys.readouterr()
    assert "rendering" in out.err and "100%" in out.err
    assert f"wrote {path}: 31 frames" in out.out
    (start, _), count, _, _ = decode(path)
    assert count == 31 and start.shape == (360, 640, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slide.gif"]
