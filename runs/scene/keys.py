"""How a scene key is declared: its default, SI unit, meaning and allowed values, once.

Each section of a scene is a frozen dataclass whose fields are declared with :func:`key`; the
declaration is what validation checks against (``runs.scene.validate``) and what the key
table prints (:func:`table`, ``gyrorod keys``).
"""

from __future__ import annotations

import copy
from dataclasses import MISSING, dataclass, field, fields, replace
from functools import partial
from typing import Any

AUTO = "auto"
"""The value of a key left to ``discretization.accuracy`` (None in the dataclasses)."""

KINDS = ("float", "int", "profile", "bool", "str", "list", "floats", "dict")
"""What a key's value is: a number, an integer, a number or a table of a profile along the rod,
a boolean, one string of ``choices``, a list of ``choices``, a list of numbers, a table."""


@dataclass(frozen=True)
class KeySpec:
    """What a scene key means and allows (the metadata of its dataclass field).

    Attributes:
        unit: its SI unit ("-" when dimensionless).
        doc: one line saying what it means.
        kind: one of :data:`KINDS`.
        lo, hi: the allowed range of a number (None: unbounded), open at an end with
            ``lo_open`` / ``hi_open``.
        choices: the allowed strings of a "str" or "list" key.
        auto: the key may be "auto" (None), a value the run chooses for its accuracy target.
    """

    unit: str
    doc: str
    kind: str = "float"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    auto: bool = False

    def range_text(self) -> str:
        """The allowed values as the key table and every error message say them."""
        if self.auto:
            return f"{AUTO} or " + replace(self, auto=False).range_text()
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        lo, hi = self.lo, self.hi
        if lo is None and hi is None:
            if self.kind == "floats":
                return "an array of finite numbers"
            return "any finite number" if self.kind in ("float", "profile") else self.kind
        left = "(" if (lo is None or self.lo_open) else "["
        right = ")" if (hi is None or self.hi_open) else "]"
        return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"

    @property
    def unit_suffix(self) -> str:
        """`` m``, `` rad/s``, ... after a value; empty for a dimensionless key."""
        return "" if self.unit == "-" else " " + self.unit


def key(default: Any, unit: str, doc: str, kind: str = "float", **allowed: Any) -> Any:
    """Declare a scene key: a dataclass field whose metadata is its :class:`KeySpec`.

    ``allowed`` takes the range and choices of :class:`KeySpec` (``lo``, ``hi``, ``lo_open``,
    ``hi_open``, ``choices``, ``auto``).
    """
    meta = {"key": KeySpec(unit, doc, kind, **allowed)}
    if isinstance(default, (dict, list)):
        return field(default_factory=partial(copy.copy, default), metadata=meta)
    return field(default=default, metadata=meta)


def spec(section: type, name: str) -> KeySpec:
    """The :class:`KeySpec` of key ``name`` of a section dataclass."""
    return next(f for f in fields(section) if f.name == name).metadata["key"]


def table(sections: dict[str, type]) -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, meaning) for every key of ``sections``: the key table."""
    rows = []
    for sec_name, cls in sections.items():
        for f in fields(cls):
            s = f.metadata["key"]
            default = f.default_factory() if f.default_factory is not MISSING else f.default
            rows.append(
                (
                    f"{sec_name}.{f.name}",
                    s.unit,
                    repr(AUTO if default is None else default),
                    s.range_text(),
                    s.doc,
                )
            )
    return rows
