"""Parse the texts gyrorod reads (TOML, JSON, numbers) so that any input fails as one ValueError.

What the parsers of the standard library raise besides their own error, measured on issue 25's
probe: ``tomllib`` raises ValueError for an integer of more than 4300 digits (Python's
int-string limit), ``json`` raises RecursionError for a text nested 100000 deep (a valid
``summary.json``, a checkpoint's strings, a sweep point), and a TOML integer of 400 digits
parses, then ``math.isfinite`` raises OverflowError on it. Every reader of scene files,
``--set`` values, summaries, checkpoint strings and point records goes through these three
functions, which raise :class:`ParseError` (a ValueError) with one line naming what was read.

Prototype of the fix of issue 25 (causes "numbers parsed without magnitude/digit limits" and
"JSON parsed with unbounded recursion"): ``runs.scene.read_scene_data`` / ``parse_value`` /
``_check_number``, ``postprocess.io.read_summary``, ``runs.rundir.read_state``,
``runs.points.PointStore.get``, ``runs.runner._resume_state`` and
``postprocess.rundata.load_run`` are where it belongs.
"""

from __future__ import annotations

import json
import math
import tomllib

MAX_INT_DIGITS = 40
"""Digits of an integer a scene may hold: 2**63 has 19; nothing physical needs more."""


class ParseError(ValueError):
    """A text that is not what was expected, in one line."""


def loads_toml(text: str, what: str) -> dict:
    """``tomllib.loads`` that fails only with :class:`ParseError` (``what: reason``)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(f"{what}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ParseError(f"{what}: nested too deeply to be a scene") from None
    except ValueError as exc:  # (an integer beyond Python's int-string limit)
        raise ParseError(f"{what}: a number too long to read ({str(exc).split(';')[0]})") from None


def loads_json(text: str, what: str):
    """``json.loads`` that fails only with :class:`ParseError` (deep nesting included)."""
    try:
        return json.loads(text)
    except RecursionError:
        raise ParseError(f"{what}: nested too deeply to be a gyrorod file") from None
    except ValueError as exc:
        raise ParseError(f"{what}: not JSON ({exc})") from None


def finite_float(v) -> float | None:
    """``v`` as a finite float, or None (a bool, a non-number, NaN, Inf, or beyond 1e308).

    An int of any size is compared exactly (no OverflowError); more than
    :data:`MAX_INT_DIGITS` digits is None without converting it to text.
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    if isinstance(v, int):
        if v.bit_length() > MAX_INT_DIGITS * 3.33 or not -1.7e308 < v < 1.7e308:
            return None
        return float(v)
    return v if math.isfinite(v) else None


__all__ = ["MAX_INT_DIGITS", "ParseError", "finite_float", "loads_json", "loads_toml"]
