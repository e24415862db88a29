"""Recorded episodes for replay and export: what the scene shows at each video frame, and a
headless recorder that flies a policy through one episode and samples it at a fixed rate.

A :class:`app.session.frame.SceneFrame` is the physical state at one instant (the generalised state, the linear
momenta, the status and the spin readouts), enough to draw the 2-D picture
(:mod:`app.export.scene2d`) or to pose the 3-D scene. A :class:`RecordedEpisode` is the list of them,
one every ``frame_period`` simulated seconds, with what the episode was (policy, start,
simulator) and how it ended.

:func:`record_episode` runs the episode headless, with no live session:

* ``sim="pymunk"``: the :class:`sim.twin.TwinWorld` is advanced in whole physics sub-steps to
  each frame time, a guidance step starting exactly at every 0.2 s boundary, so the episode is
  the one :meth:`~sim.twin.TwinWorld.step` flies; after a capture the combined body coasts on
  for ``post_capture_s`` without guidance.
* ``sim="analytic"``: :class:`sim.env.CaptureEnv` steps 0.2 s at a time; the frames between two
  guidance steps are cubic Hermite interpolations of (q, qd), exact (to rounding) at each step
  boundary. The
  model has no combined body, so the recording ends at the capture.

Units are SI and radians; times are simulated seconds from the episode's reset.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.session.frame import SceneFrame
from app.session.telemetry import CHASER_COORDINATES, CHASER_RATES, TARGET_POSE, TARGET_RATES
from policies.evaluation.experiments import POST_CAPTURE_COAST
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.momentum import linear_momentum
from sim.task import Outcome

FRAME_RATE = 30.0
"""Frames per second of an exported video [Hz]."""
SIMULATORS = ("pymunk", "analytic")
"""Simulators an episode can be recorded in (the first is the default)."""
TABLE4_STARTS = tuple(P.TABLE4_INITIAL_CONDITIONS)
"""Named starts: the paper's Table 4 cases."""
APPROACHING = "approaching"
MID_WAY = "mid_way"

Progress = Callable[[float], None]
"""Called with the simulated time reached [s] while an episode is recorded."""


@dataclass
class RecordedEpisode:
    """One episode sampled at a fixed rate.

    ``frames`` are ``frame_period`` simulated seconds apart [s] (the last may be closer: it is
    the episode's end); ``policy`` and ``start`` (``"ic2"`` or ``"seed 7"``) say what was flown,
    ``sim`` in which simulator; ``outcome`` is captured, collided, off_table or timeout (None
    when the recording was cut short by ``duration``); ``capture_time`` [s] and
    ``capture_spin`` (h_cmt / I_total just before the capture) [rad/s] are None unless captured.
    """

    frames: list[SceneFrame]
    frame_period: float
    policy: str
    start: str
    sim: str
    outcome: str | None = None
    capture_time: float | None = None
    capture_spin: float | None = None

    @property
    def duration(self) -> float:
        """Simulated time covered [s]."""
        return self.frames[-1].time - self.frames[0].time

    def arrays(self) -> dict[str, np.ndarray]:
        """The frames' states stacked: time (F,), q and qd (F, 6), target_pose and target_vel (F, 3)."""
        return {
            "time": np.array([f.time for f in self.frames]),
            "q": np.stack([f.q for f in self.frames]),
            "qd": np.stack([f.qd for f in self.frames]),
            "target_pose": np.stack([f.target_pose for f in self.frames]),
            "target_vel": np.stack([f.target_vel for f in self.frames]),
        }


def parse_start(text: str) -> tuple[str, InitialConditions | None, int | None]:
    """``"ic1" | "ic2" | "ic3"`` (paper Table 4) or a non-negative integer seed of a Table 3 draw.

    Returns ``(label, initial conditions or None, seed or None)``; ValueError naming ``text`` otherwise."""
    key = str(text).strip().lower()
    if key in TABLE4_STARTS:
        return key, InitialConditions.table4(key), None
    if key.isdigit():
        seed = int(key)
        return f"seed {seed}", None, seed
    raise ValueError(
        f"unknown start {text!r}; expected one of {', '.join(TABLE4_STARTS)} or a non-negative integer seed"
    )


def record_episode(
    policy,
    start: str,
    *,
    sim: str = SIMULATORS[0],
    frame_period: float = 1.0 / FRAME_RATE,
    duration: float | None = None,
    post_capture_s: float = POST_CAPTURE_COAST,
    progress: Progress | None = None,
) -> RecordedEpisode:
    """Fly ``policy`` (obs (N, 16) -> actions (N, 6), see :mod:`policies.registry`) from ``start``
    (see :func:`parse_start`) to the episode's end, sampling a frame every ``frame_period``
    simulated seconds [s] from t = 0.

    ``duration`` [s] cuts the recording short; ``post_capture_s`` [s] is how long the captured
    pair coasts in the physics twin. ValueError naming the bad value for an unknown simulator or
    start, or a period or duration that is not a positive finite number.
    """
    if sim not in SIMULATORS:
        raise ValueError(f"unknown simulator {sim!r}; expected one of {SIMULATORS}")
    label, ic, seed = parse_start(start)
    for name, value in (("frame_period", frame_period), ("duration", duration), ("post_capture_s", post_capture_s)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite non-negative number of seconds, got {value!r}")
    if frame_period <= 0:
        raise ValueError(f"frame_period must be positive, got {frame_period!r} s")
    end = P.MAX_EPISODE_STEPS * P.CONTROL_DT + (post_capture_s if sim == "pymunk" else 0.0)
    limit = end if duration is None else min(float(duration), end)
    if sim == "pymunk":
        rows, outcome, capture = _record_twin(policy, ic, seed, frame_period, limit, post_capture_s, progress)
    else:
        rows, outcome, capture = _record_analytic(policy, ic, seed, frame_period, limit, progress)
    name = getattr(policy, "name", type(policy).__name__)
    return RecordedEpisode(_frames(rows), frame_period, name, label, sim, outcome, *(capture or (None, None)))


# ----------------------------------------------------------------------------------------
# the two recorders: each returns (rows for _frames, outcome or None, (capture time, h/I at capture) or None)
def _record_twin(policy, ic, seed, frame_period, limit, post_capture_s, progress):
    from sim.twin import TwinWorld  # pymunk is only needed here

    world = TwinWorld()
    obs = world.reset(initial_conditions=ic, seed=seed)
    substep, per_step = world.config.substep, world.config.substeps_per_step
    rows = [_twin_row(world)]
    outcome, capture = None, None
    done, left, k = 0, 0, 1
    while True:
        goal = min(round(k * frame_period / substep), round(limit / substep))
        while done < goal:
            if left == 0 and not world.episode_over:
                world.act(policy(obs[None])[0])
                left = per_step
            n = goal - done if world.episode_over else min(goal - done, left)
            transition = world.advance(n * substep)
            done += n
            left = max(left - n, 0)
            if transition is not None:
                obs, _, terminated, truncated, info = transition
                if terminated or truncated:
                    outcome = Outcome(int(info["outcome"])).label
                    if world.captured:
                        held = world.telemetry()["capture"]
                        capture = held["time"], held["predicted_rate"]
                    else:
                        goal = done  # nothing moves on after a collision, leaving the table or the timeout
        rows.append(_twin_row(world))
        if progress:
            progress(world.time)
        k += 1
        over = outcome is not None and (capture is None or world.time >= capture[0] + post_capture_s - substep / 2)
        if over or done >= round(limit / substep):
            return rows, outcome, capture


def _twin_row(world) -> tuple:
    """One frame's row of the twin at a physics sub-step."""
    q, qd, tp, tv = world.generalised_state()
    return world.time, q, qd, tp, tv, world.status, world.captured, float(tv[2]) if world.captured else None


def _record_analytic(policy, ic, seed, frame_period, limit, progress):
    env = CaptureEnv(1)
    obs = env.reset(seed=seed, initial_conditions=ic)
    states = [_env_state(env)]
    statuses = [APPROACHING]
    outcome, capture = None, None
    steps = min(P.MAX_EPISODE_STEPS, math.ceil(limit / P.CONTROL_DT - 1e-9))
    for step in range(1, steps + 1):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        states.append(_env_state(env))
        verdict = Outcome(int(info["outcome"][0]))
        if verdict != Outcome.RUNNING:
            statuses.append(verdict.label)
            outcome = verdict.label
            if verdict == Outcome.CAPTURED:
                capture = step * P.CONTROL_DT, float(info["post_capture_rate"][0])
        else:
            statuses.append(APPROACHING if env.midway_armed[0] else MID_WAY)
        if progress:
            progress(step * P.CONTROL_DT)
        if terminated[0] or truncated[0]:
            break
    end = min((len(states) - 1) * P.CONTROL_DT, limit)
    times = np.minimum(np.arange(math.ceil(end / frame_period - 1e-9) + 1) * frame_period, end)
    q, qd, tp, tv = (np.stack([s[i] for s in states]) for i in range(4))
    q_t, qd_t = hermite(times, P.CONTROL_DT, q, qd)
    tp_t, tv_t = hermite(times, P.CONTROL_DT, tp, tv)
    index = np.minimum(np.floor(times / P.CONTROL_DT + 1e-9).astype(int), len(states) - 1)
    captured = [statuses[i] == Outcome.CAPTURED.label for i in index]
    rows = [
        (t, *s, statuses[i], c, None) for t, *s, i, c in zip(times, q_t, qd_t, tp_t, tv_t, index, captured, strict=True)
    ]
    return rows, outcome, capture


def _env_state(env: CaptureEnv) -> tuple[np.ndarray, ...]:
    return env.q[0].copy(), env.qd[0].copy(), env.target_pose[0].copy(), env.target_vel[0].copy()


def episode_from_records(summary: dict, records: list[dict], frame_period: float = 1.0 / FRAME_RATE) -> RecordedEpisode:
    """A live session's finished episode (its :class:`app.session.telemetry.EpisodeSummary` and its
    :class:`app.session.telemetry.StepRecord` list, one per 0.2 s control step) as frames every
    ``frame_period`` [s] from its first step's end.

    The states between two steps are cubic Hermite interpolations of (q, qd), exact at every
    step (as for the analytic simulator); the status, the pin and the measured spin are those
    of the last step reached. ValueError when there are no records, they are not one control
    step apart, or the period is not a positive number.
    """
    if not records:
        raise ValueError(f"episode {summary.get('id')!r} has no control steps to replay")
    if not (isinstance(frame_period, (int, float)) and math.isfinite(frame_period) and frame_period > 0):
        raise ValueError(f"frame_period must be a positive number of seconds, got {frame_period!r}")
    step_times = np.array([r["time"] for r in records], dtype=float)
    if len(records) > 1 and np.abs(np.diff(step_times) - P.CONTROL_DT).max() > 1e-6:
        raise ValueError(f"episode {summary.get('id')!r}: its records are not one control step apart")
    columns = [
        np.array([[r[k] for k in keys] for r in records], dtype=float)
        for keys in (CHASER_COORDINATES, CHASER_RATES, TARGET_POSE, TARGET_RATES)
    ]
    start = step_times[0]
    span = step_times[-1] - start
    times = np.minimum(np.arange(math.ceil(span / frame_period - 1e-9) + 1) * frame_period, span)
    q, qd = hermite(times, P.CONTROL_DT, columns[0], columns[1])
    tp, tv = hermite(times, P.CONTROL_DT, columns[2], columns[3])
    index = np.minimum(np.floor(times / P.CONTROL_DT + 1e-9).astype(int), len(records) - 1)
    rows = [
        (
            start + t,
            *state,
            records[i]["status"],
            records[i]["status"] == Outcome.CAPTURED.label,
            records[i]["measured_spin"],
        )
        for t, *state, i in zip(times, q, qd, tp, tv, index, strict=True)
    ]
    label = summary["initial_condition"] if summary.get("seed") is None else f"seed {summary['seed']}"
    return RecordedEpisode(
        _frames(rows),
        float(frame_period),
        summary["policy"],
        label,
        "pymunk",
        summary.get("outcome"),
        summary.get("capture_time"),
        summary.get("post_capture_rate_predicted"),
    )


def hermite(times: np.ndarray, period: float, x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite interpolation of samples ``x`` (K, D) with derivatives ``xd`` (K, D), taken
    every ``period`` [s] from t = 0, at ``times`` (F,) within [0, (K-1) period].

    Returns the values and derivatives (F, D); both are exact at the samples."""
    if len(x) == 1:
        return np.repeat(x, len(times), axis=0), np.repeat(xd, len(times), axis=0)
    i = np.clip(np.floor(times / period + 1e-9).astype(int), 0, len(x) - 2)
    s = ((times - i * period) / period)[:, None]
    x0, x1, v0, v1 = x[i], x[i + 1], xd[i] * period, xd[i + 1] * period
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    value = h00 * x0 + h10 * v0 + h01 * x1 + h11 * v1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    rate = (d00 * x0 + d10 * v0 + d01 * x1 + d11 * v1) / period
    return value, rate


def _frames(rows: list[tuple]) -> list[SceneFrame]:
    """SceneFrames from rows (time, q, qd, target_pose, target_vel, status, captured, measured_spin),
    the linear momenta computed for all rows at once."""
    q, qd, tp, tv = (np.stack([r[i] for r in rows]) for i in range(1, 5))
    p = linear_momentum(q, qd, tv)
    return [
        SceneFrame(
            float(t),
            q[j],
            qd[j],
            tp[j],
            tv[j],
            {k: v[j] for k, v in p.items()},
            status,
            bool(captured),
            measured,
        )
        for j, (t, _, _, _, _, status, captured, measured) in enumerate(rows)
    ]
