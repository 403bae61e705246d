"""Run a paper-figure script with its figures' layout recorded (tests/test_figures.py).

    python tests/figure_layout.py NAME OUT [ARGS...]     # runs.figures.NAME --out OUT ARGS

Every figure the script saves through ``runs.figures._common.save`` is checked with
``postprocess.plots.layout_problems`` just before it is written; ``OUT/NAME.layout.json``
maps each saved file stem to its problems ([] when none).
"""

import json
import sys
from pathlib import Path

from postprocess import plots
from runs.figures import _common as common


def main() -> int:
    name, out, args = sys.argv[1], Path(sys.argv[2]), sys.argv[3:]
    found: dict[str, list[str]] = {}
    save = common.save

    def recording_save(fig, where, stem):
        found[stem] = plots.layout_problems(fig)
        return save(fig, where, stem)

    common.save = recording_save
    module = __import__(f"runs.figures.{name}", fromlist=["main"])
    rc = module.main(["--out", str(out), *args])
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.layout.json").write_text(json.dumps(found, indent=1))
    return rc


if __name__ == "__main__":
    sys.exit(main())
