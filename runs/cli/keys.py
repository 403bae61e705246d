"""``gyrorod keys`` and ``gyrorod scenes``: the scene key table and the shipped scenes."""

from __future__ import annotations

from runs.scene.files import SCENES_DIR
from runs.scene.sections import key_table


def add_parsers(sub) -> None:
    """Add ``keys`` and ``scenes`` to ``gyrorod``'s subparsers."""
    sub.add_parser("keys", help="list every scene key with unit, default and range")
    sub.add_parser("scenes", help="list the shipped scenes")


def cmd_keys() -> int:
    """``gyrorod keys``: the scene key table (a Markdown table, as the docs show it)."""
    print("| key | unit | default | allowed | meaning |\n|---|---|---|---|---|")
    for row in key_table():
        print("| " + " | ".join(x.replace("|", "\\|") for x in row) + " |")
    return 0


def cmd_scenes() -> int:
    """``gyrorod scenes``: the shipped scenes with their first comment line."""
    for p in sorted(SCENES_DIR.glob("*.toml")):
        first = next(
            (ln[1:].strip() for ln in p.read_text().splitlines() if ln.startswith("#")), ""
        )
        print(f"{p.stem:28s} {first}")
    return 0
