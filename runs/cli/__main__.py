"""``python -m runs.cli ARGS``: the same as ``gyrorod ARGS``."""

import sys

from runs.cli import main

if __name__ == "__main__":
    sys.exit(main())
