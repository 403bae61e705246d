"""Imported by a sweep's forkserver (preloaded): it and its children die with the sweep.

A forkserver exits when its liveness pipe closes, but a sweep killed while it starts its pool
leaves that pipe open in the file descriptors it was sending (and children that wait forever
for data the sweep never sent, holding the caller's stdout): a SIGKILL while a 2-worker sweep
starts its pool leaves the forkserver, a worker and the resource tracker running. So in the
forkserver (and only there: its parent is the sweep named by ``GYROROD_SWEEP_PID``) a timer
checks every 0.5 s that the sweep exists; when it is gone, the forkserver kills its children
and exits, and the resource tracker, whose pipe they all held, follows. A timer signal rather
than a thread: the forkserver forks, and a thread would make every fork warn (and risk a lock).
Workers started from it have no timer (timers are not inherited) and their own watchdog
(``runs.sweep.local.die_with_parent``).
"""

from __future__ import annotations

import os
import signal

ENV = "GYROROD_SWEEP_PID"


def _children() -> list[int]:
    me, out = os.getpid(), []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                with open(f"/proc/{p}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == me:
                        out.append(int(p))
            except (OSError, ValueError, IndexError):
                pass
    return out


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs: a zombie (killed, not yet reaped by its parent) does not."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False
    except (OSError, IndexError):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        return True


def _check(signum, frame) -> None:
    # the sweep is gone when this process was reparented (at its death, before it is reaped)
    # or it is a zombie
    sweep = int(os.environ[ENV])
    if os.getppid() == sweep and alive(sweep):
        return
    for child in _children():
        try:
            os.kill(child, signal.SIGKILL)
        except OSError:
            pass
    os._exit(1)


def install() -> bool:
    """Start the timer if this process is the forkserver of the sweep in ``$GYROROD_SWEEP_PID``."""
    try:
        sweep = int(os.environ.get(ENV, ""))
    except ValueError:
        return False
    if os.getppid() != sweep or not os.path.isdir("/proc"):
        return False
    signal.signal(signal.SIGALRM, _check)
    signal.setitimer(signal.ITIMER_REAL, 0.5, 0.5)
    return True


install()
