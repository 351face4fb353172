"""Identification with the new kernel (issue 19): synthetic bench loops from a known truth, 1 %
torque noise, fitted from the defaults with the cycle-averaged residual and sample by sample,
with mu_k tied to mu_s and free (started at 0.9 mu_s: at mu_k = mu_s the fit's clamp
mu_k <= mu_s leaves it no slope upwards).

    .venv/bin/python doc/scripts/measure_identification.py [--friction-step end|midpoint]

``--friction-step end`` makes the loops and fits the Stribeck case, sample by sample, with
``integrator.friction_step: end`` instead of the default's midpoint (doc/integrator.md, "The friction step").

Prints, per fit: the evaluations, each fitted value against the truth with its 95 % interval,
and each loop's RMS residual against the noise put in.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from clutch_damper_ros.identification.fit import DEFAULT_FIT, fit
from clutch_damper_ros.identification.loops import read_loops, synthetic_loops
from clutch_damper_ros.model import load_parameters

BASE_TRUTH = {"friction.static_coefficient": 0.09, "arc_spring.rate_n_per_m": 25000.0, "arc_spring.mass_kg": 0.14,
              "friction.stiffness_per_m": 150000.0, "arc_spring.damping_ns_per_m": 3.0}
SPEEDS_RPM = (1000.0, 2000.0, 4000.0)
NOISE = 0.01
KERNEL: dict = {}  # integrator overrides for the loops and the fits (--friction-step)


def run(label: str, truth: dict, keys: list[str], residual: str, folder: Path) -> None:
    loops = read_loops(folder)
    noise = [NOISE * float(np.std(l.torque_nm)) for l in loops]  # what synthetic_loops adds
    start = load_parameters().with_overrides(KERNEL)
    if "friction.kinetic_coefficient" in keys:  # below mu_s: mu_k = mu_s is the clamp's edge, where it has no slope up
        start = start.with_overrides({"friction.kinetic_coefficient": 0.9 * start["friction.static_coefficient"]})
    result = fit(start, loops, keys, residual=residual)
    print(f"\n{label}, residual {residual}: {result.evaluations} evaluations, {result.wall_time_s:.0f} s; {result.message}")
    for k in keys:
        band = result.range_95[k]
        inside = "" if band is None else ("  inside" if band[0] <= truth[k] <= band[1] else "  OUTSIDE")
        print(f"  {k:<32} truth {truth[k]:>10.5g}  fitted {result.values[k]:>10.5g}"
              + (f"  95 %: {band[0]:.5g} .. {band[1]:.5g}{inside}" if band else "  not fixed by the data"))
    for k, v in result.tied.items():
        print(f"  {k:<32} truth {truth[k]:>10.5g}  tied   {v:>10.5g}")
    if result.unidentifiable:
        print(f"  cannot separate: {result.unidentifiable}")
    print("  RMS per loop / noise: " + ", ".join(f"{rpm:.0f} rpm {rms:.3f}/{n:.3f} N*m"
                                                 for rpm, rms, n in zip(SPEEDS_RPM, result.rms_per_loop_nm, noise)))


def main() -> None:
    residuals = ("binned", "samples")
    if "--friction-step" in sys.argv[1:]:
        KERNEL["integrator.friction_step"] = sys.argv[sys.argv.index("--friction-step") + 1]
        residuals = ("samples",)
    cases = [("flat Stribeck curve (mu_k = mu_s)", {**BASE_TRUTH, "friction.kinetic_coefficient": 0.09}, list(DEFAULT_FIT)),
             ("Stribeck drop (mu_k = 0.8 mu_s), mu_k free", {**BASE_TRUTH, "friction.kinetic_coefficient": 0.072},
              [*DEFAULT_FIT, "friction.kinetic_coefficient"])]
    if KERNEL:
        cases = cases[1:]
    for label, truth, keys in cases:
        with tempfile.TemporaryDirectory() as tmp:
            model = load_parameters().with_overrides({**truth, **KERNEL, "integrator.friction_passes": 4})
            synthetic_loops(model, list(SPEEDS_RPM), Path(tmp), noise=NOISE, seed=1)
            for residual in residuals:
                run(label, truth, keys, residual, Path(tmp))


if __name__ == "__main__":
    main()
