"""Scene validation: every value against its declaration, then the checks across keys.

Runs before any solve and raises :class:`~runs.errors.SceneError` naming the field, the value
and the allowed range, in one line.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

import numpy as np

from fem.steppers.registry import FIXED_STEP_INTEGRATORS, SCENE_INTEGRATORS
from postprocess.safe_io import finite_float
from runs.errors import SceneError, shown, shown_key
from runs.scene.choice import resolve_integrator
from runs.scene.keys import AUTO, KeySpec
from runs.scene.limits import check_groups, check_solver_limits
from runs.scene.model import Scene
from runs.scene.petsc_options import check_scene_options
from runs.scene.sections import SECTIONS, Geometry
from runs.scene.tabulated import HermiteTable, ProgramError

# --- one value ---------------------------------------------------------------------------------


def type_name(v) -> str:
    """The TOML type of a value, with its article: 'an integer', 'a string', ..."""
    name = {
        bool: "boolean",
        int: "integer",
        float: "number",
        str: "string",
        list: "array",
        dict: "table",
    }.get(type(v), type(v).__name__)
    return ("an " if name[0] in "aeiou" else "a ") + name


def _check_number(path: str, v, m: KeySpec, integer: bool = False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and isinstance(v, float)):
        want = "an integer" if integer else "a number"
        raise SceneError(
            f"{path}: {shown(v)} is {type_name(v)}, expected {want} "
            f"(allowed {m.range_text()}{m.unit_suffix})"
        )
    x = finite_float(v)  # (an integer of any size compared exactly: no OverflowError)
    if x is None:
        why = "is not finite" if isinstance(v, float) else "is beyond any floating-point number"
        raise SceneError(f"{path}: {shown(v)} {why}; allowed {m.range_text()}{m.unit_suffix}")
    lo, hi = m.lo, m.hi
    bad = (lo is not None and (v < lo or (m.lo_open and v == lo))) or (
        hi is not None and (v > hi or (m.hi_open and v == hi))
    )
    if bad:
        raise SceneError(
            f"{path}: {shown(v)} is out of range; allowed {m.range_text()}{m.unit_suffix}"
        )
    return int(v) if integer else x


def _check_profile(path: str, v, m: KeySpec, length: float | None):
    if callable(v):
        return v
    if not isinstance(v, dict):
        return _check_number(path, v, m)
    keys = set(v)
    if keys == {"inner", "outer"}:
        return {k: _check_number(f"{path}.{k}", v[k], m) for k in ("inner", "outer")}
    if keys != {"s", "values"}:
        raise SceneError(
            f"{path}: a table must have keys inner/outer or s/values, got {sorted(keys)}"
        )
    s, vals = v["s"], v["values"]
    if not (isinstance(s, list) and isinstance(vals, list) and len(s) == len(vals) >= 2):
        raise SceneError(f"{path}: s and values must be arrays of equal length >= 2")
    s = [_check_number(f"{path}.s", x, replace(m, lo=0, hi=None, lo_open=False)) for x in s]
    vals = [_check_number(f"{path}.values", x, m) for x in vals]
    if any(b <= a for a, b in zip(s, s[1:], strict=False)):
        raise SceneError(f"{path}.s: {shown(s)} must increase strictly")
    if length is not None and (abs(s[0]) > 1e-12 or abs(s[-1] - length) > 1e-9 * length):
        raise SceneError(
            f"{path}.s: must run from 0 to geometry.length = {length} m, got {s[0]} to {s[-1]}"
        )
    return {"s": s, "values": vals}


def _check_bool(path: str, v, m: KeySpec, length=None):
    if not isinstance(v, bool):
        raise SceneError(f"{path}: {shown(v)} is {type_name(v)}, expected true or false")
    return v


def _check_choice(path: str, v, m: KeySpec, length=None):
    if not isinstance(v, str) or v not in m.choices:
        raise SceneError(f"{path}: {shown(v)} is not allowed; allowed {m.range_text()}")
    return v


def _check_list(path: str, v, m: KeySpec, length=None):
    if not isinstance(v, list) or any(x not in m.choices for x in v):
        raise SceneError(
            f"{path}: {shown(v)} is not allowed; allowed a list of " + ", ".join(m.choices)
        )
    return list(dict.fromkeys(v))


def _check_floats(path: str, v, m: KeySpec, length=None):
    if not isinstance(v, list):
        raise SceneError(f"{path}: {shown(v)} is {type_name(v)}, expected an array of numbers")
    num = replace(m, lo=None, hi=None)
    return [_check_number(f"{path}[{i}]", x, num) for i, x in enumerate(v)]


def _check_table(path: str, v, m: KeySpec, length=None):
    if not isinstance(v, dict):
        raise SceneError(f"{path}: {shown(v)} is {type_name(v)}, expected a table")
    for k, x in v.items():
        if not isinstance(x, (bool, int, float, str)):
            raise SceneError(
                f"{path}.{shown_key(k)}: {shown(x)} must be a boolean, number or string"
            )
    if path == "solver.petsc":  # scene files are shared: an allow-list, no code, no files
        return check_scene_options(v, path)
    return dict(v)


_CHECKS: dict[str, Callable[..., Any]] = {
    "float": lambda path, v, m, length=None: _check_number(path, v, m),
    "int": lambda path, v, m, length=None: _check_number(path, v, m, integer=True),
    "profile": _check_profile,
    "bool": _check_bool,
    "str": _check_choice,
    "list": _check_list,
    "floats": _check_floats,
    "dict": _check_table,
}
"""The check of each key kind (``runs.scene.keys.KINDS``): the value as the dataclass holds it."""


def check_value(path: str, v, m: KeySpec, length: float | None = None):
    """The value of key ``path`` as its section holds it, or a SceneError.

    ``length``: geometry.length in m (a profile's samples must span it), None if unknown.
    """
    if m.auto and v == AUTO:
        return None
    return _CHECKS[m.kind](path, v, m, length)


def unknown_key(path: str, key: str, known) -> SceneError:
    """The error for an unknown key, with the nearest known one as a suggestion."""
    near = difflib.get_close_matches(key, list(known), n=1) if isinstance(key, str) else []
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return SceneError(f"{path}{shown_key(key)}: unknown key{hint} (known: {', '.join(known)})")


# --- a whole scene -----------------------------------------------------------------------------


def scene_from_dict(data: dict, name: str = "scene") -> Scene:
    """Validate a nested dict (as read from TOML) and build a :class:`Scene`."""
    if not isinstance(data, dict):
        raise SceneError(f"scene: expected a table of sections, got {type_name(data)}")
    for key in data:
        if key not in SECTIONS:
            raise unknown_key("", key, SECTIONS)
    length = (
        data.get("geometry", {}).get("length", Geometry.length)
        if isinstance(data.get("geometry", {}), dict)
        else None
    )
    length = length if isinstance(length, (int, float)) and not isinstance(length, bool) else None
    built = {}
    for sec_name, cls in SECTIONS.items():
        raw = data.get(sec_name, {})
        if not isinstance(raw, dict):
            raise SceneError(f"{sec_name}: expected a table [{sec_name}], got {type_name(raw)}")
        names = {f.name: f for f in fields(cls)}
        for key in raw:
            if key not in names:
                raise unknown_key(f"{sec_name}.", key, names)
        kw = {
            k: check_value(f"{sec_name}.{k}", raw[k], names[k].metadata["key"], length) for k in raw
        }
        built[sec_name] = cls(**kw)
    scene = resolve_integrator(Scene(**built, name=name))
    _check_consistency(scene)
    return scene


def check_scene(scene: Scene) -> Scene:
    """Validate a :class:`Scene` built or edited in Python as :func:`scene_from_dict` does.

    ``dataclasses.replace`` and the sections' constructors check nothing, so a scene edited
    in a script (a negative modulus, 0 elements, a NaN curvature callable) is checked here,
    key by key and then as a whole, before any solve. Returns the scene (its keys as the
    checks normalise them: integers, lists without repeats).

    Raises:
        SceneError: the first key out of range, naming it, its value and the allowed range.
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"scene: expected a Scene, got {type_name(scene)}")
    length = scene.geometry.length
    length = length if isinstance(length, (int, float)) and not isinstance(length, bool) else None
    built = {}
    for sec_name, cls in SECTIONS.items():
        sec = getattr(scene, sec_name)
        if not isinstance(sec, cls):
            raise SceneError(f"{sec_name}: expected a {cls.__name__}, got {type_name(sec)}")
        kw = {}
        for f in fields(cls):
            v, m = getattr(sec, f.name), f.metadata["key"]
            kw[f.name] = (
                None
                if v is None and m.auto
                else check_value(f"{sec_name}.{f.name}", AUTO if v is None else v, m, length)
            )
        built[sec_name] = cls(**kw)
    checked = replace(scene, **built)
    _check_consistency(checked)
    return checked


def _check_consistency(scene: Scene) -> None:
    """Checks that involve several keys."""
    _check_sections(scene)
    check_groups(scene)  # (before anything divides by EI or t*)
    _check_loading(scene)
    d = scene.discretization
    if d.adaptive and d.integrator in FIXED_STEP_INTEGRATORS:
        adaptive = (n for n in SCENE_INTEGRATORS if n not in FIXED_STEP_INTEGRATORS)
        raise SceneError(
            f"discretization.integrator: {d.integrator!r} has fixed steps only; "
            "allowed with discretization.adaptive = true: " + ", ".join(map(repr, adaptive))
        )
    _check_output(scene)
    check_solver_limits(scene, scene.solver.kind)


MIN_THICKNESS_RATIO = 1e-6
"""The thinnest section a rod may have, as a fraction of the clamped one's thickness: its
bending stiffness (h^3) is then 1e-18 of the clamp's, where the FE run and both buckling
computations still agree (docs: scenes); a taper to 1e-120 underflowed the stiffness to 0."""

MAX_CURVATURE_THICKNESS = 1.0
"""The largest ``|kappa0| h``: a radius of natural curvature below the thickness is outside any
rod theory (the inner fibre's length vanishes at ``|kappa0| h = 2``)."""


def _check_sections(scene: Scene) -> None:
    """A slender rod bending about its thin axis: h < b < L, h > 0, |kappa0| h <= 1."""
    g = scene.geometry
    s = _profile_samples(g, 201)
    with np.errstate(all="ignore"):
        h_all = np.asarray(scene.thickness_at(s), float)
        k_all = np.asarray(scene._profile(g.natural_curvature, 1.0)(s / g.length), float)
    for key, v in (("thickness", h_all), ("natural_curvature", k_all)):
        if v.shape != s.shape or not np.all(np.isfinite(v)):
            raise SceneError(
                f"geometry.{key}: not a finite number everywhere on [0, {g.length:g}] m"
            )
    h_max = float(np.max(h_all))
    if h_max >= g.width:
        raise SceneError(
            f"geometry.thickness: {h_max!r} m is not below geometry.width = "
            f"{g.width} m; a planar rod needs h < b (bending about the thin axis)"
        )
    if g.width >= g.length:
        raise SceneError(
            f"geometry.width: {g.width!r} m is not below geometry.length = "
            f"{g.length} m; a rod model needs b < L"
        )
    if np.any(h_all <= 0):
        raise SceneError("geometry.thickness: must be positive along the whole rod")
    h_ref, i = float(h_all[-1]), int(np.argmin(h_all))
    if h_all[i] < MIN_THICKNESS_RATIO * h_ref:
        raise SceneError(
            f"geometry.thickness: {h_all[i]:.3g} m at s = {s[i]:.4g} m is "
            f"{h_all[i] / h_ref:.3g} of the clamped end's {h_ref:.4g} m; allowed at least "
            f"{MIN_THICKNESS_RATIO:g} of it (the bending stiffness goes as h^3)"
        )
    kh = np.abs(k_all) * h_all
    j = int(np.argmax(kh))
    if kh[j] > MAX_CURVATURE_THICKNESS:
        raise SceneError(
            f"geometry.natural_curvature: {k_all[j]:.4g} 1/m at s = {s[j]:.4g} m is a "
            f"radius of {1 / abs(k_all[j]):.3g} m on a {h_all[j]:.3g} m thick rod; allowed "
            f"|kappa0| h <= {MAX_CURVATURE_THICKNESS:g} (a radius of curvature at least "
            "the thickness: a rod)"
        )


def _profile_samples(g: Geometry, n: int) -> np.ndarray:
    """Arclengths [m] where profiles are checked: ``n`` even ones and every tabulated node."""
    s = set(np.linspace(0.0, g.length, n).tolist())
    for v in (g.thickness, g.natural_curvature):
        if isinstance(v, dict) and "s" in v:
            s.update(float(x) for x in v["s"])
    return np.array(sorted(x for x in s if 0.0 <= x <= g.length))


def _check_loading(scene: Scene) -> None:
    """A protocol whose ramps fit their jerk intervals; samples only with kind 'samples'."""
    ld = scene.loading
    if ld.kind == "protocol":
        if ld.omega_e <= ld.omega_0:
            raise SceneError(
                f"loading.omega_e: {ld.omega_e!r} rad/s must exceed "
                f"loading.omega_0 = {ld.omega_0} rad/s"
            )
        for what, dw, a in (
            ("alpha", ld.omega_e - ld.omega_0, ld.alpha),
            ("preload_alpha", ld.omega_0, ld.preload_alpha),
        ):
            if dw > 0 and dw / a < ld.jerk_time:
                raise SceneError(
                    f"loading.{what}: {a!r} rad/s^2 makes the ramp ({dw / a:.4g} s "
                    f"at full acceleration) shorter than loading.jerk_time = "
                    f"{ld.jerk_time} s; allowed {what} <= {dw / ld.jerk_time:.4g}"
                )
    if ld.kind == "samples":
        try:
            HermiteTable(ld.samples_t, ld.samples_omega, ld.samples_domega)
        except ProgramError as exc:
            raise SceneError(f"loading.{exc}") from None
    elif ld.samples_t or ld.samples_omega or ld.samples_domega:
        raise SceneError(
            f"loading.samples_t: samples are used only with loading.kind = "
            f"'samples', not {ld.kind!r}"
        )


def _check_output(scene: Scene) -> None:
    """Frames are output rows: the frame interval is a whole multiple of the row interval."""
    out = scene.output
    if out.frame_interval < out.interval:
        raise SceneError(
            f"output.frame_interval: {out.frame_interval!r} s must be at least "
            f"output.interval = {out.interval} s"
        )
    # a frame interval between two multiples of the row interval would be rounded; refused
    # instead (round-off allowed). Beyond 1e12 rows per frame (more than a run may have:
    # runs.scene.limits) a run has its first and last frames only, and no rounding matters.
    ratio = out.frame_interval / out.interval
    if ratio <= 1e12 and abs(ratio - round(ratio)) > 1e-9 * ratio:
        lo, hi = math.floor(ratio) * out.interval, math.ceil(ratio) * out.interval
        raise SceneError(
            f"output.frame_interval: {out.frame_interval!r} s is not a whole "
            f"multiple of output.interval = {out.interval} s (frames are written "
            f"at output rows); allowed e.g. {lo:.6g} or {hi:.6g}"
        )
