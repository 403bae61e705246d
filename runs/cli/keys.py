"""``gyrorod keys`` and ``gyrorod scenes``: the scene key table and the shipped scenes.

``gyrorod scenes --copy NAME PATH`` copies a shipped scene to edit it (never over an existing
file, unless ``--force``).
"""

from __future__ import annotations

from pathlib import Path

from runs.errors import SceneError
from runs.scene.files import SCENES_DIR, closest_scenes, shipped_scenes
from runs.scene.sections import key_table


def add_parsers(sub) -> None:
    """Add ``keys`` and ``scenes`` to ``gyrorod``'s subparsers."""
    sub.add_parser(
        "keys",
        help="list every scene key with unit, default and range",
        description="Print every scene key with its unit, default, allowed range and meaning "
        "(a Markdown table, as the user guide shows it).",
    )
    p = sub.add_parser(
        "scenes",
        help="list the shipped scenes, or copy one to edit it",
        description="List the shipped scenes (their names work wherever a SCENE is asked "
        "for), or copy one to a file of your own: gyrorod scenes --copy arch my_arch.toml",
    )
    p.add_argument(
        "--copy",
        nargs=2,
        metavar=("NAME", "PATH"),
        help="copy the shipped scene NAME to the file PATH (or into the directory PATH as "
        "NAME.toml), to edit it and run it with gyrorod run PATH",
    )
    p.add_argument("--force", action="store_true", help="with --copy: replace PATH if it exists")


def cmd_keys(args=None) -> int:
    """``gyrorod keys``: the scene key table (a Markdown table, as the docs show it)."""
    print("| key | unit | default | allowed | meaning |\n|---|---|---|---|---|")
    for row in key_table():
        print("| " + " | ".join(x.replace("|", "\\|") for x in row) + " |")
    return 0


def cmd_scenes(args=None) -> int:
    """``gyrorod scenes``: the shipped scenes with their first comment line, or ``--copy``."""
    if args is not None and getattr(args, "copy", None):
        return copy_scene(*args.copy, force=args.force)
    if args is not None and getattr(args, "force", False):
        raise SceneError("--force: only with --copy NAME PATH")
    for name in shipped_scenes():
        text = (SCENES_DIR / f"{name}.toml").read_text()
        first = next((ln[1:].strip() for ln in text.splitlines() if ln.startswith("#")), "")
        print(f"{name:28s} {first}")
    return 0


def copy_scene(name: str, path: str, force: bool = False) -> int:
    """Copy the shipped scene ``name`` to ``path`` (a file, or a directory to copy into).

    Raises:
        SceneError: an unknown name (with the closest ones), or ``path`` exists and not
            ``force`` (nothing is written).
    """
    name = name.removesuffix(".toml")
    src = SCENES_DIR / f"{name}.toml"
    if name not in shipped_scenes():
        raise SceneError(f"--copy {name!r}: no shipped scene of that name ({closest_scenes(name)})")
    dest = Path(path)
    if not str(path).strip():
        raise SceneError("--copy: an empty PATH; give the file to write")
    if dest.is_dir():
        dest = dest / src.name
    text = src.read_text()
    if dest.is_symlink():
        raise SceneError(f"--copy: {str(dest)!r} is a symbolic link; refused (give a file)")
    try:
        # "x": never over an existing file (nor through a link planted at its name)
        with open(dest, "w" if force else "x") as f:
            f.write(text)
    except FileExistsError:
        raise SceneError(
            f"--copy: {str(dest)!r} exists; choose another PATH, or replace it with --force"
        ) from None
    except OSError as exc:
        raise SceneError(f"--copy: cannot write {str(dest)!r} ({exc.strerror or exc})") from None
    print(f"copied {name} to {dest}; edit it, then: gyrorod run {dest}")
    return 0
