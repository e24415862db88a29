"""The platforms' eight on/off air thrusters in the twin: the control allocation and the pulse schedule.

Layout (:data:`sim.jets.LAYOUT`, shared with the analytic model; re-exported here)
---------------------------------------------------------------------------------
A pair of thrusters at each corner of the 0.3 m square, each exhausting along one of the two sides
that meet there, away from the platform. Two thrusters push along each of +x, -x, +y, -y of the body
frame; of each two, one turns the platform one way and the other the other way (lever arm: the half
side). So any planar force and torque can be made from non-negative on-times, a pure force fires two
thrusters, a pure torque four.

Allocation
----------
The controller asks for a body-frame wrench ``w = (F_x, F_y, tau)`` [N, N, N m] about the platform's
nominal centre of mass (its geometric centre). With ``B`` (3, 8) the wrench of each thruster at full
thrust, the duty cycles ``d`` in [0, 1] solve the bounded non-negative least-squares problem

    minimise |W (B d - w)|^2 + (epsilon F sum(d))^2,   0 <= d <= 1,

with ``W`` weighting the torque row by 1 / (half side), so force and torque errors count alike, and a
small fuel row that picks the least-fuel solution among the exact ones. With plume avoidance
(``Realism.plume_avoidance`` = lambda > 0) each jet whose cone can meet the target adds a row
``lambda F d_j``: the allocation then makes the wrench from the other jets where it can (one front
jet at twice the duty, its torque taken out by a couple from the side jets, at more fuel) and
otherwise trades a shortfall of the wrench against the jet's push on the target. SciPy's ``nnls`` solves it,
with an active set on the upper bound (:func:`bounded_nnls`) when a duty comes out above 1 (a request
beyond the thrusters' reach then gets the least-squares best fit); ``lsq_linear`` (BVLS) is the
fallback. On-times are ``d T`` over the modulation
period ``T``; a thruster opens for at least the minimum impulse bit, so on-times shorter than
``MIB / F`` are each rounded to 0 or to that minimum, choosing among all roundings the one whose
wrench error is smallest (in units of one impulse bit and one impulse bit times the lever arm).

Schedule
--------
Every thruster opens at the start of the period and closes after its on-time (leading-edge
pulse-width modulation), so a thruster's impulse is exact to the sub-step. With a supply-pressure
drop ``kappa``, each open thruster gives ``F (1 + kappa) / (1 + kappa n)`` while ``n`` are open (one
open: full thrust); the allocation does not know this, as on the hardware.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from scipy.optimize import lsq_linear, nnls

from sim import params as P
from sim.jets import LAYOUT, ThrusterLayout

FUEL_WEIGHT = 1e-3
"""epsilon: weight of the fuel row relative to the wrench rows [-] (its bias on the wrench is ~epsilon^2)."""


def _roundings(m: int) -> np.ndarray:
    """All 2^m choices of rounding m short pulses down (0) or up (1), (2^m, m)."""
    return np.array(list(itertools.product((0.0, 1.0), repeat=m))).reshape(2**m, m)


ROUNDINGS = tuple(_roundings(m) for m in range(P.THRUSTERS_PER_PLATFORM + 1))


class Allocator:
    """Desired body-frame wrench -> thruster on-times over one modulation period (see the module docstring).

    Parameters: ``thrust`` F [N], ``minimum_impulse_bit`` [N s], ``period`` T [s], ``layout``,
    ``avoidance`` lambda [-] (the weight against the jets :meth:`duties` is told to avoid).
    The allocation assumes the nominal centre of mass (the geometric centre).
    """

    def __init__(
        self,
        thrust: float = P.THRUSTER_FORCE,
        minimum_impulse_bit: float = P.MINIMUM_IMPULSE_BIT,
        period: float = P.THRUSTER_MODULATION_PERIOD,
        layout: ThrusterLayout = LAYOUT,
        avoidance: float = 0.0,
    ):
        self.thrust, self.minimum_impulse_bit, self.period, self.layout = thrust, minimum_impulse_bit, period, layout
        self.avoidance = float(avoidance)
        self.lever_arm = float(np.abs(layout.positions).max())
        """Half side: the torque row's scale [m]."""
        self.minimum_on_time = minimum_impulse_bit / thrust
        """Shortest pulse [s]."""
        self.wrench_per_duty = layout.wrench_matrix() * thrust
        """(3, K) wrench of each thruster held open [N, N, N m]."""
        self.row_scale = np.array([1.0, 1.0, 1.0 / self.lever_arm])
        k = len(layout.names)
        self.matrix = np.vstack([self.wrench_per_duty * self.row_scale[:, None], np.full((1, k), FUEL_WEIGHT * thrust)])
        """(4, K) the bounded least-squares system :meth:`duties` solves: the scaled wrench rows and a fuel row."""

    def duties(self, wrench, avoid=None) -> np.ndarray:
        """Duty cycles (K,) in [0, 1] for the body-frame wrench (3,) [N, N, N m] (no impulse-bit
        rounding); ``avoid`` (K,) bool: the jets weighed against by :attr:`avoidance`."""
        matrix, rhs = self.matrix, np.append(np.asarray(wrench, dtype=float) * self.row_scale, 0.0)
        if self.avoidance and avoid is not None and np.any(avoid):
            jets = np.flatnonzero(avoid)
            rows = np.zeros((len(jets), matrix.shape[1]))
            rows[np.arange(len(jets)), jets] = self.avoidance * self.thrust
            matrix, rhs = np.vstack([matrix, rows]), np.append(rhs, np.zeros(len(jets)))
        return bounded_nnls(matrix, rhs)

    def on_times(self, wrench, avoid=None) -> np.ndarray:
        """On-times (K,) [s] in {0} U [MIB / F, T] for the body-frame wrench (3,) over one period
        (``avoid``: as :meth:`duties`)."""
        t = self.duties(wrench, avoid) * self.period
        short = np.flatnonzero((t > 0.0) & (t < self.minimum_on_time))
        if len(short):
            options = ROUNDINGS[len(short)] * self.minimum_on_time  # (R, m)
            change = options - t[short]  # (R, m) on-time added to each short pulse
            error = change @ (self.wrench_per_duty[:, short].T * self.row_scale)  # (R, 3), in N
            t[short] = options[np.argmin(np.abs(error).max(axis=1))]
        return t

    def wrench(self, on_times) -> np.ndarray:
        """The period-average body-frame wrench (3,) that on-times (K,) give at full thrust."""
        return self.wrench_per_duty @ (np.asarray(on_times) / self.period)

    def normalised_error(self, on_times, wrench) -> np.ndarray:
        """|impulse error| over one period per axis (3,), in impulse bits (the torque in impulse bit x lever arm)."""
        err = (self.wrench(on_times) - np.asarray(wrench)) * self.period * self.row_scale
        return np.abs(err) / self.minimum_impulse_bit


def bounded_nnls(matrix: np.ndarray, rhs: np.ndarray, max_rounds: int = 2 * P.THRUSTERS_PER_PLATFORM) -> np.ndarray:
    """argmin |matrix x - rhs|^2 subject to 0 <= x <= 1, (K,).

    An active set on the upper bound around SciPy's ``nnls``: variables that come out above 1 are
    held at 1 and the rest solved again; a held one whose gradient says it should come down is
    let go; the answer is returned once it meets the bounded problem's optimality (KKT)
    conditions. It takes one ``nnls`` when nothing saturates and a few when something does; if it
    has not converged in ``max_rounds`` it falls back to ``lsq_linear``'s BVLS (same optimum).
    """
    x, _ = nnls(matrix, rhs)
    if x.max() <= 1.0:
        return x
    upper = x > 1.0
    tolerance = 1e-12 * float(np.abs(matrix).max() ** 2 + np.abs(rhs).max() ** 2)
    for _ in range(max_rounds):
        free = np.flatnonzero(~upper)
        x = upper.astype(float)
        if len(free):
            x[free], _ = nnls(matrix[:, free], rhs - matrix[:, upper].sum(axis=1))
            over = free[x[free] > 1.0]
            if len(over):
                upper[over] = True
                continue
        gradient = matrix.T @ (matrix @ x - rhs)
        release = np.flatnonzero(upper & (gradient > tolerance))
        if not len(release):
            return x
        upper[release[np.argmax(gradient[release])]] = False
    return np.clip(lsq_linear(matrix, rhs, bounds=(0.0, 1.0), method="bvls").x, 0.0, 1.0)


def open_fractions(on_times: np.ndarray, substep: float, substeps: int) -> np.ndarray:
    """(S, K): the fraction of each sub-step that each thruster is open, for pulses starting at the period start."""
    return np.minimum(np.maximum(on_times / substep - _substep_index(substeps), 0.0), 1.0)


@functools.lru_cache(maxsize=8)
def _substep_index(substeps: int) -> np.ndarray:
    """The column 0, 1, ..., substeps - 1 (S, 1) (read-only)."""
    index = np.arange(substeps, dtype=float)[:, None]
    index.setflags(write=False)
    return index


def thrust_profile(on_times: np.ndarray, substep: float, substeps: int, thrust: float, pressure_drop: float):
    """(S, K) mean thrust of each thruster in each sub-step [N] (supply-pressure drop included)."""
    fractions = open_fractions(on_times, substep, substeps)
    if pressure_drop:
        n_open = np.count_nonzero(fractions, axis=1)[:, None]
        return fractions * (thrust * (1.0 + pressure_drop) / (1.0 + pressure_drop * np.maximum(n_open, 1)))
    return fractions * thrust
