"""``open_in_paraview.py``, written next to ``rod.pvd``: the run in ParaView in one step.

The script is :mod:`postprocess.open_in_paraview`, copied with the run's settings (support kind,
field labels, the directory it was written in) filled in. ``pvpython open_in_paraview.py``
opens an interactive view of the rod as a strip of its width and thickness with its clamps;
``--screenshot PNG`` and ``--movie FILE`` write pictures headless (on a private Xvfb display where
there is none); ``paraview --script=open_in_paraview.py`` opens it in the GUI. The script finds
``rod.pvd`` next to itself, so it keeps working after the run directory is promoted or moved.
:func:`pvpython` says how to run ParaView's Python here, or why it cannot be run.
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import subprocess
import tomllib
from collections.abc import Iterator
from pathlib import Path

from postprocess.io import atomic_write_text
from postprocess.rundata import FIELDS

SCRIPT_NAME = "open_in_paraview.py"
POINT_ARRAYS = ("displacement", "arclength", "theta", "thickness", "width")
"""Point-data arrays the script uses besides the colour field (warp, strip, clamps)."""
FIELD_ARRAYS = ("Omega", "dOmega")
"""Field-data arrays the script's stamp uses (besides ParaView's own t_value)."""
TEMPLATE = Path(__file__).with_name("open_in_paraview.py")
_MARKER = "RUN = {}  # the run's settings: gyrorod writes them here when it copies this file\n"


def script_text(directory: Path) -> str:
    """The pvpython script for the run in ``directory`` (its ``scene.toml`` gives the support)."""
    directory = Path(directory)
    support = "cantilever"
    try:
        scene = tomllib.loads((directory / "scene.toml").read_text())
        support = scene.get("support", {}).get("kind", support)
    except (OSError, tomllib.TOMLDecodeError):
        pass
    run = {
        "support": support,
        "written_in": str(directory.resolve()),
        "fields": {k: list(v) for k, v in FIELDS.items()},
    }
    text = TEMPLATE.read_text()
    if _MARKER not in text:  # pragma: no cover (the template and this module go together)
        raise RuntimeError(f"{TEMPLATE}: the RUN line to fill in is missing")
    return text.replace(_MARKER, f"RUN = {run!r}\n", 1)


def write_paraview_script(directory: Path) -> Path:
    """Write ``DIR/open_in_paraview.py``; returns its path."""
    path = Path(directory) / SCRIPT_NAME
    atomic_write_text(path, script_text(directory))
    return path


def pvpython() -> tuple[list[str] | None, str]:
    """(the command that runs ParaView's Python here, or None; why not, if None).

    pvpython needs an X display even off screen (it crashes without one): without ``DISPLAY``
    it needs ``Xvfb`` for :func:`virtual_display`.
    """
    exe = shutil.which("pvpython")
    if exe is None:
        return None, "pvpython not found (Debian/Ubuntu: apt-get install paraview xvfb)"
    if not os.environ.get("DISPLAY") and shutil.which("Xvfb") is None:
        return None, "no DISPLAY and no Xvfb to give pvpython one (apt-get install xvfb)"
    return [exe], ""


@contextlib.contextmanager
def virtual_display(screen: str = "1920x1080x24", timeout: float = 30.0) -> Iterator[str]:
    """The X display to render on for the block: ``DISPLAY``, or a private Xvfb server's.

    The server picks a free display number itself (``-displayfd``) and is stopped at the end,
    so that concurrent renders never share or race for one (``xvfb-run -a`` can).
    """
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    exe = shutil.which("Xvfb")
    if exe is None:
        raise RuntimeError("no DISPLAY and no Xvfb to render on (apt-get install xvfb)")
    read, write = os.pipe()
    # -noreset: a server resets when its last client leaves, refusing connections meanwhile,
    # and one server may serve many ParaView processes in turn
    cmd = [exe, "-displayfd", str(write), "-screen", "0", screen, "-nolisten", "tcp", "-noreset"]
    server = subprocess.Popen(
        cmd, pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    os.close(write)
    try:
        with os.fdopen(read) as pipe:  # (the server writes its number once it accepts clients)
            ready, _, _ = select.select([pipe], [], [], timeout)
            number = pipe.readline().strip() if ready else ""
        if not number.isdigit():
            raise RuntimeError(f"Xvfb did not start within {timeout:g} s")
        yield f":{number}"
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def run_script(directory, *args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """Run ``DIR/open_in_paraview.py ARGS`` with pvpython (on a virtual display where needed)."""
    cmd, why = pvpython()
    if cmd is None:
        raise RuntimeError(why)
    script = Path(directory) / SCRIPT_NAME
    with virtual_display() as display:
        return subprocess.run(
            [*cmd, str(script), *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env={**os.environ, "DISPLAY": display},
        )


if __name__ == "__main__":  # python -m postprocess.paraview RUN_DIR: (re)write the script
    import sys

    if len(sys.argv) != 2 or not (Path(sys.argv[1]) / "rod.pvd").is_file():
        sys.exit("usage: python -m postprocess.paraview RUN_DIR   (a run directory with rod.pvd)")
    print(write_paraview_script(Path(sys.argv[1])))
