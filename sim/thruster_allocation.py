"""The analytic model's batched approximation of the platforms' on/off thrusters.

The pymunk twin allocates each modulation period's wrench to the eight thrusters of
:data:`sim.jets.LAYOUT` by bounded least squares with a fuel row, one SciPy ``nnls`` per period
(:mod:`sim.twin.lab.thrusters`). Training needs it for N environments at once, so here the same
problem is solved in closed form, vectorised over the batch:

* **Least fuel, exact.** In duty units (thrust F, lever arm h) a body-frame wrench is u = F_x / F,
  v = F_y / F, t = tau / (h F). The thrusters along x make |u| with either torque sign, those along
  y make |v|: a torque up to A = |u| + |v| comes free by unbalancing each pair, split over the two
  pairs in proportion to their force (s = t / A, the pair's torque-positive thruster gets
  |.| (1 + s) / 2 and its partner |.| (1 - s) / 2). Beyond A the pairs are all on the torque's side
  and the rest, |t| - A, is a couple of the two x thrusters of that side, half each. The duties sum
  to max(A, |t|), the least fuel of any exact allocation: the twin's optimum up to its fuel row's
  ~1e-6 bias, though where several least-fuel splits exist it may pick another (a vertex of them).
* **Reach.** A wrench whose largest duty is above 1 is scaled down, direction kept, until it is 1
  (the twin gives the least-squares best fit there instead; in flight requests are within reach).
* **Minimum impulse bit.** On-times d T shorter than bit / F are rounded to 0 or to bit / F, taking
  of all such roundings the one whose largest wrench error (force, and torque / h) is smallest, as
  the twin does; an allocation opens at most four thrusters, so that is at most 16 roundings.
* **Pulse-width modulation.** The twin opens each thruster at the period's start and closes it
  after its on-time; here the period-average wrench is held over the period (the 0.1 s RK4
  sub-step of the analytic model), which differs from the pulse by well under a millimetre.

Shapes: N environments, K = 8 thrusters; wrenches (N, 3) [N, N, N m] in the body frame.
"""

from __future__ import annotations

import itertools

import numpy as np

from sim import params as P
from sim.jets import LAYOUT

LEVER_ARM = float(np.abs(LAYOUT.positions).max())
"""h, the thrusters' lever arm about the geometric centre [m] (the half side)."""
_UNIT_WRENCH = LAYOUT.wrench_matrix()  # (3, K) per unit thrust about the geometric centre
_ROW_SCALE = np.array([1.0, 1.0, 1.0 / LEVER_ARM])
_SCALED = (_UNIT_WRENCH * _ROW_SCALE[:, None]).T  # (K, 3): per unit thrust, the torque over h [N / N]
MAX_OPEN = 4
"""Most thrusters one allocation opens."""
_ROUNDINGS = np.array(list(itertools.product((0.0, 1.0), repeat=MAX_OPEN)))  # (16, 4)


def _thruster(axis: int, push: int, turn: int) -> int:
    """Index of the thruster pushing along +/-``axis`` (``push`` = +1 or -1) turning ``turn`` = +1 or -1."""
    hits = [
        k
        for k in range(len(LAYOUT.names))
        if LAYOUT.directions[k, axis] == push and np.sign(_UNIT_WRENCH[2, k]) == turn
    ]
    assert len(hits) == 1
    return hits[0]


# _PAIRS[axis][push index (0: +, 1: -)] = (the torque-positive thruster, the torque-negative one)
_PAIRS = np.array([[[_thruster(a, p, 1), _thruster(a, p, -1)] for p in (1, -1)] for a in (0, 1)])


def least_fuel_duties(wrench: np.ndarray, thrust: float = P.THRUSTER_FORCE) -> np.ndarray:
    """Duty cycles (N, K) in [0, 1] for body-frame wrenches (N, 3): the least-fuel exact allocation,
    scaled into reach (module docstring)."""
    w = np.asarray(wrench, dtype=float)
    n = len(w)
    u, v, t = w[:, 0] / thrust, w[:, 1] / thrust, w[:, 2] / (LEVER_ARM * thrust)
    free = np.abs(u) + np.abs(v)
    s = np.clip(np.divide(t, free, out=np.sign(t), where=free > 0), -1.0, 1.0)
    extra = np.maximum(np.abs(t) - free, 0.0)
    duties = np.zeros((n, len(LAYOUT.names)))
    rows = np.arange(n)
    for axis, size in ((0, u), (1, v)):
        pair = _PAIRS[axis][(size < 0).astype(int)]  # (N, 2)
        duties[rows, pair[:, 0]] += 0.5 * np.abs(size) * (1.0 + s)
        duties[rows, pair[:, 1]] += 0.5 * np.abs(size) * (1.0 - s)
    side = (t < 0).astype(int)  # the couple's torque side: 0 the positive thrusters, 1 the negative
    for push in (0, 1):
        duties[rows, _PAIRS[0][push][side]] += 0.5 * extra
    top = duties.max(axis=1)
    return duties / np.where(top > 1.0, top, 1.0)[:, None]


def round_to_impulse_bit(on_times: np.ndarray, minimum_on_time: np.ndarray) -> np.ndarray:
    """On-times (N, K) [s] with each one shorter than ``minimum_on_time`` (N,) [s] rounded to 0 or to
    it, the rounding of each env with the smallest largest wrench error (a new array)."""
    t = np.array(on_times, dtype=float)
    short = (t > 0.0) & (t < minimum_on_time[:, None])
    if not short.any():
        return t
    rows = np.flatnonzero(short.any(axis=1))
    order = np.argsort(~short[rows], axis=1, kind="stable")[:, :MAX_OPEN]  # the short ones first
    r = rows[:, None]
    valid = short[r, order]  # (M, 4)
    was = t[r, order]
    options = _ROUNDINGS[None] * minimum_on_time[rows, None, None]  # (M, 16, 4)
    change = np.where(valid[:, None, :], options - was[:, None, :], 0.0)
    error = np.einsum("mrk,mkc->mrc", change, _SCALED[order])  # (M, 16, 3) [N s / s]
    best = np.argmin(np.abs(error).max(axis=2), axis=1)
    t[r, order] = np.where(valid, options[np.arange(len(rows)), best], was)
    return t


def quantised_on_times(
    wrench: np.ndarray,
    minimum_impulse_bit: np.ndarray,
    thrust: float = P.THRUSTER_FORCE,
    period: float = P.THRUSTER_MODULATION_PERIOD,
) -> np.ndarray:
    """On-times (N, K) [s] over one modulation period ``period`` [s] for body-frame wrenches (N, 3),
    each env's pulses at least its ``minimum_impulse_bit`` (N,) [N s] or none."""
    return round_to_impulse_bit(least_fuel_duties(wrench, thrust) * period, np.asarray(minimum_impulse_bit) / thrust)


def thruster_wrench(
    on_times: np.ndarray,
    com_offset: np.ndarray | None = None,
    thrust: float = P.THRUSTER_FORCE,
    period: float = P.THRUSTER_MODULATION_PERIOD,
) -> np.ndarray:
    """The period-average body-frame wrench (N, 3) of on-times (N, K) [s], its torque about the centre
    of mass at ``com_offset`` (N, 2) [m] in the body frame (the geometric centre without it)."""
    force = np.asarray(on_times) * (thrust / period)  # (N, K) mean thrust
    out = force @ _UNIT_WRENCH.T
    if com_offset is not None:
        fx, fy = out[:, 0], out[:, 1]
        out[:, 2] -= com_offset[:, 0] * fy - com_offset[:, 1] * fx
    return out
