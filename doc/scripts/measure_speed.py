"""The speed table of doc/integrator.md: the paper run's first 0.2 s (the step and the first
swing, the stiffest part), J = 10 and 40, both formulations, at the current default and at two
earlier defaults, timed in one process, interleaved, best of ``--repeats``:

* the default now;
* session 8's default: the tolerance relative to the damper torque alone, a friction pass
  wherever the line misses by 1e-6 mu_s |N| (``integrator.relative_to: damper_torque``,
  ``friction_tolerance: 1e-6``);
* issue 19's baseline: fixed 0.25 ms steps, friction_tolerance 1e-6 (the default the issue
  measured: RTF 233 consistent and 408 paper at J = 10 on a quiet machine).

    .venv/bin/python doc/scripts/measure_speed.py [--repeats 7]

The machines are shared: read the ratios within one run, not the RTF across runs.
"""

from __future__ import annotations

import argparse

from clutch_damper_ros.inputs.scenarios import paper_step
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.runs import run_scenario

SETTINGS = {
    "default": [],
    "session 8's default": ["integrator.relative_to=damper_torque", "integrator.friction_tolerance=1e-6"],
    "issue 19's baseline (fixed 0.25 ms)": ["integrator.error_control=false", "integrator.time_step_s=0.00025",
                                            "integrator.friction_tolerance=1e-6"],
}
CASES = [(elements, formulation) for elements in (10, 40) for formulation in ("consistent", "paper")]
SIMULATED_S = 0.2


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    compile_kernel()
    best: dict = {}
    for _ in range(args.repeats):
        for name, overrides in SETTINGS.items():
            for elements, formulation in CASES:
                params = load_parameters(None, [f"arc_spring.elements={elements}",
                                                f"arc_spring.formulation={formulation}"] + overrides)
                result = run_scenario(params, paper_step(params, SIMULATED_S), record_interval_s=1e-3)
                key = (name, elements, formulation)
                if key not in best or result.wall_time_s < best[key].wall_time_s:
                    best[key] = result
    rtf = {key: SIMULATED_S / r.wall_time_s for key, r in best.items()}
    print("| stepping | J | formulation | RTF | substeps | refused | µs per substep | solves per substep | peak [N·m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (name, elements, formulation), result in best.items():
        s = result.stats
        print(f"| {name} | {elements} | {formulation} | {rtf[name, elements, formulation]:.0f} | {s['substeps']:.0f} "
              f"| {s['substeps_refused']:.0f} | {1e6 * result.wall_time_s / s['substeps']:.2f} "
              f"| {s['mean_solves_per_step']:.2f} | {s['peak_damper_torque_nm']:.2f} |")
    print()
    baseline, before = "issue 19's baseline (fixed 0.25 ms)", "session 8's default"
    for elements in (10, 40):
        now = rtf["default", elements, "consistent"]
        print(f"- J = {elements}: the default, consistent, runs at ×{now / rtf[before, elements, 'consistent']:.2f} "
              f"session 8's default, ×{now / rtf[baseline, elements, 'consistent']:.2f} the baseline's consistent and "
              f"×{now / rtf[baseline, elements, 'paper']:.2f} the baseline's paper formulation; the paper formulation "
              f"×{rtf['default', elements, 'paper'] / rtf[baseline, elements, 'paper']:.2f} the baseline's.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
