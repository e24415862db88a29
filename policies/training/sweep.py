"""``capturelab sweep``: one training per seed and grid point, run as parallel Ray trials.

    capturelab sweep --preset fast --seeds 1,2,3 --minutes 60 --out runs/NAME [--set critic_lr=1e-4,3e-4 ...]

Each trial is a Ray Core task that asks for ``--threads`` CPUs (its learner; ``--actors K``
rollout workers per trial ask for one CPU each) and runs :class:`policies.training.trainer.Trainer` in
its own run folder; Ray places as many trials at once as the cluster's CPUs allow. Sweep
folder layout::

    sweep.json                              the sweep's definition and its trials
    trials/seed1/, trials/seed2/, ...       one run folder per trial (see policies.training.trainer)
    trials/KEY=V,KEY2=V2/seed1/, ...        with --set, one folder per grid point
    trial_results.json                      what each trial reported when it finished

``--resume`` continues the whole sweep: finished trials are skipped, interrupted ones resume
from their checkpoints, trials never started start (``--minutes`` may raise the budget). A
trial task whose process dies is retried by Ray and resumes from its checkpoint.
``capturelab report runs/NAME`` aggregates the trials (:mod:`policies.reports.aggregate`).
"""

from __future__ import annotations

import itertools
import json
import os
import sys
from pathlib import Path

from policies.d4pg.presets import Preset, get_preset, parse_settings

DEFAULTS = {"preset": "fast", "threads": 1, "actors": 0}
"""Settings of a new sweep when their flags are not given."""
TASK_RETRIES = 2
"""Ray retries of a trial task whose process died (each resumes from the trial's checkpoint)."""


class SweepError(ValueError):
    """A bad sweep definition; the message names the bad value."""


def parse_seeds(text: str) -> list[int]:
    """``"1,2,3"`` -> [1, 2, 3]; anything else raises :class:`SweepError` naming it."""
    parts = [p.strip() for p in text.split(",")]
    seeds = []
    for part in parts:
        try:
            seeds.append(int(part))
        except ValueError:
            raise SweepError(f"--seeds {text!r}: {part!r} is not an integer (expected e.g. 1,2,3)") from None
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {text!r} repeats a seed")
    return seeds


def parse_grid(settings: list[str], base: Preset) -> dict[str, list]:
    """``["critic_lr=1e-4,3e-4", ...]`` -> {"critic_lr": [1e-4, 3e-4], ...} (:func:`policies.d4pg.presets.parse_settings`);
    a bad one raises :class:`SweepError` naming it."""
    try:
        return parse_settings(settings, base)
    except ValueError as exc:
        raise SweepError(str(exc)) from None


def plan_trials(grid: dict[str, list], seeds: list[int]) -> list[dict]:
    """One entry per grid point x seed: ``{"point": {key: value}, "seed": s, "dir": relative folder}``."""
    trials = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values, strict=True))
        folder = Path("trials", *([",".join(f"{k}={v}" for k, v in point.items())] if point else []))
        trials.extend({"point": point, "seed": s, "dir": str(folder / f"seed{s}")} for s in seeds)
    return trials


def run_trial(sweep_dir: str, trial: dict, base: dict, minutes: float, threads: int, actors: int) -> dict:
    """Train one trial to ``minutes`` in its folder (resuming it if it has a checkpoint)."""
    from policies.training.trainer import Trainer

    out = Path(sweep_dir) / trial["dir"]
    preset = Preset.from_dict(base).with_changes(**trial["point"])
    resume = (out / "checkpoint.pt").is_file()
    trainer = Trainer(preset, out, seed=trial["seed"], resume=resume, threads=threads, actors=actors, progress=False)
    trainer.run(minutes)
    result = {
        "dir": trial["dir"],
        "seed": trial["seed"],
        "point": trial["point"],
        "wall_time_s": round(trainer.wall_time, 1),
        "env_steps": trainer.env_steps,
        "updates": trainer.learner.updates,
        "best_capture_rate": trainer.best["capture_rate"],
    }
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result


def finished(sweep_dir: Path, trial: dict, minutes: float) -> bool:
    """Whether the trial already trained for ``minutes``."""
    path = sweep_dir / trial["dir"] / "result.json"
    return path.is_file() and json.loads(path.read_text())["wall_time_s"] >= minutes * 60.0 - 0.05


def _error(message: str) -> int:
    print(f"capturelab sweep: error: {message}", file=sys.stderr)
    return 2


def _definition(args) -> dict:
    """The sweep's definition from the command line, validated (raises SweepError)."""
    if args.seeds is None or args.minutes is None:
        raise SweepError("a new sweep needs --seeds and --minutes")
    preset = get_preset(args.preset or DEFAULTS["preset"])
    if args.eval_episodes:
        preset = preset.with_changes(eval_episodes=args.eval_episodes)
    seeds = parse_seeds(args.seeds)
    grid = parse_grid(args.set, preset)
    actors = DEFAULTS["actors"] if args.actors is None else args.actors
    for envs in grid.get("num_envs", [preset.num_envs]):
        if actors > envs:
            raise SweepError(f"--actors {actors} exceeds num_envs {envs}")
    return {
        "preset": preset.as_dict(),
        "seeds": seeds,
        "grid": grid,
        "minutes": args.minutes,
        "threads": args.threads or DEFAULTS["threads"],
        "actors": actors,
        "trials": plan_trials(grid, seeds),
    }


def _resumed_definition(args, sweep_json: Path) -> dict:
    definition = json.loads(sweep_json.read_text())
    given = {"--preset": (args.preset, definition["preset"]["name"])}
    if args.seeds is not None:
        given["--seeds"] = (parse_seeds(args.seeds), definition["seeds"])
    if args.set:
        given["--set"] = (parse_grid(args.set, get_preset(definition["preset"]["name"])), definition["grid"])
    for flag in ("threads", "actors"):
        given[f"--{flag}"] = (getattr(args, flag), definition[flag])
    for flag, (value, stored) in given.items():
        if value is not None and value != stored:
            raise SweepError(f"--resume continues the sweep as defined: {flag} {value} differs from its {stored}")
    if args.minutes is not None:
        definition["minutes"] = args.minutes
    return definition


def main(args) -> int:
    out = Path(args.out)
    sweep_json = out / "sweep.json"
    try:
        if args.resume:
            if not sweep_json.is_file():
                raise SweepError(f"cannot resume: {sweep_json} does not exist")
            definition = _resumed_definition(args, sweep_json)
        else:
            if out.exists():
                raise SweepError(f"{out} already exists; pass --resume to continue its sweep or choose another --out")
            definition = _definition(args)
    except SweepError as exc:
        return _error(str(exc))

    minutes = definition["minutes"]
    todo = [t for t in definition["trials"] if not finished(out, t, minutes)]
    print(
        f"sweep {out}: {len(definition['trials'])} trials ({len(definition['trials']) - len(todo)} already "
        f"finished), {definition['threads']} CPU(s) and {definition['actors']} worker(s) each, {minutes:g} min each",
        file=sys.stderr,
    )
    if not todo:
        return _done(out, definition)

    from policies.training.raycluster import RayUnavailable, cluster_cpus, connect

    try:
        ray, started = connect(args.ray, num_cpus=os.cpu_count() or 1)
    except RayUnavailable as exc:
        return _error(str(exc))
    try:
        need = definition["threads"] + definition["actors"]
        if cluster_cpus(ray) < need:
            return _error(
                f"one trial needs {need} CPUs (--threads + --actors); the Ray cluster has {cluster_cpus(ray):g}"
            )
        out.mkdir(parents=True, exist_ok=True)
        sweep_json.write_text(json.dumps(definition, indent=2))
        return _run(ray, out, definition, todo)
    finally:
        if started:
            ray.shutdown()


def _done(out: Path, definition: dict) -> int:
    print(json.dumps({"out": str(out), "trials": len(definition["trials"]), "report": f"capturelab report {out}"}))
    return 0


def _run(ray, out: Path, definition: dict, todo: list[dict]) -> int:
    """Run the trials ``todo`` as Ray tasks; 0 when all finished, 1 when some failed."""
    minutes, threads = definition["minutes"], definition["threads"]
    task = ray.remote(max_retries=TASK_RETRIES)(run_trial).options(num_cpus=threads)
    pending = {
        task.remote(str(out.resolve()), t, definition["preset"], minutes, threads, definition["actors"]): t
        for t in todo
    }
    results_path = out / "trial_results.json"
    results = json.loads(results_path.read_text()) if results_path.is_file() else {}
    failed = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        trial = pending.pop(ready[0])
        try:
            result = ray.get(ready[0])
        except ray.exceptions.RayError as exc:
            failed.append(trial["dir"])
            print(f"[sweep] {trial['dir']} failed: {str(exc).splitlines()[0]}", file=sys.stderr)
            continue
        results[trial["dir"]] = result
        results_path.write_text(json.dumps(results, indent=2))
        print(
            f"[sweep] {trial['dir']} finished: {result['updates']} updates, {result['env_steps']} env steps, "
            f"best greedy capture {result['best_capture_rate']:.1%}",
            file=sys.stderr,
        )
    if failed:
        print(f"capturelab sweep: {len(failed)} trial(s) failed: {', '.join(failed)}; --resume retries them")
        return 1
    return _done(out, definition)
