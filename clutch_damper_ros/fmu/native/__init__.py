"""The FMU's own FMI 2.0 and 3.0 binary (fmi_python.c), compiled from source where the FMU is built.

``fmi_library()`` compiles it once per source, compiler and Python (cached in
``$XDG_CACHE_HOME/clutch_damper_ros`` or ``~/.cache/clutch_damper_ros``) and returns its path.
It does not link libpython: like pythonfmu's, it uses the Python of the process that loads it
(a host that is not Python must load libpython first, as pythonfmu documents).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sysconfig
from pathlib import Path

from ... import cache_dir

SOURCE = Path(__file__).with_name("fmi_python.c")


class NativeBuildError(RuntimeError):
    """The FMU's binary cannot be compiled here (no C compiler, or it failed)."""


def _compiler() -> str:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    raise NativeBuildError("building the FMU needs a C compiler (cc, gcc or clang; or $CC) for its FMI binary "
                           "(clutch_damper_ros/fmu/native/fmi_python.c)")


def fmi_library() -> Path:
    """The compiled binary for this platform (Linux x86-64): the FMI 2.0 FMU's binaries/linux64
    and the FMI 3.0 FMU's binaries/x86_64-linux, one library serving both."""
    compiler = _compiler()
    include = sysconfig.get_paths()["include"]
    version = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    digest = hashlib.sha256(SOURCE.read_bytes() + include.encode() + "".join(version).encode()).hexdigest()[:16]
    target = cache_dir() / f"clutch_damper_fmi-{digest}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(f".{os.getpid()}.tmp")
    command = [compiler, "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror",
               f"-I{include}", str(SOURCE), "-o", str(partial)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        raise NativeBuildError(f"compiling {SOURCE.name} failed:\n{done.stderr.strip()}")
    partial.replace(target)  # atomic: two builds at once never see half a library
    return target
