"""The sweep's grid: ``--grid`` axes and the ``--bisect`` spec, parsed and checked.

``KEY=START:STOP:NUM`` is ``numpy.linspace`` (integers if START and STOP are integers and every
value is integral); ``KEY=V1,V2,...`` is a list of TOML values. The grid is the Cartesian product
of the axes (first axis slowest).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from runs.errors import SceneError, shown
from runs.scene.files import parse_value
from runs.sweep.critical import CRITERIA, BisectSpec
from runs.sweep.points import canonical

__all__ = [
    "MAX_POINTS",
    "Axis",
    "check_points",
    "grid_points",
    "parse_axis",
    "parse_bisect",
    "parse_grid",
]

MAX_POINTS = 10**5
"""Runs a sweep may have (grid points, times a bisection's ``--scan``): a day of one-second
runs on one core, checked before any point (or its list) is made."""


@dataclass(frozen=True)
class Axis:
    """One ``--grid`` axis: a scene key path and its values, in order."""

    key: str
    values: tuple
    spec: str = ""


def _split_top_level(text: str, sep: str = ",") -> list[str]:
    """Split on ``sep`` outside brackets, braces and quotes (so TOML arrays survive)."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]


_toml_value = parse_value


def _clean_float(v: float) -> float:
    """Linspace values to 12 significant digits, so 0.1 is 0.1 and hashes are stable."""
    return float(f"{v:.12g}")


def _split_key(text: str, what: str) -> tuple[str, str]:
    if "=" not in text:
        raise SceneError(f"{what} {text!r}: expected section.key=values")
    key, raw = (s.strip() for s in text.split("=", 1))
    parts = key.split(".")
    if len(parts) < 2 or not all(p.strip() for p in parts):
        raise SceneError(
            f"{what} {text!r}: expected section.key=values, e.g. loading.alpha=1:10:10"
        )
    if not raw:
        raise SceneError(f"{what} {text!r}: no values after '='")
    return ".".join(p.strip() for p in parts), raw


def _number(text: str, what: str, name: str) -> int | float:
    v = _toml_value(text)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(f"{what}: {name} {text.strip()!r} is not a finite number")
    return v


def parse_axis(text: str) -> Axis:
    """``key=start:stop:num`` (linspace) or ``key=v1,v2,...`` (TOML values) -> :class:`Axis`.

    Raises:
        SceneError: naming the argument when the spec is malformed (the key itself is checked
            against the scene by :func:`validate_axes`).
    """
    what = f"--grid {text!r}"
    key, raw = _split_key(text, "--grid")
    if ":" in raw and not raw.lstrip().startswith(("'", '"', "[")):
        bits = raw.split(":")
        if len(bits) != 3:
            raise SceneError(f"{what}: expected start:stop:num, got {len(bits)} fields")
        start, stop = _number(bits[0], what, "start"), _number(bits[1], what, "stop")
        num = _toml_value(bits[2])
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SceneError(f"{what}: num {shown(bits[2].strip())} is not a positive integer")
        if num > MAX_POINTS:
            raise SceneError(
                f"{what}: num = {shown(num)} points; allowed at most {MAX_POINTS:.0e} points "
                "in a sweep (each is a run)"
            )
        vals = np.linspace(float(start), float(stop), num)
        if (
            isinstance(start, int)
            and isinstance(stop, int)
            and all(float(v).is_integer() for v in vals)
        ):
            values = tuple(int(round(v)) for v in vals)
        else:
            values = tuple(_clean_float(v) for v in vals)
    else:
        items = _split_top_level(raw)
        if any(not it for it in items):
            raise SceneError(f"{what}: empty value in the list")
        values = tuple(_toml_value(it) for it in items)
    if len(set(map(canonical, values))) != len(values):
        raise SceneError(f"{what}: repeated values {list(values)!r}")
    return Axis(key, values, text)


def parse_grid(specs: Sequence[str | Axis]) -> list[Axis]:
    """Parse every ``--grid``; a key given twice, or too many points in all, is an error.

    At most :data:`MAX_POINTS` points (:func:`check_points`).
    """
    axes = [s if isinstance(s, Axis) else parse_axis(s) for s in specs]
    seen = set()
    for a in axes:
        if a.key in seen:
            raise SceneError(f"--grid {a.spec!r}: key {a.key} is given twice")
        seen.add(a.key)
    check_points(axes)
    return axes


def check_points(axes: Sequence[Axis], scan: int = 1) -> int:
    """The runs a sweep of ``axes`` (a bisection scanning ``scan`` points at each) starts with.

    Raises:
        SceneError: more than :data:`MAX_POINTS`, naming the axes (and ``--scan``).
    """
    n = math.prod(len(a.values) for a in axes) * scan
    if n > MAX_POINTS:
        sizes = " x ".join(f"{len(a.values)} ({a.key})" for a in axes)
        sizes += f" x {scan} (--scan)" if scan > 1 else ""
        raise SceneError(
            f"--grid: {sizes} = {n:.3g} runs; allowed at most {MAX_POINTS:.0e} in a sweep "
            "(each point is a run): use fewer values, or sweep in parts"
        )
    return n


def grid_points(axes: Sequence[Axis]) -> list[dict]:
    """The Cartesian product of the axes as override dicts {key: value} (first axis slowest)."""
    if not axes:
        return [{}]
    return [
        dict(zip([a.key for a in axes], combo, strict=True))
        for combo in itertools.product(*[a.values for a in axes])
    ]


def parse_bisect(text: str, criterion: str = "direction", scan: int = 2) -> BisectSpec:
    """Parse ``key=lo:hi:tol`` (with ``--criterion``, ``--scan``) into a BisectSpec.

    Raises:
        SceneError: naming the argument when the spec is malformed.
    """
    what = f"--bisect {text!r}"
    key, raw = _split_key(text, "--bisect")
    bits = raw.split(":")
    if len(bits) != 3:
        raise SceneError(f"{what}: expected key=lo:hi:tol, got {len(bits)} fields after '='")
    names = ("lo", "hi", "tol")
    lo, hi, tol = (float(_number(b, what, n)) for b, n in zip(bits, names, strict=True))
    if not hi > lo:
        raise SceneError(f"{what}: hi = {hi!r} must exceed lo = {lo!r}")
    if not tol > 0:
        raise SceneError(f"{what}: tol = {tol!r} must be positive")
    if criterion not in CRITERIA:
        raise SceneError(f"--criterion {criterion!r}: allowed one of {', '.join(CRITERIA)}")
    if isinstance(scan, bool) or not isinstance(scan, int) or scan < 2:
        raise SceneError(f"--scan {shown(scan)}: must be an integer >= 2")
    if scan > MAX_POINTS:
        raise SceneError(
            f"--scan {shown(scan)}: allowed at most {MAX_POINTS:.0e} points (each is a run)"
        )
    return BisectSpec(key, lo, hi, tol, criterion, scan)
