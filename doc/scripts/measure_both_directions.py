"""The figures of doc/model-implementation.md (both directions, doc/model.md s6), measured.

    python doc/scripts/measure_both_directions.py

Prints, for the consistent and the paper formulation: energy drift of a frictionless, undamped
free run, angular momentum in neutral, the tip-in / tip-out, the symmetric bench loop, the
paper run, the trajectory error against the Radau reference, and 2 against 3 friction passes.
"""

from __future__ import annotations

import numpy as np

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.model.reference import solve_reference
from clutch_damper_ros.inputs.scenarios import bench_hysteresis, tip_in_tip_out
from clutch_damper_ros.units import rpm_to_rad_per_s
from clutch_damper_ros.analyses.conservation import (
    CONSERVATIVE, engine_side_momentum, free_run, loop_branches, run_segment_compressions,
)


def main() -> None:
    for form in ("consistent", "paper"):
        drifts = []
        for h in (2.5e-4, 1.25e-4):
            _, r = free_run(form, h, **CONSERVATIVE, **{"integrator.error_control": False})
            e = r.ledger["kinetic_energy_j"] + r.ledger["spring_energy_j"]
            drifts.append(np.abs(e - e[0]).max() / r.ledger["spring_energy_j"][0])
        p, r = free_run(form, 2.5e-4, gear=0, speed_rad_per_s=300.0)
        mom = engine_side_momentum(p, r)
        print(f"{form}: free-run energy drift {drifts[0]:.2g} (h 0.25 ms), {drifts[1]:.2g} (0.125 ms); "
              f"momentum in neutral {np.abs(mom - mom[0]).max() / abs(mom[0]):.2g}")
    for form in ("consistent", "paper"):
        p = load_parameters().with_overrides({"arc_spring.formulation": form})
        r = run_scenario(p, tip_in_tip_out(p), record_interval_s=1e-3)
        c = run_segment_compressions(p, r)
        loaded = np.abs(r.damper_torque_pump_side_nm) > 5.0
        coast = np.searchsorted(r.time_s, 0.65)
        print(f"{form} tip-in/out: peak {r.stats['peak_damper_torque_nm']:.2f}, coast {r.stats['lowest_damper_torque_nm']:.2f} N*m "
              f"at {r.stats['lowest_time_s']:.3f} s; loaded ticks with a segment in tension or slack "
              f"{int((c[loaded] <= 0).any(axis=1).sum())}/{int(loaded.sum())} (inner {int((c[loaded][:, 1:-1] <= 0).any(axis=1).sum())}); "
              f"N at 0.65 s {r.element_normal_force_n[coast].min():.1f}..{r.element_normal_force_n[coast].max():.1f} N; "
              f"most compressed segment drive {int(np.argmax(c[300]))}, coast {int(np.argmax(c[coast]))}; "
              f"lifted {r.stats['element_1_end_lifted_s'] * 1e3:.1f} / {r.stats['element_J_end_lifted_s'] * 1e3:.1f} ms")
    p = load_parameters()
    for rpm in (1000.0, 2000.0, 4000.0):
        r = run_scenario(p, bench_hysteresis(p, rpm_to_rad_per_s(rpm), 0.15, 2.0, 0.0, 3))
        w, torque, up, down = loop_branches(r, 2.0)
        mid = 0.5 * (w[1:] + w[:-1])
        work = 0.5 * (torque[1:] + torque[:-1]) * np.diff(w)
        drive, coast = work[mid > 0].sum(), work[mid < 0].sum()
        at = np.linspace(0.05, 0.14, 19)
        sym = max(np.abs(up(at) + down(-at)).max(), np.abs(up(-at) + down(at)).max()) / np.abs(torque).max()
        near = np.linspace(0.005, 0.05, 10)
        sym_near = max(np.abs(up(near) + down(-near)).max(), np.abs(up(-near) + down(near)).max()) / np.abs(torque).max()
        ratios = []
        for sign in (1.0, -1.0):
            th = lambda a: abs(up(sign * a) - down(sign * a))  # noqa: E731
            ratios.append(0.5 * (th(0.015) + th(0.135)) / th(0.075))
        print(f"symmetric loop {rpm:.0f} rpm: halves {drive:.4f} / {coast:.4f} J ({abs(drive / coast - 1):.2%}), mirror "
              f"{sym:.2%} of peak beyond 0.05 rad, {sym_near:.2%} nearer; shape {ratios[0]:.2f} / {ratios[1]:.2f}; "
              f"step at w = 0 {up(0.001) - up(-0.001):.1f} N*m; peak {np.abs(torque).max():.1f} N*m")
    for form in ("consistent", "paper"):
        p = load_parameters().with_overrides({"arc_spring.formulation": form})
        ref = solve_reference(p, paper_step(p, 0.3), rtol=1e-8, atol_scale=1e-8, output_interval_s=1e-3)
        peak = run_scenario(p, paper_step(p), record_interval_s=1e-3).stats["peak_damper_torque_nm"]
        errors = []
        for h in (5e-4, 2.5e-4, 1.25e-4):
            r = run_scenario(p.with_overrides({"integrator.time_step_s": h, "integrator.error_control": False}), paper_step(p, 0.3), record_interval_s=1e-3)
            n = min(r.time_s.size, ref.time_s.size)
            e = np.abs(r.damper_torque_pump_side_nm[:n] - ref.damper_torque_pump_side_nm[:n])
            errors.append(f"{e.max():.3f} N*m at {r.time_s[np.argmax(e)]:.3f} s (h {h * 1e3:g} ms)")
        passes = [run_scenario(p.with_overrides({"integrator.friction_passes": k}), paper_step(p), record_interval_s=1e-3)
                  for k in (2, 3)]
        gap = np.abs(passes[0].damper_torque_pump_side_nm - passes[1].damper_torque_pump_side_nm).max()
        print(f"{form} paper run: peak {peak:.3f} N*m; error vs Radau over 0.3 s: {'; '.join(errors)}; "
              f"2 vs 3 friction passes differ by {gap:.4f} N*m at most")


if __name__ == "__main__":
    main()
