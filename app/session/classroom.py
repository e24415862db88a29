"""What the instructor does to the whole class at once: send a start, a spin, a policy or a lab
condition to every private world (a class experiment), and collect every world's last finished
episode into one table (the class results of freed worlds included).

Each world applies a change through its own :class:`app.session.live.LiveSession` methods, so
the rules, limits and refusals are the ones a student's own call meets; a world that refuses
(e.g. a spin once captured) is reported by number with the reason, and the others go on.
"""

from __future__ import annotations

from app.session.worlds import WorldRegistry

COLLECT_COLUMNS = (
    "world",
    "pilot",
    "id",
    "initial_condition",
    "policy",
    "outcome",
    "duration",
    "capture_time",
    "episode_return",
    "post_capture_rate_predicted",
    "post_capture_rate_measured",
    "thrust_impulse",
    "base_torque_impulse",
    "joint_torque_impulse",
    "perturbations",
    "freed",
)
"""Columns of :func:`collect` (SI units, radians; ``id``: the episode's number in its world; the
impulses: thruster force [N s], base and joint torque [N m s] spent in the episode)."""


def send_to_all(
    registry: WorldRegistry,
    *,
    start: str | None = None,
    spin_rad_s: float | None = None,
    policy: str | None = None,
    lab_condition: str | None = None,
) -> dict:
    """Apply each given setting to every private world: ``policy`` first, then a new episode from
    ``start`` (with the target at ``spin_rad_s`` when both are given), else the spin alone, then the
    ``lab_condition``. Returns ``{"worlds": n, "refused": [{"world": number, "reason": ...}]}``."""
    refused = []
    worlds = registry.worlds()
    for world in worlds:
        session = world.session
        try:
            if policy is not None:
                session.set_policy(policy)
            if start is not None:
                session.reset(start, target_spin=spin_rad_s)
            elif spin_rad_s is not None:
                session.set_target_spin(spin_rad_s)
            if lab_condition is not None:
                session.set_realism(lab_condition)
        except ValueError as exc:
            refused.append({"world": world.number, "reason": str(exc)})
    return {"worlds": len(worlds), "refused": refused}


def _row(summary: dict, freed: bool) -> dict:
    fuel = summary.get("fuel") or {}
    row = {key: summary.get(key) for key in COLLECT_COLUMNS}
    row.update(
        thrust_impulse=fuel.get("force"),
        base_torque_impulse=fuel.get("base_torque"),
        joint_torque_impulse=fuel.get("joint_torque"),
        freed=freed,
    )
    return row


def collect(registry: WorldRegistry) -> list[dict]:
    """One row per world: its last finished episode (worlds that finished none are left out),
    the running worlds first, then the freed ones' (from the class results), by world number."""
    running, freed = {}, {}
    for world in registry.worlds():
        episodes = world.session.episodes()
        if episodes:
            running[world.number] = _row(registry.tagged(world, episodes[-1]), freed=False)
    for summary in registry.results:  # oldest first: the last one per world wins
        freed[summary["world"]] = _row(summary, freed=True)
    return [running[n] for n in sorted(running)] + [freed[n] for n in sorted(freed)]
