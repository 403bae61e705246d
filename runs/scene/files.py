"""Reading scene files and applying ``--set`` overrides to their tables.

A scene argument is a TOML path or the name of a shipped scene (:func:`resolve_scene_path`,
which answers a misspelled name with the closest shipped ones);
:func:`read_scene_data` reads the raw tables, :func:`apply_overrides` applies
``section.key=value`` overrides (values parsed as TOML) and :func:`load_scene` validates the
result (``runs.scene.validate``).
"""

from __future__ import annotations

import difflib
import os
import re
from pathlib import Path
from typing import Any

from postprocess.safe_io import NumberTooLongError, ParseError, loads_toml, read_regular_file
from runs.errors import SceneError, shown, shown_key
from runs.scene.model import Scene
from runs.scene.validate import scene_from_dict

SCENES_DIR = Path(__file__).resolve().parents[1] / "scenes"
"""The shipped scenes (installed with the package)."""


def shipped_scenes() -> list[str]:
    """The names of the shipped scenes (``gyrorod scenes`` lists them), sorted."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def closest_scenes(name: str) -> str:
    """Where to look for a shipped scene called about ``name``: the closest names (difflib)."""
    near = difflib.get_close_matches(name, shipped_scenes(), n=3, cutoff=0.5)
    close = f"closest: {', '.join(repr(n) for n in near)}; " if near else ""
    return f"{close}`gyrorod scenes` lists them all"


def resolve_scene_path(text: str | Path) -> Path:
    """A scene argument as a path: a file as given, else the shipped scene of that name.

    ``cantilever_straight`` (or ``cantilever_straight.toml``) is ``SCENES_DIR /
    cantilever_straight.toml`` unless a file of that name is in the working directory; a
    directory (or anything but a file) is never taken for a scene file.

    Raises:
        SceneError: neither a file nor a shipped name: the closest shipped names and where
            to find them all.
    """
    p = Path(text)
    if p.is_file():
        return p
    name = p.name.removesuffix(".toml")
    bare = p.parent == Path(".") and name and not name.startswith(".")
    if bare and (SCENES_DIR / f"{name}.toml").is_file():
        return SCENES_DIR / f"{name}.toml"
    if os.path.lexists(p):
        what = "a directory" if p.is_dir() else "not a regular file"
        raise SceneError(
            f"scene file {str(p)!r}: {what}, not a scene"
            + (f"; nor a shipped scene's name ({closest_scenes(name)})" if bare else "")
        )
    if bare:
        raise SceneError(
            f"scene {str(text)!r}: no such file, nor a shipped scene's name "
            f"({closest_scenes(name)})"
        )
    return p  # (reading it reports the missing file)


def parse_value(raw: str):
    """A value as ``--set`` reads it: TOML, else a bare word (arch, fe, ...).

    Raises:
        NumberTooLongError: a number beyond Python's int-string limit (not a bare word).
    """
    try:
        return loads_toml(f"v = {raw.strip()}", "--set")["v"]
    except NumberTooLongError:
        raise
    except ParseError:
        return raw.strip()


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` -> (["section", "key"], value), value parsed as TOML."""
    if "=" not in text:
        raise SceneError(f"--set {shown(text)}: expected section.key=value")
    path, raw = text.split("=", 1)
    parts = [p.strip() for p in path.strip().split(".")]
    if len(parts) < 2 or not all(parts):
        raise SceneError(
            f"--set {shown(text)}: expected section.key=value, e.g. geometry.length=0.05"
        )
    try:
        return parts, parse_value(raw)
    except NumberTooLongError:
        raise SceneError(
            f"{'.'.join(shown_key(p) for p in parts)}: a number of {len(raw.strip())} "
            "characters, more digits than any number needs; give it in floating point "
            "(e.g. 1e30)"
        ) from None


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """A copy of the raw scene tables with every ``section.key=value`` override applied."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for text in overrides:
        parts, value = parse_override(text)
        node = data
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {shown(text)}: {shown_key(p)} is not a section")
            node[p] = nxt = dict(nxt)
            node = nxt
        node[parts[-1]] = value
    return data


MAX_SCENE_BYTES = 8 * 2**20
"""A scene file is a short text; a sampled loading program of 1e5 samples is ~6 MB."""


def read_scene_data(path: str | Path) -> tuple[dict, str]:
    """The raw (unvalidated) tables of a TOML scene file and the scene's name (the file stem).

    The file must be a regular file (a FIFO or a device is refused without blocking) of UTF-8
    text (a byte-order mark, as some editors write, is skipped) of at most
    :data:`MAX_SCENE_BYTES`; anything else is one SceneError, never a decode traceback.
    """
    p = Path(path)
    where = f"scene file {shown(str(p))}"
    try:
        raw = read_regular_file(p, MAX_SCENE_BYTES)
    except OSError as exc:
        raise SceneError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if raw is None:
        raise SceneError(
            f"{where}: larger than {MAX_SCENE_BYTES // 2**20} MB; a scene is a "
            "short TOML text file (is this the right file?)"
        )
    raw = raw.removeprefix(b"\xef\xbb\xbf")
    if b"\x00" in raw:
        raise SceneError(
            f"{where}: binary data (a NUL byte at offset {raw.index(0)}); a scene "
            "is a TOML text file"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(
            f"{where}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8"
        ) from None
    try:
        return loads_toml(text, where), p.stem
    except NumberTooLongError as exc:
        raise SceneError(_long_number(text, where) or str(exc)) from None
    except ParseError as exc:
        raise SceneError(str(exc)) from None


def _long_number(text: str, where: str) -> str | None:
    """The message for the first number too long to read: its line, section and key."""
    m = re.search(r"\d[\d_]{4000,}", text)
    if m is None:
        return None
    before = text[: m.start()]
    line = before.count("\n") + 1
    sections = re.findall(r"^\s*\[+\s*([^\]\n]+?)\s*\]", before, re.M)
    key = re.search(r"([\w.\"'-]+)\s*=[^=\n]*$", before)
    name = ".".join(x for x in (sections[-1] if sections else "", key and key.group(1)) if x)
    return (
        f"{name or where}: a number of {m.end() - m.start()} digits ({where}, line {line}), "
        "more than any number needs; give it in floating point (e.g. 1e30)"
    )


def load_scene(path: str | Path | None = None, overrides: list[str] = ()) -> Scene:
    """Read a scene and apply ``--set`` overrides; None: the defaults.

    ``path`` is a TOML file or the name of a shipped scene (:func:`resolve_scene_path`), as
    on the command line: ``load_scene("cantilever_straight", ["loading.alpha=10"])``.

    Raises:
        SceneError: an unknown name (with the closest shipped names), an unreadable file or
            a value out of range (the key, the value, what is allowed).
    """
    data, name = read_scene_data(resolve_scene_path(path)) if path is not None else ({}, "scene")
    return scene_from_dict(apply_overrides(data, list(overrides)), name=name)
