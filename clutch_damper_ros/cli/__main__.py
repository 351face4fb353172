"""`python -m clutch_damper_ros.cli`: the clutch-damper command."""

import sys

from . import main

sys.exit(main())
