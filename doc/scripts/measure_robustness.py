"""The robustness figures of doc/closed-loop.md: the shipped `robustness` study (500 plants, about
2 minutes on 2 workers here), its robustness.md, the shift's torque step case by case against
the open loop's, and doc/images/robustness_distributions.png (the study's distributions.png).

    .venv/bin/python doc/scripts/measure_robustness.py [OUT]     # OUT: default out/robustness

A finished OUT is read again, not run again (the study resumes: nothing left to run).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

BIN = Path(sys.executable).parent
IMAGES = Path(__file__).resolve().parents[1] / "images"


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/robustness")
    subprocess.run([str(BIN / "clutch-damper"), "sweep", "robustness", "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    print((out / "robustness.md").read_text())
    shutil.copy(out / "distributions.png", IMAGES / "robustness_distributions.png")
    table = pq.read_table(str(out / "results.parquet")).to_pydict()
    opened = np.array(table["open_loop.tip_in_shift.shift_torque_step_nm"], dtype=float)
    for law in ("anti_jerk", "designed"):
        step = np.array(table[f"{law}.tip_in_shift.shift_torque_step_nm"], dtype=float)
        print(f"- {law}: a larger torque step at the shift than the open loop's in {int((step > opened).sum())} of "
              f"{step.size} cases; step / open loop's: median {np.median(step / opened):.3f}, max "
              f"{np.max(step / opened):.3f}; at most {np.max(step - opened):.2f} N·m more")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
