"""clutch_damper_ros: a discrete arc-spring clutch damper in a 6-DOF powertrain, for ROS 2."""

import os as _os

__version__ = "0.1.0"

# numba caches compiled code next to the source, which is read-only in an installed package.
_os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    _os.path.join(_os.environ.get("XDG_CACHE_HOME", _os.path.expanduser("~/.cache")), "clutch_damper_ros", "numba"),
)
