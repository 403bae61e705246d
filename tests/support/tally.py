"""How the fault campaign counts a case: handled, a traceback, or data lost."""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass
class Tally:
    """Counts of one family of cases."""

    family: str
    tried: int = 0
    handled: int = 0
    tracebacks: int = 0
    lost: int = 0
    notes: list = field(default_factory=list)

    def add(self, outcome: str, note: str = "") -> None:
        """Count one case: ``"handled"``, ``"traceback"`` or ``"lost"``."""
        self.tried += 1
        if outcome == "handled":
            self.handled += 1
        elif outcome == "traceback":
            self.tracebacks += 1
        else:
            self.lost += 1
        if outcome != "handled" and note:
            self.notes.append(note)


ONE_LINE = re.compile(r"^[^\n]+$")


def clean_refusal(exc: BaseException) -> bool:
    """A SceneError of one line that names what it refuses (``field: ...``)."""
    from runs.scene import SceneError

    text = str(exc)
    return isinstance(exc, SceneError) and bool(ONE_LINE.match(text)) and ": " in text
