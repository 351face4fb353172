"""The FMU's exits in its host (doc/fmu.md, issue 21): single loads in fresh processes, with the
project's own binary and, as the baseline in the same run, with pythonfmu 0.7.0's.

    .venv/bin/python doc/scripts/measure_fmu_exits.py [RUNS] [BASELINE_RUNS]

Each run is `fmpy.simulate_fmu(fmu, stop_time=0.05)` in a new Python process; the exit codes are
counted (134: glibc's abort).  Then 100 load-simulate-free cycles in one process: results and
resident memory.
"""

from __future__ import annotations

import collections
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from clutch_damper_ros.fmu.build import build_fmu
from clutch_damper_ros.fmu.measure import run_importer
from clutch_damper_ros.model import load_parameters

SCRIPT = ("import sys; from fmpy import simulate_fmu; "
          "r = simulate_fmu(sys.argv[1], stop_time=0.05); print(float(r['damper_torque_pump_side_nm'][-1]))")


def exits(fmu: Path, runs: int) -> collections.Counter:
    return collections.Counter(subprocess.run([sys.executable, "-c", SCRIPT, str(fmu)], capture_output=True,
                                              timeout=300).returncode for _ in range(runs))


def with_pythonfmu_binary(fmu: Path, out: Path) -> Path:
    """The same FMU with pythonfmu's own Linux binary put back."""
    import pythonfmu

    stock = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    target = out / "ClutchDamper.fmu"
    with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            new.writestr(info, stock.read_bytes() if info.filename == "binaries/linux64/ClutchDamper.so"
                         else old.read(info.filename))
    return target


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    baseline_runs = int(sys.argv[2]) if len(sys.argv) > 2 else 15
    with tempfile.TemporaryDirectory() as tmp:
        own = build_fmu(load_parameters(), Path(tmp) / "own")
        (Path(tmp) / "stock").mkdir()
        stock = with_pythonfmu_binary(own, Path(tmp) / "stock")
        print(f"the project's binary: {runs} single loads, exit codes {dict(exits(own, runs))}")
        print(f"pythonfmu 0.7.0's binary, the same FMU: {baseline_runs} single loads, exit codes "
              f"{dict(exits(stock, baseline_runs))}")
        cycles = run_importer("fmpy-cycles", own, 1e-3, extra=("100",))
        memory = cycles["resident_mb"]
        print(f"100 load-simulate-free cycles in one process: every run equal to the first: {cycles['all_equal']}; "
              f"resident memory after 1, 10, 100 cycles: {memory[0]:.1f}, {memory[9]:.1f}, {memory[-1]:.1f} MB")
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
