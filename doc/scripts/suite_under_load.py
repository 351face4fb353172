"""The whole test suite N times in a row while another process keeps both cores busy (issue 21:
no test may fail by chance).  Not part of `make test`.

    .venv/bin/python doc/scripts/suite_under_load.py [N]

The load is `clutch-damper bench` (kernel runs and Radau, single-threaded) in two processes,
restarted as they finish; each suite run's outcome and wall time are printed, then the total.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def start_load() -> list[subprocess.Popen]:
    loop = f"while true; do {BIN / 'clutch-damper'} bench --no-work-precision --repeats 1 >/dev/null 2>&1; done"
    return [subprocess.Popen(["bash", "-c", loop], start_new_session=True) for _ in range(2)]


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    load = start_load()
    failures = 0
    started = time.monotonic()
    try:
        for k in range(runs):
            t0 = time.monotonic()
            done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test"], cwd=ROOT,
                                  capture_output=True, text=True)
            summary = (done.stdout.strip().splitlines() or ["(no output)"])[-1]
            failures += done.returncode != 0
            print(f"run {k + 1}/{runs}: exit {done.returncode}, {summary}, {time.monotonic() - t0:.0f} s", flush=True)
            if done.returncode != 0:
                print("\n".join(line for line in done.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))),
                      flush=True)
                report = ROOT / "out" / "suite_under_load" / f"run_{k + 1}.txt"  # the failures' tracebacks
                report.parent.mkdir(parents=True, exist_ok=True)
                report.write_text(done.stdout + done.stderr, encoding="utf-8")
                print(f"the whole output: {report}", flush=True)
    finally:
        for proc in load:
            os.killpg(proc.pid, signal.SIGTERM)
    print(f"{runs} runs under load, {failures} failed, {time.monotonic() - started:.0f} s in all")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
