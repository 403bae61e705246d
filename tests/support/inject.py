"""Faults injected where the process meets the operating system: no library code is patched.

A Python audit hook (``sys.addaudithook``, PEP 578) sees every file the process opens and every
``os.rename`` / ``os.replace`` (both raise the event ``os.rename``); while a rule is active
(:func:`on`), the hook acts at the events it matches. It raises, so that the operation fails as it
would on a full disk (:func:`disk_full`), or stops the process at a chosen point (:class:`Killed`:
an exception that nothing catches stands for SIGKILL, nothing after it runs), or it watches
(:func:`replaced`: the content of every file written atomically to a name).

A hook cannot be removed, so one is installed once and does nothing without a rule.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path


class Killed(BaseException):
    """Stands for SIGKILL: raised at an event, nothing after that point of the run runs."""


@dataclass
class Rule:
    """A fault: at ``event`` (an audit event name) whose path matches, ``action(args)``.

    From the ``after + 1``-th such event on.
    """

    event: str
    match: Callable[[str], bool]
    action: Callable[[tuple], None]
    after: int = 0
    seen: int = 0


_RULES: list[Rule] = []
_STATE = threading.local()
_INSTALLED = [False]


def _path(event: str, args: tuple) -> str:
    """The path an event acts on (the destination of a rename), "" if it has none."""
    p = args[1] if event == "os.rename" else args[0]  # (os.replace raises os.rename)
    if isinstance(p, int):
        return ""
    try:
        return os.fsdecode(os.fspath(p))
    except TypeError:
        return ""


def _hook(event: str, args: tuple) -> None:
    if not _RULES or getattr(_STATE, "busy", False):
        return
    _STATE.busy = True  # (an action that opens files must not trigger the rules again)
    try:
        for rule in list(_RULES):
            if rule.event == event and rule.match(_path(event, args)):
                rule.seen += 1
                if rule.seen > rule.after:
                    rule.action(args)
    finally:
        _STATE.busy = False


@contextlib.contextmanager
def on(
    event: str, match: Callable[[str], bool], action: Callable[[tuple], None], after: int = 0
) -> Iterator[Rule]:
    """While inside: ``action(args)`` at every ``event`` whose path matches (after ``after``)."""
    if not _INSTALLED[0]:
        sys.addaudithook(_hook)
        _INSTALLED[0] = True
    rule = Rule(event, match, action, after)
    _RULES.append(rule)
    try:
        yield rule
    finally:
        _RULES.remove(rule)


def name_is(*names: str) -> Callable[[str], bool]:
    """A path matcher: the file's name is one of ``names`` or a temporary file of one.

    Atomic writes go through ``.NAME.XXXX.tmp`` beside the file (``postprocess.io``).
    """

    def match(path: str) -> bool:
        base = Path(path).name
        return any(
            base == n or (base.startswith(f".{n}.") and base.endswith(".tmp")) for n in names
        )

    return match


def disk_full(match: Callable[[str], bool], after: int = 0):
    """Opening a matching file fails with ENOSPC (from the ``after + 1``-th on): a full disk."""

    def fail(args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), _path("open", args))

    return on("open", match, fail, after)


def killed_at(event: str, match: Callable[[str], bool]):
    """:class:`Killed` at the first matching ``event`` (``"open"``, ``"os.rename"``, ...)."""

    def kill(args):
        raise Killed(f"killed at {event} {_path(event, args)}")

    return on(event, match, kill)


@contextlib.contextmanager
def replaced(name: str) -> Iterator[list[bytes]]:
    """Every content written atomically to a file called ``name``, in order, while inside.

    An atomic write is an ``os.replace`` of a temporary file onto the name.
    """
    seen: list[bytes] = []

    def read(args):
        with open(args[0], "rb") as f:
            seen.append(f.read())

    with on("os.rename", lambda p: Path(p).name == name, read):  # (os.replace's event too)
        yield seen
