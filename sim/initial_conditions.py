"""Initial conditions of a capture episode: seeded Table 3 draws, the Table 4 cases, and
validation of explicit ones.

An :class:`InitialConditions` holds a batch of N starts: chaser coordinates ``q`` (N, 6)
and rates ``qd`` (N, 6), target pose (N, 3) = (x_t, y_t, q_t) and target spin (N,) [rad/s].
The target never translates. Named scalar fields (as in :data:`sim.params.TABLE4_INITIAL_CONDITIONS`)
are x_c, y_c, q_c, q1, q2, q3, x_t, y_t, q_t, qd_t [m, rad, rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim import params as P
from sim.geometry import point_on_table, square_within_table
from sim.task import start_is_infeasible

FIELDS = ("x_c", "y_c", "q_c", "q1", "q2", "q3", "x_t", "y_t", "q_t", "qd_t")
"""Named scalar fields of an initial condition."""


@dataclass
class InitialConditions:
    """A batch of N episode starts (see module docstring for shapes and units)."""

    q: np.ndarray
    target_pose: np.ndarray
    target_spin: np.ndarray
    qd: np.ndarray | None = None

    def __post_init__(self):
        self.q = np.atleast_2d(np.asarray(self.q, dtype=float))
        self.target_pose = np.atleast_2d(np.asarray(self.target_pose, dtype=float))
        self.target_spin = np.atleast_1d(np.asarray(self.target_spin, dtype=float))
        self.qd = np.zeros_like(self.q) if self.qd is None else np.atleast_2d(np.asarray(self.qd, dtype=float))

    def __len__(self) -> int:
        return self.q.shape[0]

    @classmethod
    def from_fields(cls, **fields) -> InitialConditions:
        """Build from named fields (scalars or (N,) arrays); unknown or missing names raise ValueError."""
        unknown = set(fields) - set(FIELDS)
        if unknown:
            raise ValueError(f"unknown initial-condition field(s) {sorted(unknown)}; expected {FIELDS}")
        missing = [f for f in FIELDS if f not in fields]
        if missing:
            raise ValueError(f"missing initial-condition field(s) {missing}")
        cols = np.broadcast_arrays(*[np.asarray(fields[f], dtype=float) for f in FIELDS])
        cols = [np.atleast_1d(c) for c in cols]
        q = np.stack(cols[0:6], axis=-1)
        return cls(q=q, target_pose=np.stack(cols[6:9], axis=-1), target_spin=cols[9])

    @classmethod
    def table4(cls, name: str) -> InitialConditions:
        """One of the paper's Table 4 cases: ``"ic1"``, ``"ic2"`` or ``"ic3"``."""
        try:
            return cls.from_fields(**P.TABLE4_INITIAL_CONDITIONS[name])
        except KeyError:
            raise ValueError(
                f"unknown Table 4 initial condition {name!r}; expected one of {sorted(P.TABLE4_INITIAL_CONDITIONS)}"
            ) from None

    def subset(self, index) -> InitialConditions:
        """The starts at ``index`` (an int, a slice or an index array) as a new batch."""
        index = [index] if np.ndim(index) == 0 and not isinstance(index, slice) else index
        return InitialConditions(
            q=self.q[index].copy(),
            target_pose=self.target_pose[index].copy(),
            target_spin=self.target_spin[index].copy(),
            qd=self.qd[index].copy(),
        )

    def as_fields(self, i: int = 0) -> dict[str, float]:
        """Start ``i`` as named scalar fields."""
        values = [*self.q[i], *self.target_pose[i], self.target_spin[i]]
        return {f: float(v) for f, v in zip(FIELDS, values, strict=False)}

    def validate(self) -> None:
        """Raise ValueError naming the first bad value: non-finite numbers, a joint beyond
        +/-90 deg, the chaser not wholly on the table, or mismatched shapes."""
        n = len(self)
        shapes = {"q": (n, 6), "qd": (n, 6), "target_pose": (n, 3), "target_spin": (n,)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"initial condition {name} has shape {getattr(self, name).shape}, expected {shape}")
        for name in shapes:
            arr = getattr(self, name)
            if not np.isfinite(arr).all():
                raise ValueError(f"initial condition {name} is not finite: {arr[~np.isfinite(arr)][:3]}")
        joints = self.q[:, 3:6]
        bad = np.abs(joints) > P.JOINT_LIMIT + 1e-9
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(
                f"initial joint q{j + 1} = {np.degrees(joints[i, j]):.2f} deg is beyond the +/-90 deg joint limit"
            )
        off = ~square_within_table(self.q[:, :3])
        if off.any():
            i = int(np.argmax(off))
            raise ValueError(
                f"initial chaser position ({self.q[i, 0]:.3f}, {self.q[i, 1]:.3f}) m puts the chaser off the "
                f"{P.TABLE_X} x {P.TABLE_Y} m table"
            )
        off_t = ~point_on_table(self.target_pose[:, :2])
        if off_t.any():
            i = int(np.argmax(off_t))
            raise ValueError(
                f"initial target position ({self.target_pose[i, 0]:.3f}, {self.target_pose[i, 1]:.3f}) m is off the table"
            )


def check_slow_spins(share: float, half_range: float, spin_half_range: float) -> None:
    """Raise ValueError unless ``share`` is in [0, 1] and ``half_range`` in [0, ``spin_half_range``] [rad/s]."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"slow_spin_share must be in [0, 1], got {share!r}")
    if not 0.0 <= half_range <= spin_half_range:
        raise ValueError(
            f"slow_spin_half_range must be in [0, {spin_half_range:g}] rad/s (the spin range), got {half_range!r}"
        )


def sample(
    rng: np.random.Generator,
    n: int,
    variant: P.TaskVariant,
    reject_zone_starts: bool = True,
    spin_half_range: float = P.RESET_HALF_RANGE["qd_t"],
    slow_spin_share: float = 0.0,
    slow_spin_half_range: float = 0.0,
) -> InitialConditions:
    """N uniform Table 3 draws (nominal +/- half range), redrawing infeasible starts.

    ``spin_half_range`` [rad/s] sets the target spin range (the paper's +/-10 deg/s by default).
    ``slow_spin_share`` in [0, 1]: each start's spin is drawn instead from +/- ``slow_spin_half_range``
    [rad/s] with this probability (a training curriculum; 0, the default, draws nothing more, so
    the starts of a seed are unchanged).
    """
    check_slow_spins(slow_spin_share, slow_spin_half_range, spin_half_range)
    nominal = dict(x_c=variant.nominal_x_c, y_c=variant.nominal_y, x_t=variant.nominal_x_t, y_t=variant.nominal_y)
    half = dict(P.RESET_HALF_RANGE, qd_t=spin_half_range)
    spin = FIELDS.index("qd_t")

    def draw(k: int) -> InitialConditions:
        u = rng.uniform(-1.0, 1.0, size=(len(FIELDS), k))
        values = {f: nominal.get(f, 0.0) + half[f] * u[i] for i, f in enumerate(FIELDS)}
        if slow_spin_share > 0.0:
            slow = rng.random(k) < slow_spin_share
            values["qd_t"] = np.where(slow, slow_spin_half_range * u[spin], values["qd_t"])
        return InitialConditions.from_fields(**values)

    ic = draw(n)
    bad = start_is_infeasible(ic.q, ic.target_pose, reject_zone_starts)
    while bad.any():
        redraw = draw(int(bad.sum()))
        ic.q[bad], ic.target_pose[bad], ic.target_spin[bad] = redraw.q, redraw.target_pose, redraw.target_spin
        bad[bad] = start_is_infeasible(redraw.q, redraw.target_pose, reject_zone_starts)
    return ic
