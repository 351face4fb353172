"""The FMU's exits in its host (doc/fmu.md, issue 21): single loads in fresh processes, with the
project's own binary and, as the baseline in the same run, with pythonfmu 0.7.0's; the same for
the FMI 3.0 FMU against pythonfmu3 0.3.4's binary.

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


def with_stock_binary(fmu: Path, out: Path, fmi_version: int = 2) -> Path:
    """The same FMU with pythonfmu's (FMI 3.0: pythonfmu3's) own Linux binary put back."""
    if fmi_version == 3:
        import pythonfmu3 as package
        platform, name = "x86_64-linux", "ClutchDamperFmi3"
    else:
        import pythonfmu as package
        platform, name = "linux64", "ClutchDamper"
    stock = Path(package.__file__).parent / "resources" / "binaries" / platform / "libpythonfmu-export.so"
    target = out / fmu.name
    with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            new.writestr(info, stock.read_bytes() if info.filename == f"binaries/{platform}/{name}.so"
                         else old.read(info.filename))
    return target


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    baseline_runs = int(sys.argv[2]) if len(sys.argv) > 2 else 15
    with tempfile.TemporaryDirectory() as tmp:
        own = build_fmu(load_parameters(), Path(tmp) / "own")
        own3 = build_fmu(load_parameters(), Path(tmp) / "own3", fmi_version=3)
        (Path(tmp) / "stock").mkdir()
        stock = with_stock_binary(own, Path(tmp) / "stock")
        stock3 = with_stock_binary(own3, Path(tmp) / "stock", fmi_version=3)
        print(f"FMI 2.0, the project's binary: {runs} single loads, exit codes {dict(exits(own, runs))}")
        print(f"FMI 2.0, pythonfmu 0.7.0's binary, the same FMU: {baseline_runs} single loads, exit codes "
              f"{dict(exits(stock, baseline_runs))}")
        print(f"FMI 3.0, the project's binary: {runs} single loads, exit codes {dict(exits(own3, runs))}")
        print(f"FMI 3.0, pythonfmu3 0.3.4's binary, the same FMU: {baseline_runs} single loads, exit codes "
              f"{dict(exits(stock3, baseline_runs))}")
        for label, fmu in (("FMI 2.0", own), ("FMI 3.0", own3)):
            cycles = run_importer("fmpy-cycles", fmu, 1e-3, extra=("100",))
            memory = cycles["resident_mb"]
            print(f"{label}, 100 load-simulate-free cycles in one process: every run equal to the first: "
                  f"{cycles['all_equal']}; resident memory after 1, 10, 100 cycles: {memory[0]:.1f}, {memory[9]:.1f}, "
                  f"{memory[-1]:.1f} MB")
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
