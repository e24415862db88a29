"""A shipped policy's model card: ``MODEL_CARD.md`` rendered from ``model_card.json``, nothing else.

Those are ``d4pg``'s files; another policy shipped beside it under ``NAME`` (``ship --name NAME``)
has ``NAME.pt``, ``NAME.json``, ``NAME.md`` and ``figures-NAME/`` (:class:`ShippedFiles`).

``policies.shipping.ship`` writes the JSON (every measured figure) and then the card. Narrative that no
measurement produces goes into the JSON too, so a rerun of the renderer never loses it:

* ``notes``: a list of ``{"title", "text"}`` (Markdown), rendered as the card's last section;
* ``learning_curve_figures``: the Fig. 3-style PNGs of the run (``capturelab report RUN``),
  copied into the policy's figures folder, paths relative to ``policies/trained/``.

To rewrite the card after editing the JSON (no training, no evaluation)::

    .venv/bin/python -m policies.shipping.model_card [--name NAME]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

from policies.registry import SHIPPED_NAME, TRAINED_DIR, available_policies, card_path

DEFAULT_ROLE = "shipped guidance policy"
"""The card title's words on what a policy is for when its card names no ``role``."""
NAME_PATTERN = re.compile(r"[a-z0-9][a-z0-9-]{0,31}")
"""A name another shipped policy may take: lower case, digits and hyphens, at most 32 characters."""


@dataclass(frozen=True)
class ShippedFiles:
    """Where the shipped policy ``name`` lives in ``policies/trained/``."""

    name: str

    @classmethod
    def checked(cls, name: str) -> ShippedFiles:
        """The files of ``name``; ValueError when it is no name a policy may ship under (a baseline's, or
        not of :data:`NAME_PATTERN`)."""
        if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
            raise ValueError(f"policy name {name!r} must be 1 to 32 lower-case letters, digits or hyphens")
        taken = [n for n in available_policies() if not (TRAINED_DIR / f"{n}.pt").is_file()] + ["manual"]
        if name in taken:
            raise ValueError(f"policy name {name!r} is a built-in policy's ({', '.join(taken)})")
        return cls(name)

    @property
    def weights(self) -> Path:
        return TRAINED_DIR / f"{self.name}.pt"

    @property
    def card_json(self) -> Path:
        return card_path(self.name)

    @property
    def card_markdown(self) -> Path:
        return TRAINED_DIR / ("MODEL_CARD.md" if self.name == SHIPPED_NAME else f"{self.name}.md")

    @property
    def figures(self) -> Path:
        return TRAINED_DIR / ("figures" if self.name == SHIPPED_NAME else f"figures-{self.name}")


CARD_JSON = ShippedFiles(SHIPPED_NAME).card_json
CARD_MARKDOWN = ShippedFiles(SHIPPED_NAME).card_markdown


WIDTH = 116
"""Line width of the generated prose."""


def _wrapped(text: str, indent: str = "") -> list[str]:
    return textwrap.wrap(text, WIDTH, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _num(x, fmt="{:.2f}") -> str:
    return "-" if x is None else fmt.format(x)


def _training(card: dict) -> list[str]:
    p, whole = card["preset"], card["training"]["whole_run"]
    at = card["training"]["at_last_chosen_snapshot"] or {}
    return [
        "## Training",
        "",
        f"* Preset `{p['name']}`, seed {card['seed']}, run folder `{card['run']}`; task variant `{p['variant']}` (the paper's",
        f"  task as the original code trained it). Training-only shaping: collision penalty {p['collision_penalty']:g} phased in",
        (
            f"  from {p['penalty_start_steps']:,} to {p['penalty_start_steps'] + p['penalty_ramp_steps']:,} env steps"
            " (every return and evaluation here is the unshaped reward)."
        ),
        (
            f"* {p['num_envs']} batched envs, {p['updates_per_step']} updates per batched step, batch {p['batch_size']}, "
            f"actor lr {p['actor_lr']:g}, critic lr {p['critic_lr']:g}, tau {p['tau']:g}, bf16 {p['bf16']}, "
            f"noise {p['noise_max']:g} to {p['noise_min']:g} x the original sigma across envs."
        ),
        (
            f"* Whole run: {whole['wall_time_s'] / 60:.1f} min wall time, {whole['env_steps']:,} env steps, "
            f"{whole['updates']:,} learner updates, {whole['episodes']:,} training episodes."
        ),
        (
            f"* Shipped actor: {card['chosen_actor']}; its last snapshot was taken at "
            f"{float(at.get('wall_time', 'nan')) / 60:.1f} min, {int(float(at.get('env_steps', 0))):,} env steps, "
            f"{int(float(at.get('updates', 0))):,} updates."
        ),
        f"* Machine: {card['machine']}, shared with other work during the run.",
        "",
    ]


def _summary_cells(s: dict) -> str:
    """The capture, return, post-capture rate and outcome cells of an evaluation summary."""
    pc = s["post_capture_rate_deg_s"]
    return (
        f"{_pct(s['capture_rate'])} | {s['mean_return']:.1f} | {_num(pc['mean'])} ± {_num(pc['std'])} | "
        + ", ".join(f"{k} {v}" for k, v in s["outcomes"].items())
        + " |"
    )


def _bin_table(bins: list[dict], key: str = "spin_deg_s", label: str = "spin [deg/s]") -> list[str]:
    """The capture rate per bin of an evaluation summary (bins of ``key``), as a one-row table."""
    return [
        f"| {label} | " + " | ".join(f"{b[key][0]:+.0f}..{b[key][1]:+.0f}" for b in bins) + " |",
        "|---|" + "---|" * len(bins),
        "| capture | " + " | ".join(_pct(b["capture_rate"]) for b in bins) + " |",
    ]


def _evaluation(card: dict) -> list[str]:
    ev, paper = card["evaluation"], card["paper"]
    lines = [
        "## Evaluation (greedy, paper's task, unshaped reward)",
        "",
        "| | episodes | capture | mean return | post-capture rate mean ± std [deg/s] | outcomes |",
        "|---|---|---|---|---|---|",
    ]
    for label, s in (("analytic, seed 0", ev["analytic"]), ("pymunk twin, seed 0", ev["pymunk"])):
        lines.append(f"| {label} | {s['episodes']} | " + _summary_cells(s))
    bins = ev["analytic"]["capture_rate_by_spin_bin"]
    lines += [
        f"| paper's shipped policy (35 videos) | 35 | {_pct(paper['capture_rate'])} | {paper['mean_return']} | "
        f"{paper['post_capture_rate_deg_s']['mean']} ± {paper['post_capture_rate_deg_s']['std']} | |",
        "",
        (
            f"Artifact check (`tests/policies/test_policy_artifact.py`): 200 analytic episodes, seed 0: "
            f"{_pct(ev['analytic_guard']['capture_rate'])}."
        ),
        "",
        "Capture rate per 2 deg/s target-spin bin (analytic, 1000 episodes):",
        "",
        *_bin_table(bins),
        "",
    ]
    bearing = ev["analytic"].get("capture_rate_by_start_bearing")
    if bearing:
        lines += [
            *_wrapped(
                "Capture rate per 45 deg bin of the start bearing (analytic, 1000 episodes): where the chaser's centre "
                "starts as seen from the docking port, from the cone's axis, anticlockwise positive "
                "(`sim.geometry.cone_bearing`):"
            ),
            "",
            *_bin_table(bearing, "bearing_deg", "start bearing [deg]"),
            "",
        ]
    return lines


def _run_cell(e: dict) -> str:
    """One run of the laboratory programme as a table cell: when it captured and the spin left, or how it ended."""
    if e["captured"]:
        return f"captured at {e['capture_time_s']:.1f} s, {e['post_capture_rate_deg_s']:+.2f} deg/s"
    return f"{e['outcome']} (return {e['return']:.0f})"


def _experiments(card: dict) -> list[str]:
    experiments = card["evaluation"]["experiments"]
    lines = [
        "## Laboratory experiments (Table 4 x 5 trials, perturbations from IC 2)",
        "",
        "Trial 0 is the exact Table 4 start; trials 1-4 add up to ±1 cm / ±2 deg placement error. Push: at t = 8 s the",
        "chaser base gets Δv = 0.05 m/s along -y. Stop-and-turn: at t = 8 s the target stops spinning and turns +60 deg.",
        "",
        "| run | analytic | pymunk |",
        "|---|---|---|",
    ]
    by_name = {sim: {e["name"]: e for e in experiments[sim]} for sim in experiments}

    for name in by_name["analytic"]:
        lines.append(f"| {name} | {_run_cell(by_name['analytic'][name])} | {_run_cell(by_name['pymunk'][name])} |")
    folder = ShippedFiles(card["policy"]).figures.relative_to(TRAINED_DIR)
    lines += ["", f"Fig. 6-style plots of the pymunk runs: `{folder}/`."]
    figures = card.get("learning_curve_figures") or []
    if figures:
        listed = ", ".join(f"`{f}`" for f in figures)
        lines += _wrapped(f"Learning curves of the run (`capturelab report {card['run']}`): {listed}.")
    lines.append("")
    return lines


def _robustness(card: dict) -> list[str]:
    robustness = card["evaluation"].get("robustness")
    if not robustness:
        return []
    from sim.realism import get_realism

    lines = [
        "## Robustness (analytic, 1000 episodes, seed 0, evaluation conditions of `sim/realism.py`)",
        "",
        "| condition | what changes | capture | mean return | post-capture rate mean ± std [deg/s] | outcomes |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in {"ideal": card["evaluation"]["analytic"], **robustness}.items():
        lines.append(f"| `{name}` | {get_realism(name).description} | " + _summary_cells(s))
    wide = robustness.get("wide_spin")
    if wide:
        lines += [
            "",
            "Capture rate per 2 deg/s spin bin under `wide_spin` (training covered -10..+10 deg/s):",
            "",
            *_bin_table(wide["capture_rate_by_spin_bin"]),
        ]
    lines.append("")
    return lines


def _lab_realism(card: dict) -> list[str]:
    lab = card["evaluation"].get("lab_realism")
    if not lab:
        return []
    from sim.realism import get_realism

    lines = [
        "## The lab's imperfections (pymunk twin, seed 0)",
        "",
        *_wrapped(
            "Each imperfection of `sim/realism.py` alone, then all at once (`spot-lab`); fuel is the approach's "
            "thruster impulse, the integral of |F| + |τ_c| / r [N s], mean over all episodes."
        ),
        "",
        "| condition | what changes | episodes | capture | mean abs post-capture rate [deg/s] | fuel [N s] | outcomes |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in lab.items():
        fuel = (s.get("approach_fuel_n_s") or {}).get("all") or {}
        lines.append(
            f"| `{name}` | {get_realism(name).description} | {s['episodes']} | {_pct(s['capture_rate'])} | "
            f"{_num(s['post_capture_rate_deg_s']['mean_abs'])} | {_num(fuel.get('mean'))} | "
            + ", ".join(f"{k} {v}" for k, v in s["outcomes"].items())
            + " |"
        )
    lines.append("")
    return lines


def _strength(card: dict) -> list[str]:
    tables = card["evaluation"].get("strength")
    if not tables:
        return []
    names = list(tables)
    first = tables[names[0]]
    strengths = first["strengths"]
    lines = [
        "## Capture against each imperfection's strength",
        "",
        *_wrapped(
            f"Analytic model, {first['episodes']} seeded Table 3 starts (seed {first['seed']}), the same in every cell: "
            "each imperfection alone at f times the lab's value in every episode, then all at once "
            "(`policies/evaluation/strength.py`; `bench/imperfection_strength.py` prints it). Capture in %, "
            + " / ".join(f"`{n}`" for n in names)
            + "; '-' where an imperfection does not go so far (plumes stop at an efficiency of 1)."
        ),
        "",
        "| imperfection | " + " | ".join(f"f = {f:g}" for f in strengths) + " |",
        "|---|" + "---|" * len(strengths),
    ]
    for row in first["capture"]:
        cells = []
        for k in range(len(strengths)):
            values = [tables[n]["capture"][row][k] for n in names]
            cells.append("-" if values[0] is None else " / ".join(f"{100 * v:.1f}" for v in values))
        lines.append(f"| {row.replace('_', ' ')} | " + " | ".join(cells) + " |")
    spins = [
        f"`{n}` " + ", ".join("-" if v is None else f"{v:.2f}" for v in tables[n]["all_post_capture_abs_deg_s"])
        for n in names
    ]
    lines += [
        "",
        *_wrapped("Mean |post-capture spin| of the all-at-once row per f [°/s]: " + "; ".join(spins) + "."),
        "",
    ]
    return lines


def _flight(card: dict) -> list[str]:
    """How the policy flies, where its card says (``flight``), and what its candidates were selected under."""
    flight = card.get("flight")
    if not flight:
        return []
    selection = card["selection"]
    return [
        *_wrapped(
            f"Flies with the controller's tracking feedback k = {flight['tracking_gain']:g} "
            f"(`sim.controller.TrackingController`) and the thruster allocation's plume avoidance "
            f'λ = {flight["plume_avoidance"]:g} (`docs/realism.md`, "Plume avoidance"): every figure below is flown '
            "that way, plume avoidance wherever the twin's thruster allocation runs, and the playground flies it so "
            f"(`policies.registry.flight`). Its candidates were selected on {selection['episodes']} starts of seed "
            f"{selection['seed']} under `{selection.get('realism', 'ideal')}`."
        ),
        "",
    ]


def _lab_programme(card: dict) -> list[str]:
    """The programme and the peers under the lab condition the policy was selected under, where the card has them."""
    ev = card["evaluation"]
    programme, peers = ev.get("lab_experiments"), ev.get("lab_peers")
    if not programme:
        return []

    condition = programme["realism"]
    lines = [
        f"## Under `{condition}` (pymunk twin)",
        "",
        f"The laboratory programme (Table 4 x 5 trials, both perturbations) under `{condition}`:",
        "",
        "| run | pymunk twin |",
        "|---|---|",
        *(f"| {e['name']} | {_run_cell(e)} |" for e in programme["runs"]),
        "",
        *_wrapped(
            f"Each policy under `{condition}` on the same seed-0 starts, flown the same way (`capturelab evaluate "
            f"--sim pymunk --realism {condition}` with the flight's flags):"
        ),
        "",
        "| policy | episodes | capture | mean return | post-capture rate mean ± std [deg/s] | outcomes |",
        "|---|---|---|---|---|---|",
        *(f"| `{name}` | {s['episodes']} | " + _summary_cells(s) for name, s in peers["rows"].items()),
        "",
    ]
    return lines


def _comparison(card: dict) -> list[str]:
    comparison = card.get("comparison")
    if not comparison:
        return []
    from policies.evaluation.comparison import table

    return [
        "## Learned against classical guidance",
        "",
        *_wrapped(
            f"The same {comparison['analytic']} seeded Table 3 starts (seed {comparison['seed']}) in the analytic "
            f"model and the first {comparison['twin']} of them in the twin; `classical` detumbles after capture in "
            "the twin (`bench/guidance_comparison.py` prints this table; columns in `policies/evaluation/comparison.py`)."
        ),
        "",
        table(comparison["rows"]),
        "",
    ]


def _seed_rows(section: dict) -> list[str]:
    """The per-seed table and each point's IQM line of a ``seeds`` or ``levers`` section."""
    lines = [
        "| preset | seed | final capture | best evaluation | updates | wall time [min] | first at ≥ 95 % [min] |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in section["points"]:
        for seed, final in p["final_capture_rate"].items():
            lines.append(
                f"| {p['label']} | {seed} | {_pct(final)} | {_pct(p['best_capture_rate'][seed])} | "
                f"{p['updates'][seed]:,} | {p['minutes'][seed]:.0f} | {_num(p['minutes_to_95'][seed], '{:.0f}')} |"
            )
    for p in section["points"]:
        lo, hi = p["iqm_ci95"]
        interval = f"[{_pct(lo)}, {_pct(hi)}]" if lo is not None else "(needs ≥ 2 seeds)"
        lines.append("")
        lines.append(
            f"IQM of the final capture rate, {p['label']}, {len(p['seeds'])} seeds: {_pct(p['iqm'])}, 95 % interval {interval}."
        )
    lines.append("")
    return lines


def _seeds(card: dict) -> list[str]:
    seeds = card.get("seeds")
    if not seeds:
        return []
    runs = " ".join(seeds["runs"])
    return [
        "## Seeds",
        "",
        *_wrapped(
            "Final greedy capture rate of each seed (its last evaluation: 512 fixed analytic episodes kept out of "
            f"replay), as `capturelab report {runs} --out DIR` prints it; interval: {seeds['interval']}."
        ),
        "",
        *_seed_rows(seeds),
    ]


def _budget_words(budget: dict) -> tuple[str, str]:
    """``capturelab report``'s flag and amount for a budget ``{"kind", "amount"}``, and the budget in words."""
    amount = budget["amount"]
    if budget["kind"] == "updates":
        return f"--at-updates {int(amount)}", f"{int(amount):,} learner updates"
    return f"--at-minutes {amount:g}", f"{amount:g} minutes of wall time"


def _budget_table(section: dict | None, title: str, arms: str) -> list[str]:
    """A ``levers`` or ``learning_speed`` section: its runs cut at one budget, as ``capturelab report
    RUNS --out DIR --at-updates N`` (or ``--at-minutes M``) prints it; ``arms`` says what the runs are."""
    if not section:
        return []
    runs = " ".join(section["runs"])
    short = section["short_of_budget"]
    flag, within = _budget_words(section["budget"])
    return [
        title,
        "",
        *_wrapped(
            f"{arms}, every run cut at {within} (its final capture is its last greedy evaluation within that budget), "
            f"as `capturelab report {runs} --out DIR {flag}` prints it"
            + (f"; short of the budget: {', '.join(short)}" if short else "")
            + "."
        ),
        "",
        *_seed_rows(section),
    ]


def _levers(card: dict) -> list[str]:
    return _budget_table(
        card.get("levers"),
        "## Ablation: the preset's levers at equal budget",
        "The preset and its ablation arms on the same seeds (the preset's seeds trained longer)",
    )


def _learning_speed(card: dict) -> list[str]:
    return _budget_table(
        card.get("learning_speed"),
        "## Learning speed: the learner's arms at equal wall time",
        "Runs from scratch of the arms",
    )


def _ablations(card: dict) -> list[str]:
    rows = card.get("ablations")
    if not rows:
        return []
    lines = [
        "## Ablation: the averaged actor",
        "",
        *_wrapped(
            "The same training run read out two ways at its final checkpoint (same budget, same critic): the Polyak "
            "average of the actor that the preset keeps and evaluates, and the raw actor it averages; 1000 analytic "
            "episodes each, seed 0."
        ),
        "",
        "| run | seed | updates | tau | averaged: capture / return | raw: capture / return |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['run']}` | {r['seed']} | {r['updates']:,} | {r['actor_average_tau']:g} | "
            f"{_pct(r['averaged']['capture_rate'])} / {r['averaged']['mean_return']:.1f} | "
            f"{_pct(r['raw']['capture_rate'])} / {r['raw']['mean_return']:.1f} |"
        )
    lines.append("")
    return lines


def _notes(card: dict) -> list[str]:
    notes = card.get("notes") or []
    if not notes:
        return []
    lines = ["## Notes", ""]
    lines += [f"* **{note['title']}.** {note['text']}" for note in notes]  # one line each: numbers stay with units
    lines.append("")
    return lines


def render(card: dict) -> str:
    """The Markdown model card of ``card`` (the parsed ``model_card.json``)."""
    name = card["policy"]
    files = ShippedFiles(name)
    command = "python -m policies.shipping.model_card" + ("" if name == SHIPPED_NAME else f" --name {name}")
    hidden = "-".join(str(h) for h in card["preset"]["hidden"])
    lines = [
        f"# Model card: `{name}` ({card.get('role', DEFAULT_ROLE)})",
        "",
        *_wrapped(
            f"Generated from `{files.card_json.name}` by `{command}` (all figures are measured; see that file for every "
            f"number). Weights: `{files.weights.name}`, an actor state dict (16-{hidden}-6, tanh scaled to the action "
            f'bounds), loaded with `torch.load(..., weights_only=True)` by `policies.registry.load_policy("{name}")`.'
        ),
        "",
    ]
    sections = (
        _flight,
        _training,
        _evaluation,
        _robustness,
        _lab_realism,
        _lab_programme,
        _strength,
        _comparison,
        _seeds,
        _ablations,
        _levers,
        _learning_speed,
        _experiments,
        _notes,
    )
    for section in sections:
        lines += section(card)
    return "\n".join(lines)


def write(card: dict) -> None:
    """Write ``card`` as its policy's card JSON and its rendering as the Markdown card (:class:`ShippedFiles`)."""
    files = ShippedFiles(card["policy"])
    files.card_json.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    files.card_markdown.write_text(render(card), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """Rewrite a shipped policy's Markdown card from its committed card JSON."""
    parser = argparse.ArgumentParser(description="render a shipped policy's model card from its JSON")
    parser.add_argument("--name", default=SHIPPED_NAME, help=f"the shipped policy (default {SHIPPED_NAME})")
    args = parser.parse_args(argv)
    files = ShippedFiles(args.name)
    if not files.card_json.is_file():
        parser.error(f"no card JSON for policy {args.name!r} ({files.card_json.name} is not in {TRAINED_DIR})")
    card = json.loads(files.card_json.read_text(encoding="utf-8"))
    files.card_markdown.write_text(render(card), encoding="utf-8")
    print(f"wrote {files.card_markdown}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
