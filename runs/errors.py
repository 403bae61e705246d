"""The error every bad input ends in: one line naming the field, the value and what is allowed.

Defined here, below every other ``runs`` module, so that modules ``runs.scene`` itself uses
(``runs.scene.petsc_options``) can raise it too; ``runs.scene.SceneError`` is the same class.
A message shows what the user gave through :func:`shown` and :func:`shown_key`, so that a 7 MB
string, a 5000-digit integer or a key holding a newline is named in one short line;
:func:`one_line` is the command line's last safeguard before it prints a message.
"""

from __future__ import annotations

import math

MAX_SHOWN = 60
"""Characters of a value a message shows (the rest is cut, its length said)."""

MAX_LINE = 1000
"""Characters of an error line the command line prints."""


class SceneError(ValueError):
    """A scene value is missing, misspelled, of the wrong type or out of range."""


def shown(value, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` for a message: control characters escaped, cut to about ``limit``.

    An integer too long to print (Python's int-string limit) or to read is named by its size.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        digits = int(value.bit_length() * math.log10(2)) + 1
        return f"an integer of ~{digits} digits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # (a huge int nested in a list; a deep list)
        return f"a {type(value).__name__} too large to show"
    if len(text) <= limit:
        return text
    return f"{text[: limit - 10]}...{text[-4:]} ({len(text)} characters)"


def shown_key(key) -> str:
    """A key as a message names it: as it is if plain, else its (cut) ``repr``."""
    if isinstance(key, str) and key and key.isprintable() and key.strip() == key:
        return key if len(key) <= MAX_SHOWN else shown(key)
    return shown(key)


def one_line(text: str, limit: int = MAX_LINE) -> str:
    """``text`` as one printable line of at most about ``limit`` characters."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    if len(text) <= limit:
        return text
    keep = 2 * limit // 5
    return f"{text[:keep]} [... {len(text) - 2 * keep} characters cut ...] {text[-keep:]}"


__all__ = ["MAX_SHOWN", "SceneError", "one_line", "shown", "shown_key"]
