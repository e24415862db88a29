"""What a person is told when a control of theirs is refused: plain words, never code.

Every panel runs a person's GUI event through :func:`for_person`, so a refusal reads the same
wherever it happens (and the server's own writes to a control, which have no client, do nothing).
"""

from __future__ import annotations

import re
from collections.abc import Callable

CONTROL_LABELS = {
    "release_capture": "“Release capture”",
    "stop_target": "“Stop target spin”",
    "set_target_spin": "the spin",
    "grab": "a grab",
    "drag_to": "a drag",
}
"""How a refusal names an action: the panel's words for it, not the code's."""
CODE_CALL = re.compile(r"\b([A-Za-z_][A-Za-z0-9_]*)\(\)")
SNAKE_CASE = re.compile(r"\b[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)+\b")


def plain_language(message: str) -> str:
    """A refusal's text for a person: no call syntax, no snake_case names (``release_capture()``
    becomes “Release capture”); a leading ``name(): `` is dropped, the rest starts with a capital."""
    text = re.sub(r"^\s*[A-Za-z_][A-Za-z0-9_]*\(\):\s*", "", message)
    text = CODE_CALL.sub(lambda m: CONTROL_LABELS.get(m.group(1), m.group(1).replace("_", " ")), text)
    text = SNAKE_CASE.sub(lambda m: CONTROL_LABELS.get(m.group(0), m.group(0).replace("_", " ")), text)
    return text[:1].upper() + text[1:]


def for_person(event, fn: Callable[[], object], title: str = "Not applied") -> bool:
    """Run ``fn`` for a person's GUI ``event``; a ``KeyError`` or ``ValueError`` it raises is shown
    to that person alone as a notification ``title`` in plain language. Returns whether ``fn`` ran
    and succeeded (False also for an event without a client: the server's own write)."""
    if event.client is None:
        return False
    try:
        fn()
    except (KeyError, ValueError) as exc:
        text = plain_language(str(exc).strip("'\""))
        event.client.add_notification(title, text, auto_close_seconds=6.0, color="red")
        return False
    return True
