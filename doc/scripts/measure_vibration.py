"""The isolation figures of doc/vibration.md, from the current default.

    .venv/bin/python doc/scripts/measure_vibration.py

Order 2, 60 N*m, 3rd gear, 50 N*m mean, J = 10 (as `clutch-damper isolation`): the steady
points' time-domain transmissibility of both models at the speeds the page quotes, beside the
linear response (the discrete model's: its sticking limit), and the gap between the two.  The
Campbell and modal figures come from the linearisation (fixed steps) and do not depend on the
error control.
"""

from __future__ import annotations

import time

from clutch_damper_ros.analyses.isolation import isolation_sweep
from clutch_damper_ros.model import load_parameters

SPEEDS_RPM = (1000.0, 1500.0, 2000.0, 3000.0, 3100.0, 3500.0, 4000.0, 5000.0, 6000.0)


def main() -> int:
    params = load_parameters().with_overrides({"engine.orders": [2.0], "engine.amplitudes_nm": [60.0],
                                               "engine.phases_rad": [0.0]})
    started = time.perf_counter()
    sweep = isolation_sweep(params, 3, list(SPEEDS_RPM), 50.0)
    wall = time.perf_counter() - started
    print("| model | rpm | transmissibility, time domain | linear | gap |")
    print("|---|---|---|---|---|")
    for variant, rows in sweep.items():
        for row in rows:
            timed, linear = row.transmissibility()[0], row.transmissibility(linear=True)[0]
            print(f"| {variant} | {row.engine_speed_rpm:.0f} | {timed:.4f} | {linear:.4f} | {100 * (timed / linear - 1):+.2f} % |")
    print(f"\n{len(SPEEDS_RPM)} speeds x 2 models in {wall:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
