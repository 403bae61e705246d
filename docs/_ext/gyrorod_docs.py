"""Sphinx extension of gyrorod's documentation: demo pages, the public-API table, docstrings.

* The demos (``docs/demos/demo_*.py``, jupytext percent scripts) become Markdown pages in
  ``docs/demos/generated/`` when the build starts; nothing is executed.
* ``docs/api/generated/public.md`` lists the names ``runs`` exports and where each is defined,
  read from ``runs._PUBLIC``, so it follows the modules when they move; ``exit_codes.md`` is
  ``gyrorod``'s exit-code table, read from ``runs.cli.EXIT_CODES``.
* The library's docstrings are plain text with a little reST (````code````, ``:class:``), written
  to be read in a terminal: ``|dYm|`` is an absolute value, ``-rod_snes_monitor`` an option,
  and a usage block may be indented like a terminal's. :func:`plain_text` escapes the first two
  for reST; a module docstring whose indentation reST cannot parse is shown, after its summary
  paragraph, as the preformatted text it is.
"""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
DEMOS = DOCS / "demos"

# --- demos ---------------------------------------------------------------------------------------


def demo_page(script: Path) -> str:
    """The Markdown page of one demo: its cells, with where to get it and how to run it."""
    import jupytext

    notebook = jupytext.read(script, fmt="py:percent")
    notebook.metadata = {}
    text = jupytext.writes(notebook, fmt="md")
    text = re.sub(r"\A---\n.*?\n---\n+", "", text, flags=re.S)  # jupytext's front matter
    title, _, body = text.partition("\n")
    return (
        f"{title}\n\n"
        ":::{tip}\n"
        f"{{download}}`Download {script.name} <../{script.name}>` (in a checkout: "
        f"`docs/demos/{script.name}`) and run it with\n\n"
        f"```sh\npython docs/demos/{script.name}            # as shown here\n"
        f"python docs/demos/{script.name} --quick    # coarser and shorter: what CI runs\n```\n"
        ":::\n"
        f"{body}"
    )


def write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` unless ``path`` holds it already (keeps Sphinx's rebuild set small)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def convert_demos(app) -> None:
    """Write ``demos/generated/<demo>.md`` for every demo."""
    for script in sorted(DEMOS.glob("demo_*.py")):
        write_if_changed(DEMOS / "generated" / f"{script.stem}.md", demo_page(script))


# --- the public API ------------------------------------------------------------------------------


def public_api_table(app) -> None:
    """Write the table of ``runs``' public names, each linked to where it is defined."""
    import importlib

    import runs

    rows = ["| name | defined in | what |", "|---|---|---|"]
    for name, module in sorted(runs._PUBLIC.items(), key=lambda kv: kv[0].lower()):
        obj = getattr(importlib.import_module(module), name)
        doc = (getattr(obj, "__doc__", None) or "").strip().splitlines()
        what = doc[0] if doc and not isinstance(obj, Path) else ""
        rows.append(f"| `runs.{name}` | {{py:obj}}`{module}.{name}` | {what.replace('|', '/')} |")
    rows.append("| `runs.__version__` | package metadata | the installed version, e.g. `0.1.0` |")
    write_if_changed(DOCS / "api" / "generated" / "public.md", "\n".join(rows) + "\n")


def exit_code_table(app) -> None:
    """Write the table of ``gyrorod``'s exit codes from ``runs.cli.EXIT_CODES``."""
    from runs.cli import EXIT_CODES

    rows = ["| code | meaning |", "|---|---|"]
    rows += [
        f"| {code} | {meaning.replace('|', chr(92) + '|')} |"
        for code, meaning in EXIT_CODES.items()
    ]
    write_if_changed(DOCS / "api" / "generated" / "exit_codes.md", "\n".join(rows) + "\n")


# --- docstrings ----------------------------------------------------------------------------------

_INLINE_LITERAL = re.compile(r"(``.+?``)")
_BAR = re.compile(r"(?<!\\)\|")
_TRAILING_UNDERSCORE = re.compile(r"(?<=[A-Za-z0-9])_(?=[\s.,;:)\]'\"]|$)")


def _escape(line: str) -> str:
    """Escape bars and trailing underscores outside inline literals."""
    if line.lstrip().startswith(("| ", "+-")):  # a reST line block or grid table
        return line
    parts = _INLINE_LITERAL.split(line)
    for i in range(0, len(parts), 2):
        parts[i] = _TRAILING_UNDERSCORE.sub(r"\\_", _BAR.sub(r"\\|", parts[i]))
    return "".join(parts)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _groups(lines: list[str]):
    """Runs of non-blank lines, outside literal blocks, as (start, stop) index pairs."""
    i, n, literal_below = 0, len(lines), None
    while i < n:
        if not lines[i].strip():
            i += 1
            continue
        j = i
        while j < n and lines[j].strip():
            j += 1
        if literal_below is not None and _indent(lines[i]) > literal_below:
            i = j  # inside a literal block
            continue
        literal_below = _indent(lines[j - 1]) if lines[j - 1].rstrip().endswith("::") else None
        yield i, j
        i = j


def _parses(lines: list[str]) -> bool:
    """Whether every paragraph has an indentation reST reads without complaint.

    A paragraph is fine if its lines share one indentation, or if it is a definition-list item
    (one term line, then lines all indented alike, deeper), a field or a list item.
    """
    for i, j in _groups(lines):
        levels = [_indent(ln) for ln in lines[i:j]]
        if len(set(levels)) == 1:
            continue
        head = lines[i].lstrip()
        if head.startswith((":", "..", "* ", "- ")) or re.match(r"\d+\. ", head):
            continue
        if len(set(levels[1:])) == 1 and levels[1] > levels[0]:
            continue
        return False
    return True


def plain_text(app, what, name, obj, options, lines) -> None:
    """Make a plain-text docstring valid reST (see the module docstring)."""
    if what == "module" and not _parses(lines):
        first = next((k for k, ln in enumerate(lines) if not ln.strip()), len(lines))
        rest = lines[first:]
        while rest and not rest[0].strip():
            rest.pop(0)
        lines[:] = [_escape(ln) for ln in lines[:first]] + ["", "::", ""]
        lines.extend(("    " + ln) if ln.strip() else "" for ln in rest)
        return
    in_literal, base = False, 0
    for k, line in enumerate(lines):
        if in_literal and line.strip() and _indent(line) <= base:
            in_literal = False
        if not in_literal:
            lines[k] = _escape(line)
            if line.rstrip().endswith("::"):
                in_literal, base = True, _indent(line)


def cli_parser():
    """``gyrorod``'s argument parser with its help texts made valid reST (``|Ym|``, ``rod_``).

    The command reference (``docs/cli.md``, sphinx-argparse) reads the parser from here.
    """
    import argparse

    from runs.cli import _parser

    def text(value: str | None, raw: bool) -> str | None:
        # a description laid out for a terminal (RawDescriptionHelpFormatter) is shown as
        # the preformatted text it is; any other is one paragraph, escaped
        if not value:
            return value
        if raw:
            body = [f"    {ln}" if ln.strip() else "" for ln in value.splitlines()]
            return "\n".join(["::", "", *body])
        return "\n".join(_escape(ln) for ln in value.splitlines())

    def fix(parser: argparse.ArgumentParser) -> None:
        raw = issubclass(parser.formatter_class, argparse.RawDescriptionHelpFormatter)
        parser.description = text(parser.description, raw)
        parser.epilog = text(parser.epilog, raw)
        for action in parser._actions:
            if action.help and action.help is not argparse.SUPPRESS:
                action.help = _escape(action.help)
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    fix(sub)

    parser = _parser()
    fix(parser)
    return parser


def setup(app):
    """Register the build hooks."""
    app.connect("builder-inited", convert_demos)
    app.connect("builder-inited", public_api_table)
    app.connect("builder-inited", exit_code_table)
    app.connect("autodoc-process-docstring", plain_text, priority=600)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
