"""Fault and fuzz campaign: bad inputs, damaged files and kills, and what each leaves behind.

    python -m tests.support.faults            # the campaign, a table of counts
    python -m tests.support.faults --readme   # ... and write the table into README.md

Every case is tried for real and counted in one of three ways: handled (a valid result, or a
refusal that is a single ``SceneError`` line naming the field, its value and what is allowed,
or a killed run that is complete, resumable or clearly incomplete), a traceback (any other
exception: a bug), or data lost (a finished result changed by a later failure, a file outside
the run directory touched, a resumed run that differs from the uninterrupted one, a sweep point
computed twice, a process left behind). The families:

- ``scene fuzz``: random TOML trees of known and unknown sections, keys and values of every
  type (extreme numbers, NaN, deep nesting) through ``scene_from_dict`` (hypothesis,
  derandomized: the same cases every time; ``tests.support.fuzz``);
- ``scene files``: random bytes, text, BOMs, NULs and oversized files through
  ``read_scene_data`` and ``--set`` strings through ``apply_overrides``;
- ``damaged run files``: every way of damaging an interrupted run's checkpoint, summary, CSV,
  PVD, centreline and directories (``tests.support.damage.CRAFTED``) before ``--resume``;
- ``killed runs``: SIGKILL, SIGTERM or two SIGTERMs at a random moment of ``gyrorod run`` into
  a directory holding a finished run, then ``--resume`` to the end, compared with an
  uninterrupted run bit for bit (FE; ``tests.support.kills``);
- ``killed sweeps``: SIGKILL or SIGTERM of a 2-worker sweep at a random moment, then a rerun;
  and two sweeps at once on one store;
- ``two writers``, ``tiny disk``: a second run into a busy directory; a run into a 256 kB tmpfs
  (or, where mounting is not permitted, a full disk injected at the system interface;
  ``tests.support.disk``).

The tests (``tests/test_faults.py``) run the same functions with fewer cases; the README's
table is this module's output.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tests.support.damage import crafted_files
from tests.support.disk import tiny_disk
from tests.support.fuzz import fuzz_scene_files, fuzz_scenes
from tests.support.kills import killed_runs, killed_sweeps, two_sweeps, two_writers
from tests.support.processes import ROOT
from tests.support.tally import Tally

FAMILIES = (
    "scene fuzz",
    "scene files",
    "damaged run files",
    "killed runs",
    "killed sweeps",
    "two sweeps on one store",
    "two writers",
    "tiny disk",
)


def campaign(quick: bool = False) -> list[Tally]:
    """Run every family (fewer cases with ``quick``); returns their tallies."""
    n = 40 if quick else 1
    out = [Tally(f) for f in FAMILIES]
    fuzz_scenes(out[0], 2000 // n * (1 if not quick else 4))
    fuzz_scene_files(out[1], 1000 // n * (1 if not quick else 4))
    crafted_files(out[2])
    killed_runs(out[3], 3 if quick else 16)
    killed_sweeps(out[4], 1 if quick else 6)
    two_sweeps(out[5])
    two_writers(out[6])
    tiny_disk(out[7])
    return out


def table(tallies: list[Tally]) -> str:
    """The README's table of counts."""
    rows = [
        "| family | cases tried | handled (valid, refused in one line, resumable) | "
        "tracebacks | data lost |",
        "|---|---|---|---|---|",
    ]
    for t in tallies:
        rows.append(f"| {t.family} | {t.tried} | {t.handled} | {t.tracebacks} | {t.lost} |")
    tot = [sum(getattr(t, k) for t in tallies) for k in ("tried", "handled", "tracebacks", "lost")]
    rows.append(f"| **all** | **{tot[0]}** | **{tot[1]}** | **{tot[2]}** | **{tot[3]}** |")
    return "\n".join(rows)


def write_readme(text: str, readme: Path = ROOT / "README.md") -> None:
    """Put ``text`` between the README's ``faults:start`` / ``faults:end`` markers."""
    a, b = "<!-- faults:start -->\n", "<!-- faults:end -->"
    s = readme.read_text()
    readme.write_text(s.split(a)[0] + a + text + "\n" + b + s.split(b, 1)[1])


def main(argv=None) -> int:
    """Run the campaign and print (``--readme``: also write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases (the tests' size)")
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    tallies = campaign(args.quick)
    text = table(tallies)
    print(text)
    for t in tallies:
        for note in t.notes[:5]:
            print(f"  {t.family}: {note}", file=sys.stderr)
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.readme:
        write_readme(text)
    return 0 if not any(t.tracebacks or t.lost for t in tallies) else 1


if __name__ == "__main__":
    sys.exit(main())
