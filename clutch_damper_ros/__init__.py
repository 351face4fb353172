"""clutch_damper_ros: a discrete arc-spring clutch damper in a 6-DOF powertrain, for ROS 2."""

import hashlib as _hashlib
import os as _os
import pathlib as _pathlib

__version__ = "0.1.0"


def cache_dir() -> _pathlib.Path:
    """The package's per-user cache: $XDG_CACHE_HOME/clutch_damper_ros or ~/.cache/clutch_damper_ros
    (numba's compiled kernel, the FMU's compiled binary, profiles carried by bags)."""
    base = _os.environ.get("XDG_CACHE_HOME") or _os.path.expanduser("~/.cache")
    return _pathlib.Path(base) / "clutch_damper_ros"


def _numba_cache_dir(package: "_pathlib.Path | None" = None) -> str:
    """A cache folder per version of the model's sources.

    numba caches compiled code next to the source, which is read-only in an installed package,
    and it keys its cache on the compiled function's own file only: constants it imports from
    another module (layout.py, kernel/workspace.py) would go stale.  Hashing every model
    source, kernel/ included, avoids both.
    """
    package = package or _pathlib.Path(__file__).parent
    digest = _hashlib.sha1()
    for path in sorted((package / "model").rglob("*.py")):
        digest.update(path.read_bytes())
    return str(cache_dir() / "numba" / digest.hexdigest()[:16])


_os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
