"""``python -m runs.cli ARGS``: the same as ``gyrorod ARGS``."""

import sys

from runs.cli import main

sys.exit(main())
