"""The Learn tab's lessons: a list to pick from, the step every tab follows, and the answer buttons.

The lesson controls (pick, start, next step, end) are the panel's shared controls: only a
steering tab may press them (in classroom mode, the instructor's). The answer buttons act for
the pressing tab alone, so every tab may answer, watching tabs too
(:meth:`LessonPanel.per_tab_inputs`); :class:`app.lessons.runner.LessonRunner` counts one answer
per tab and refuses anything that is not a choice of the question being asked. *Answer key for
scripts* shows the pressing tab alone the key a script answers for that tab with
(``POST /api/lessons/answer``).

In the class world, *Runs in* chooses where a lesson's runs fly: every world (each private world
flies its own, the reveal adds the spread over the worlds) or the class world only
(:mod:`app.lessons.classwide`). A private world's tab shows the class lesson's step while it leads
that world; its own lesson controls wait meanwhile.
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from app.lessons.content import LETTERS, STEP_TITLES, STEPS
from app.lessons.runner import LessonRunner
from app.session.limits import excerpt
from app.viewer.notices import for_person
from app.viewer.panel.common import one_of

NEXT_LABELS = {
    "set_up": "Ask the question",
    "predict": "Run it",
    "run": "Reveal",
    "reveal": "Explain",
    "explain": "Finish the lesson",
}
"""The next-step button's label at each step (what pressing it does)."""


LED_NOTE = "The class lesson leads this world: the instructor steps it, and your runs fly here."


def lesson_list(runner: LessonRunner) -> str:
    """The Markdown list of the lessons, shown while none runs."""
    rows = "\n".join(f"{i}. {x['title']}" for i, x in enumerate(runner.catalogue(), start=1))
    steps = " → ".join(STEP_TITLES[s].lower() for s in STEPS)
    return (
        f"**Lessons**: each one goes {steps}. Pick one and press **Start lesson**; in a classroom the "
        f"instructor's tab leads and every tab may answer.\n\n{rows}"
    )


class LessonPanel:
    """The lesson controls, built where the panel's context is (inside the Learn tab)."""

    def __init__(self, gui: viser.GuiApi, runner: LessonRunner):
        self.runner = runner
        self._titles = {x["title"]: x["key"] for x in runner.catalogue()}
        self._shown = -1
        self.choice = gui.add_dropdown("Lesson", tuple(self._titles), hint="The lesson Start begins")
        self._places = {label: key for key, label in runner.places.items()}
        self.where = None
        if self._places:
            self.where = gui.add_dropdown("Runs in", tuple(self._places), hint="Where the lesson's runs fly")
        self.start = gui.add_button("Start lesson", icon=viser.Icon.SCHOOL)
        self.next = gui.add_button("Next step", icon=viser.Icon.PLAYER_TRACK_NEXT, disabled=True)
        self.end = gui.add_button("End lesson", icon=viser.Icon.X, disabled=True)
        self.text = gui.add_markdown(lesson_list(runner))
        self.key = gui.add_button(
            "Answer key for scripts",
            icon=viser.Icon.KEY,
            hint="This tab only: the key a script answers for this tab with (one answer per tab)",
        )
        self.answer_buttons = [
            gui.add_button(f"{letter}", visible=False, hint="Your prediction (one per tab; press another to change it)")
            for letter in LETTERS
        ]
        self._wire()

    def _wire(self) -> None:
        r = self.runner

        @self.start.on_click
        def _(event):
            where = None if self.where is None else self._places[self.where.value]
            for_person(event, lambda: r.start(self._titles[self.choice.value], where), "Not done")

        @self.next.on_click
        def _(event):
            for_person(event, r.advance, "Not done")

        @self.end.on_click
        def _(event):
            for_person(event, r.stop, "Not done")

    def _answerer(self, index: int) -> Callable[[viser.ClientHandle], None]:
        def answer(client: viser.ClientHandle) -> None:
            try:
                self.runner.answer(index, voter=client.client_id)
            except ValueError as exc:
                client.add_notification("Answer not taken", str(exc), auto_close_seconds=5.0, color="red")
                return
            client.add_notification(
                "Answer taken", f"Your prediction: {LETTERS[index]}.", auto_close_seconds=3.0, color="green"
            )

        return answer

    def _show_key(self, client: viser.ClientHandle) -> None:
        key = self.runner.answer_key(client.client_id)
        client.add_notification(
            "This tab's answer key",
            f'POST /api/lessons/answer {{"choice": 0, "key": "{key}"}} answers for this tab (a new answer '
            "replaces its earlier one); the key stops working when the tab closes.",
            auto_close_seconds=30.0,
        )

    def inputs(self, pressed: Callable[[object], object]) -> list[tuple]:
        """The shared controls with their rules (the button rule is ``pressed``)."""

        def one_of_titles(value):
            if value not in self._titles:
                raise ValueError(f"Lesson: {excerpt(value)} is not one of {list(self._titles)}")
            return value

        rules = [(self.choice, one_of_titles), (self.start, pressed), (self.next, pressed), (self.end, pressed)]
        if self.where is not None:
            rules.append((self.where, one_of("Runs in", tuple(self._places))))
        return rules

    def per_tab_inputs(self, pressed: Callable[[object], object]) -> list[tuple]:
        """The answer buttons and the key: any tab may press one, for itself."""
        answers = [(button, pressed, self._answerer(i)) for i, button in enumerate(self.answer_buttons)]
        return [*answers, (self.key, pressed, self._show_key)]

    def refresh(self) -> dict | None:
        """Drive the lesson's runs, then show its step when it changed; returns the state shown
        anew (:meth:`app.lessons.runner.LessonRunner.state`), None when nothing changed."""
        self.runner.tick()
        if self.runner.version == self._shown:
            return None
        self._shown = self.runner.version
        state = self.runner.state()
        running, led = state["lesson"] is not None, self.runner.led
        text = self.runner.text() if running else lesson_list(self.runner)
        self.text.content = f"*{LED_NOTE}*\n\n{text}" if led else text
        self.next.disabled = self.end.disabled = not running or led
        self.start.disabled = led
        if running:
            self.next.label = NEXT_LABELS[state["step"]]
        asking = running and state["step"] == "predict"
        for i, button in enumerate(self.answer_buttons):
            button.visible = asking and i < len(state["choices"])
            if button.visible:
                button.label = f"{LETTERS[i]}: {state['choices'][i]}"
        return state
