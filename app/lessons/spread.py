"""The spread over worlds of what a lesson judges by: when a lesson runs in every world
(:class:`app.lessons.classwide.ClassLesson`), each world that finished its runs gives its own
figures (the lesson's :attr:`app.lessons.content.Lesson.figures`, each computed from that world's
runs by :func:`app.lessons.measures.measure`) and the choice its runs bore out
(``Lesson.judge``); :func:`spread` gathers them and :func:`spread_text` says them: per figure the
number of worlds that gave one, the median and the smallest and largest, and how many worlds bore
out each choice. Nothing is estimated: every number is one of those worlds' own, or their count,
median or extremes.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

from app.lessons.content import LETTERS, Lesson


@dataclass(frozen=True)
class WorldRuns:
    """One world's runs of a lesson at the reveal: ``world`` its number (None: the class world),
    ``measures`` one :func:`app.lessons.measures.measure` dict per run (None: its runs were not
    done when the class revealed)."""

    world: int | None
    measures: list[dict] | None


def world_name(world: int | None) -> str:
    return "the class world" if world is None else f"world {world}"


def spread(lesson: Lesson, worlds: list[WorldRuns]) -> dict:
    """The spread of ``lesson``'s figures over ``worlds`` (JSON-safe once :func:`app.session.telemetry.json_safe`
    has passed over it): ``rows`` (each counted world: ``world``, ``judged``, ``figures`` [SI, or None]),
    ``figures`` (per figure: ``name``, ``n``, ``median``, ``min``, ``max``), ``bore_out`` (worlds per
    choice), ``worlds`` (worlds counted) and ``not_done`` (the numbers of worlds not counted; None: the
    class world)."""
    rows = [
        {"world": w.world, "judged": lesson.judge(w.measures), "figures": [f.value(w.measures) for f in lesson.figures]}
        for w in worlds
        if w.measures is not None
    ]
    figures = []
    for i, figure in enumerate(lesson.figures):
        values = [r["figures"][i] for r in rows if r["figures"][i] is not None]
        figures.append(
            {
                "name": figure.name,
                "n": len(values),
                "median": statistics.median(values) if values else None,
                "min": min(values) if values else None,
                "max": max(values) if values else None,
            }
        )
    return {
        "worlds": len(rows),
        "rows": rows,
        "figures": figures,
        "bore_out": [sum(r["judged"] == c for r in rows) for c in range(len(lesson.choices))],
        "not_done": [w.world for w in worlds if w.measures is None],
    }


def spread_text(lesson: Lesson, s: dict) -> str:
    """The spread ``s`` (of :func:`spread`) as Markdown: the worlds counted, each figure's n, median
    and range, the worlds per choice, and the worlds left out."""
    counted = ", ".join(world_name(r["world"]) for r in s["rows"]) or "none"
    lines = [f"**Across the worlds**: {s['worlds']} finished the runs ({counted})."]
    for figure, stats in zip(lesson.figures, s["figures"], strict=True):
        left = s["worlds"] - stats["n"]
        if stats["n"] == 0:
            lines.append(f"- {figure.name}: no world gave one ({figure.missing}).")
            continue
        span = f"{figure.text(stats['min'])} to {figure.text(stats['max'])}"
        without = f"; {left} gave none ({figure.missing})" if left else ""
        lines.append(f"- {figure.name}: n = {stats['n']}, median **{figure.text(stats['median'])}**, {span}{without}.")
    if not lesson.figures:
        lines.append("- This lesson is judged by how each run ended.")
    lines.append("- Worlds whose runs bore out each choice: " + tally(s["bore_out"]) + ".")
    if s["not_done"]:
        names = ", ".join(world_name(w) for w in s["not_done"])
        their = "its" if len(s["not_done"]) == 1 else "their"
        lines.append(f"- Not counted: {names} ({their} runs were not done at the reveal).")
    return "\n".join(lines)


def tally(counts: list[int]) -> str:
    """Counts per choice as a person reads them (answers, or worlds)."""
    return " · ".join(f"{LETTERS[i]}: {n}" for i, n in enumerate(counts))
