"""Training presets (:data:`PRESETS`, ``docs/training.md``): the original's hyperparameters
(``paper``); ``prototype``, a first batched configuration; ``fast``, tuned on a 2-core x86 VM
(AMD EPYC), with a collision penalty; ``v2``, ``fast`` with a Polyak-averaged actor (the
shipped policy's); and ``v3``, ``v2`` trained for the lab's imperfections.

Every field is a plain number or flag so a preset can be written into checkpoints and
model cards as a dict. The task itself is the paper's (``variant``) unless a preset names
a training-only change: ``collision_penalty`` is such a change (shaping subtracted from
the training reward on collision; logged returns and every evaluation stay unshaped), and so
are the fields of ``v3`` (``docs/training.md``, "v3"): the training spin range, the per-episode
randomised strengths of the lab's imperfections and the de-spin shaping. Every new field's
default is the behaviour before it, so a run folder or checkpoint written without it loads as
it trained.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from sim import params as P
from sim.randomisation import Randomisation
from sim.realism import REALISM, Realism

CRITIC_NORMS = ("none", "layer", "batch_renorm")
"""What the critic's hidden layers may be normalised with (``Preset.critic_norm``)."""


@dataclass(frozen=True)
class Preset:
    """D4PG hyperparameters.

    Attributes
    ----------
    name: preset name.
    num_envs: K, environments stepped together in one batched ``CaptureEnv``.
    hidden: actor and critic widths (first, second layer).
    batch_size: learner batch.
    actor_lr, critic_lr: Adam learning rates.
    tau: soft target update rate per learner update.
    n_step: N of the N-step return.
    gamma: per-step discount (0.95^(1/5) in the original).
    num_atoms, v_min, v_max: categorical support of the critic [reward].
    replay_capacity: transitions held (FIFO).
    warmup: transitions collected before the first update.
    updates_per_step: learner updates per batched env step (K transitions).
    noise_max, noise_min: per-environment exploration noise, as multiples of the original
        sigma = (2/3)|bound|; env i gets a geometric spread from ``noise_max`` (i = 0) to
        ``noise_min`` (i = K-1).
    bf16: bfloat16 autocast for the learner's forward passes (losses in fp32).
    actor_average_tau: rate of the Polyak average of the actor kept beside it (0 = none);
        the average spans about 1 / tau updates and is what evaluation and shipping use.
    collision_penalty: training-only shaping [reward] subtracted on collision (0 = paper).
    penalty_start_steps, penalty_ramp_steps: the collision penalty is phased in: zero until
        ``penalty_start_steps`` env steps, then linear up to ``collision_penalty`` over
        ``penalty_ramp_steps`` (a penalty from the start makes the early policy hover and
        time out, measured).
    variant: task variant trained on (:data:`sim.params.TASK_VARIANTS`).
    train_spin_half_range: half range of the training draw of the target spin [rad/s]
        (Table 3's 10 deg/s by default).
    train_slow_spin_share, train_slow_spin_half_range: a share of the training episodes whose
        spin is drawn from +/- ``train_slow_spin_half_range`` [rad/s] instead (0 = off).
    train_target_stop_share: a share of the training episodes whose target is stopped and turned
        once mid-episode, the paper's second perturbation drawn per episode
        (:class:`sim.target_stops.TargetStops`; 0 = off).
    randomise_sensor_noise, randomise_action_delay, randomise_target_mass,
    randomise_joint_friction, randomise_table_slope, randomise_bearing_drag,
    randomise_thruster_quantisation, randomise_plume, randomise_com_offset: f_max of each
        imperfection's per-episode strength factor U(0, f_max) on its lab value
        (:class:`sim.randomisation.Randomisation`; 0 = off).
    tracking_gain: the controller's tracking feedback in [0, 1] that training and its greedy
        evaluations fly (:class:`sim.controller.TrackingController`; 0 = the original controller).
    despin_penalty: training-only shaping [reward s/rad] subtracted at capture, times
        |post-capture rate| and at most ``despin_penalty_cap`` [reward]; phased in with the
        collision penalty (``penalty_start_steps``, ``penalty_ramp_steps``).
    critic_warmup_updates: learner updates (counted from the run's first) that train the critic
        alone, the actor held; meant for a run started from a trained actor and a fresh critic
        (``capturelab train --init-actor``), so that the first actor steps do not climb an
        untrained critic (0 = the actor trains from the first update).
    anchor_alpha: for a run started from a trained actor, the weight alpha of the critic's value
        against staying near that actor (:class:`policies.d4pg.networks.Learner`; 0 = no anchor).
    critic_norm: the critic's normalisation, one of :data:`CRITIC_NORMS` ("none" = the original's;
        :class:`policies.d4pg.networks.Critic`).
    target_networks: bootstrap on slowly following target networks (the original); off, the
        critic bootstraps on itself through one joint forward pass over s and s' (CrossQ's form,
        meant with ``critic_norm="batch_renorm"``), and ``tau`` is unused.
    eval_episodes, eval_every_s: greedy evaluation on a fixed seeded set kept out of replay.
    checkpoint_every_s: checkpoint period [s].
    """

    name: str
    num_envs: int
    hidden: tuple[int, int] = (400, 300)
    batch_size: int = 256
    actor_lr: float = 1e-4
    critic_lr: float = 1e-4
    tau: float = 1e-3
    n_step: int = 5
    gamma: float = 0.95 ** (1 / 5)
    num_atoms: int = 51
    v_min: float = -100.0
    v_max: float = P.RETURN_MAX
    replay_capacity: int = 1_000_000
    warmup: int = 256
    updates_per_step: int = 1
    noise_max: float = 1.0
    noise_min: float = 1.0
    bf16: bool = False
    actor_average_tau: float = 0.0
    collision_penalty: float = P.COLLISION_PENALTY
    penalty_start_steps: int = 0
    penalty_ramp_steps: int = 0
    variant: str = P.DEFAULT_VARIANT
    train_spin_half_range: float = P.RESET_HALF_RANGE["qd_t"]
    train_slow_spin_share: float = 0.0
    train_slow_spin_half_range: float = 0.0
    train_target_stop_share: float = 0.0
    randomise_sensor_noise: float = 0.0
    randomise_action_delay: float = 0.0
    randomise_target_mass: float = 0.0
    randomise_joint_friction: float = 0.0
    randomise_table_slope: float = 0.0
    randomise_bearing_drag: float = 0.0
    randomise_thruster_quantisation: float = 0.0
    randomise_plume: float = 0.0
    randomise_com_offset: float = 0.0
    tracking_gain: float = 0.0
    despin_penalty: float = 0.0
    despin_penalty_cap: float = P.MIDWAY_REWARD
    critic_warmup_updates: int = 0
    anchor_alpha: float = 0.0
    critic_norm: str = "none"
    target_networks: bool = True
    eval_episodes: int = 512
    eval_every_s: float = 180.0
    checkpoint_every_s: float = 240.0

    def collision_penalty_at(self, env_steps: int) -> float:
        """The training collision penalty after ``env_steps`` env steps [reward]."""
        return self._phased(self.collision_penalty, env_steps)

    def despin_penalty_at(self, env_steps: int) -> float:
        """The training de-spin weight after ``env_steps`` env steps [reward s/rad]."""
        return self._phased(self.despin_penalty, env_steps)

    def _phased(self, full: float, env_steps: int) -> float:
        if env_steps < self.penalty_start_steps:
            return 0.0
        if self.penalty_ramp_steps <= 0:
            return full
        return full * min(1.0, (env_steps - self.penalty_start_steps) / self.penalty_ramp_steps)

    def randomisation(self) -> Randomisation:
        """The per-episode randomisation the workers' environments draw from."""
        return Randomisation(
            sensor_noise=self.randomise_sensor_noise,
            action_delay=self.randomise_action_delay,
            target_mass=self.randomise_target_mass,
            joint_friction=self.randomise_joint_friction,
            table_slope=self.randomise_table_slope,
            bearing_drag=self.randomise_bearing_drag,
            thruster_quantisation=self.randomise_thruster_quantisation,
            plume=self.randomise_plume,
            com_offset=self.randomise_com_offset,
        )

    def training_realism(self) -> Realism:
        """The condition the workers' environments are built with: ``ideal``, with the preset's spin range."""
        ideal = REALISM["ideal"]
        if self.train_spin_half_range == ideal.target_spin_half_range:
            return ideal
        return ideal.with_changes(name="training", target_spin_half_range=self.train_spin_half_range)

    def env_kwargs(self) -> dict:
        """Keyword arguments of the workers' :class:`sim.env.CaptureEnv` (beside size, seed and auto-reset);
        the phased penalties are set on the env at every step."""
        return dict(
            variant=self.variant,
            realism=self.training_realism(),
            randomisation=self.randomisation(),
            despin_penalty_cap=self.despin_penalty_cap,
            tracking_gain=self.tracking_gain,
            slow_spin_share=self.train_slow_spin_share,
            slow_spin_half_range=self.train_slow_spin_half_range,
            target_stop_share=self.train_target_stop_share,
        )

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, fields: dict) -> Preset:
        """The preset an :meth:`as_dict` (e.g. a run's ``config.json``) describes; fields it lacks
        take their defaults, so a dict written before a field existed loads as it trained."""
        return cls(**{**fields, "hidden": tuple(fields["hidden"])})

    def with_changes(self, **changes) -> Preset:
        return replace(self, **changes)


# Tuned for 2 CPU cores (docs/training.md; measurements in MODEL_CARD.md): the
# prototype loop plus a faster critic, per-env noise from the original sigma down to a
# tenth of it, and a collision penalty equal to the mid-way bonus, phased in once the
# policy reaches the target, so that "take +25, then collide" stops paying.
_FAST = Preset(
    name="fast",
    num_envs=128,
    updates_per_step=4,
    warmup=20_000,
    critic_lr=3e-4,
    noise_max=1.0,
    noise_min=0.1,
    bf16=True,
    collision_penalty=P.MIDWAY_REWARD,
    penalty_start_steps=4_000_000,
    penalty_ramp_steps=2_000_000,
)

_V2 = replace(_FAST, name="v2", actor_average_tau=2e-5)

PRESETS = {
    # The original system's hyperparameters (docs/training.md). Its 10 actors
    # become 10 batched envs; its learner-to-actor ratio was uncontrolled, one update per
    # batched step is our choice.
    "paper": Preset(name="paper", num_envs=10, updates_per_step=1, warmup=256),
    # The first prototype's configuration (docs/training.md, "Presets"): the original's
    # hyperparameters in the batched loop, 128 envs, 4 updates per batched step, bf16.
    "prototype": Preset(name="prototype", num_envs=128, updates_per_step=4, warmup=20_000, bf16=True),
    "fast": _FAST,
    # ``fast`` with a Polyak-averaged actor kept during training: single snapshots of
    # ``fast`` swing by about +/-8 capture points between evaluations while the mean of
    # 5 consecutive ones (12 min, ~90 k updates apart) was steadier and better, so the
    # trainer keeps that average itself (tau 2e-5: ~50 k updates, ~6 min here).
    "v2": _V2,
    # ``v2`` for the lab (docs/training.md, "v3"): spins drawn over +/-15 deg/s, each env's
    # sensor noise, actuation delay and target mass/inertia spread drawn per episode between
    # none and twice the lab's, and a de-spin shaping of 5 reward per deg/s of post-capture
    # spin (at most 25) on top of Eq. 5's momentum term (about 3.8 per deg/s). In fp32: on
    # the 2-core AMD EPYC VM it was measured on (no bf16 instructions) one learner update at
    # batch 256 took 0.33 s under bf16 autocast against 0.033 s in fp32, one thread, core shared.
    "v3": replace(
        _V2,
        name="v3",
        bf16=False,
        train_spin_half_range=math.radians(15.0),
        randomise_sensor_noise=2.0,
        randomise_action_delay=2.0,
        randomise_target_mass=2.0,
        despin_penalty=5.0 / P.DEG,
        despin_penalty_cap=P.MIDWAY_REWARD,
    ),
}
# ``v3`` with a share of slow spins (docs/training.md, "v3"): the ``v3`` run learned to wait for
# the docking port to come round and times out against a target that hardly turns, so 30 % of
# the episodes draw their spin from +/-3 deg/s (with the uniform +/-15 deg/s draw, 44 % of all
# spins are within +/-3 deg/s, against 20 %). Either a second stage (``capturelab train --preset
# v3-slow --init-from RUN`` starts from a ``v3`` run's learner) or a run from scratch, which with
# ``--set bf16=true`` reached 96 % greedy capture in 108 min on one core (docs/training.md, "v3").
PRESETS["v3-slow"] = replace(
    PRESETS["v3"],
    name="v3-slow",
    train_slow_spin_share=0.3,
    train_slow_spin_half_range=math.radians(3.0),
)
# ``v3`` with every imperfection of the lab randomised, each between none and twice the lab's
# (docs/training.md, "v3"): besides v3's noise, delay and target mass, the joints' friction, the
# table's slope, the bearings' drag, the thrusters' minimum impulse bit, their plumes on the
# target and both platforms' centre-of-mass offsets. The original controller (no tracking feedback).
PRESETS["v3-lab"] = replace(
    PRESETS["v3"],
    name="v3-lab",
    randomise_joint_friction=2.0,
    randomise_table_slope=2.0,
    randomise_bearing_drag=2.0,
    randomise_thruster_quantisation=2.0,
    randomise_plume=2.0,
    randomise_com_offset=2.0,
)

# ``v3-slow`` for a run that starts from a trained actor (``capturelab train --init-actor``, e.g.
# the shipped ``v2`` actor) with a fresh critic (docs/training.md, "From a trained actor"): the critic
# trains alone for its first 60,000 updates (about 10 min here: no actor steps), the actor then
# learns at a tenth of the rate, anchored to its start (TD3+BC's alpha of 2.5), and the penalties are
# on in full from the start, since their phase-in is meant for a policy that has not yet learned to
# reach the target. Without the anchor the averaged actor fell from 96.3 % greedy capture to 56 %
# (and, with every imperfection randomised, 34 %) within about 19,000 actor updates, collisions up
# from 3 % to 44 % (65 %).
_TUNE = dict(penalty_start_steps=0, penalty_ramp_steps=0, critic_warmup_updates=60_000, actor_lr=1e-5, anchor_alpha=2.5)
PRESETS["v3-tune"] = replace(PRESETS["v3-slow"], name="v3-tune", **_TUNE)
# ``v3-lab`` tuned the same way from a trained actor, with ``v3-slow``'s share of slow spins: every
# imperfection of the lab randomised, for the policy that flies under a lab condition.
PRESETS["v3-lab-tune"] = replace(
    PRESETS["v3-lab"],
    name="v3-lab-tune",
    train_slow_spin_share=PRESETS["v3-slow"].train_slow_spin_share,
    train_slow_spin_half_range=PRESETS["v3-slow"].train_slow_spin_half_range,
    **_TUNE,
)


POSITIVE_FIELDS = {
    "num_envs",
    "batch_size",
    "actor_lr",
    "critic_lr",
    "tau",
    "n_step",
    "gamma",
    "num_atoms",
    "replay_capacity",
    "updates_per_step",
    "noise_max",
    "noise_min",
    "eval_episodes",
    "eval_every_s",
    "checkpoint_every_s",
}
"""Preset fields a grid value must be > 0 for (the other numeric ones: finite)."""


def _sweepable(base: Preset) -> dict[str, type]:
    return {
        f.name: type(getattr(base, f.name))
        for f in fields(Preset)
        if isinstance(getattr(base, f.name), int | float | str) and f.name != "name"
    }


def _parse_value(key: str, kind: type, text: str):
    text = text.strip()
    try:
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        value = kind(text)
    except ValueError:
        raise ValueError(f"--set {key}: {text!r} is not a valid {kind.__name__}") from None
    if kind is str:
        if key == "variant" and value not in P.TASK_VARIANTS:
            raise ValueError(f"--set variant: {value!r} is not one of {sorted(P.TASK_VARIANTS)}")
        if key == "critic_norm" and value not in CRITIC_NORMS:
            raise ValueError(f"--set critic_norm: {value!r} is not one of {list(CRITIC_NORMS)}")
        return value
    if not math.isfinite(value):
        raise ValueError(f"--set {key}: {text!r} is not finite")
    if key in POSITIVE_FIELDS and value <= 0:
        raise ValueError(f"--set {key}: {text!r} must be > 0")
    return value


def parse_settings(settings: list[str], base: Preset) -> dict[str, list]:
    """``--set`` values of ``capturelab train`` and ``capturelab sweep``: ``["critic_lr=1e-4,3e-4", ...]`` ->
    {"critic_lr": [1e-4, 3e-4], ...}, typed like ``base``'s fields; ValueError naming a bad one."""
    sweepable = _sweepable(base)
    grid: dict[str, list] = {}
    for setting in settings:
        key, sep, values = setting.partition("=")
        key = key.strip()
        if not sep or not values.strip():
            raise ValueError(f"--set {setting!r}: expected KEY=V1,V2,...")
        if key not in sweepable:
            raise ValueError(f"--set {setting!r}: unknown preset field {key!r}; sweepable: {', '.join(sweepable)}")
        if key in grid:
            raise ValueError(f"--set {key} is given twice")
        grid[key] = [_parse_value(key, sweepable[key], v) for v in values.split(",")]
    return grid


def get_preset(name: str) -> Preset:
    """Look up a preset by name; unknown names raise ValueError."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}") from None
