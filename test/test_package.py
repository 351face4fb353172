"""The package's own set-up: where numba keeps the compiled kernel."""

import shutil
from pathlib import Path

import clutch_damper_ros
from clutch_damper_ros import _numba_cache_dir


def test_the_compiled_kernel_is_cached_per_version_of_every_model_source_kernel_included(tmp_path):
    # a constant changed in kernel/workspace.py must not load code compiled against the old one
    package = tmp_path / "clutch_damper_ros"
    shutil.copytree(Path(clutch_damper_ros.__file__).parent / "model", package / "model")
    before = _numba_cache_dir(package)
    assert before == _numba_cache_dir(package)
    workspace = package / "model" / "kernel" / "workspace.py"
    workspace.write_text(workspace.read_text() + "\n# changed\n")
    assert _numba_cache_dir(package) != before
    layout = package / "model" / "layout.py"
    changed_kernel = _numba_cache_dir(package)
    layout.write_text(layout.read_text() + "\n# changed\n")
    assert _numba_cache_dir(package) != changed_kernel
