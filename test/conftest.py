"""Shared, cached runs: the paper scenario and its tight-tolerance reference are costly."""

from __future__ import annotations

import functools

import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.model.reference import solve_reference


@pytest.fixture(scope="session")
def params():
    return load_parameters()


@functools.lru_cache(maxsize=None)
def paper_run(time_step_s: float | None = None, duration_s: float = 0.6, record_interval_s: float | None = None, **overrides):
    p = load_parameters()
    changes = dict(overrides)
    if time_step_s is not None:  # the fixed-step scheme at that step (its convergence in h)
        changes["integrator.time_step_s"] = time_step_s
        changes["integrator.error_control"] = False
    p = p.with_overrides({k.replace("__", "."): v for k, v in changes.items()}) if changes else p
    return run_scenario(p, paper_step(p, duration_s), record_interval_s=record_interval_s)


@functools.lru_cache(maxsize=None)
def paper_reference(duration_s: float = 0.3, rtol: float = 1e-8, **overrides):
    p = load_parameters()
    if overrides:
        p = p.with_overrides({k.replace("__", "."): v for k, v in overrides.items()})
    return solve_reference(p, paper_step(p, duration_s), rtol=rtol, atol_scale=rtol, output_interval_s=1e-3)


@pytest.fixture
def small_disk(tmp_path):
    """mount(size) -> a fresh tmpfs of that size with a 64 KiB filler file in it (delete the
    filler to make room again); unmounted afterwards.  Skips where mounting is not allowed."""
    import os
    import shutil

    mounts = []

    def mount(size: str):
        folder = tmp_path / f"disk{len(mounts)}"
        folder.mkdir()
        if os.system(f"mount -t tmpfs -o size={size} tmpfs {folder} 2>/dev/null") != 0:
            pytest.skip("cannot mount a small tmpfs here (needs root)")
        mounts.append(folder)
        (folder / "filler").write_bytes(bytes(64 * 1024))
        return folder

    yield mount
    for folder in mounts:
        shutil.rmtree(folder, ignore_errors=True)
        os.system(f"umount {folder}")
