"""``integrator.coarsening: by_order`` against the default ``margin`` on both installations'
built-in runs (doc/integrator.md, "Coarsening by order"): substeps, refused substeps, the peak
damper torque and the energy ledger's largest residual over the run.

    .venv/bin/python doc/scripts/measure_coarsening.py

The grid, Radau and the speed table for the option come from measure_error_control.py
``--coarsening by_order`` and measure_speed.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from clutch_damper_ros.inputs.scenarios import named
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.runs import run_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"
INSTALLATIONS = ("default.yaml", "dmf.yaml")
SCENARIOS = ("paper_step", "launch", "engine_start")


def main() -> None:
    compile_kernel()
    print("| installation | run | coarsening | substeps | refused | peak damper torque [N·m] | "
          "largest ledger residual [J] | input work [J] |")
    print("|---|---|---|---|---|---|---|---|")
    for config in INSTALLATIONS:
        for name in SCENARIOS:
            for coarsening in ("margin", "by_order"):
                params = load_parameters(CONFIG / config, [f"integrator.coarsening={coarsening}"])
                result = run_scenario(params, named(params, name), record_interval_s=1e-3)
                stats = result.stats
                print(f"| config/{config} | {name} | {coarsening} | {stats['substeps']:.0f} "
                      f"| {stats['substeps_refused']:.0f} | {stats['peak_damper_torque_nm']:.3f} "
                      f"| {np.abs(result.energy_residual_j()).max():.2e} "
                      f"| {result.ledger['input_work_j'][-1]:.1f} |", flush=True)


if __name__ == "__main__":
    main()
