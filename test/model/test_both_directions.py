"""The spring in both directions (doc/model.md s6): conservation, coast, lift-off, symmetric loops.

Each check runs the consistent formulation, and where the paper's formulation fails it (it is
drive-only and not conservative), also the paper's, so that the check can be seen to fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.inputs.scenarios import bench_hysteresis, tip_in_tip_out
from clutch_damper_ros.units import rpm_to_rad_per_s
from clutch_damper_ros.analyses.conservation import (CONSERVATIVE, engine_side_momentum, free_run, loop_branches,
                                                     run_segment_compressions)

@pytest.mark.parametrize("formulation", ["consistent", "paper"])
def test_frictionless_undamped_free_run_conserves_energy_to_1e5_shrinking_with_the_step(formulation):
    drifts = []
    for h in (2.5e-4, 1.25e-4):
        p, r = free_run(formulation, h, **CONSERVATIVE, **{"integrator.error_control": False})
        lg = r.ledger
        energy = lg["kinetic_energy_j"] + lg["spring_energy_j"]
        drifts.append(np.abs(energy - energy[0]).max() / lg["spring_energy_j"][0])
        assert np.all(np.isfinite(energy))
    if formulation == "paper":  # its projection makes a net internal torque (doc/model.md s6)
        assert min(drifts) > 1e-3
        return
    assert drifts[0] < 1e-5  # measured 3.9e-7 at the default step
    assert drifts[1] < drifts[0] / 4  # measured 2.7e-10: the passes' tolerance, then rounding
    # the run crossed into coast and the ends lifted off: the kinks were exercised
    assert r.damper_torque_pump_side_nm.min() < -20.0
    assert r.stats["element_1_end_lifted_s"] > 0.005 and r.stats["element_J_end_lifted_s"] > 0.005


@pytest.mark.parametrize("formulation", ["consistent", "paper"])
def test_angular_momentum_in_neutral_is_conserved_with_friction_on(formulation):
    p, r = free_run(formulation, 2.5e-4, gear=0, speed_rad_per_s=300.0)
    momentum = engine_side_momentum(p, r)
    drift = np.abs(momentum - momentum[0]).max() / abs(momentum[0])
    assert r.ledger["friction_heat_j"][-1] > 0.1  # friction worked: its reaction is internal too
    if formulation == "paper":
        assert drift > 1e-6
    else:
        assert drift < 1e-9  # measured at rounding level


@pytest.fixture(scope="module")
def tip_runs():
    runs = {}
    for formulation in ("consistent", "paper"):
        p = load_parameters().with_overrides({"arc_spring.formulation": formulation})
        runs[formulation] = (p, run_scenario(p, tip_in_tip_out(p), record_interval_s=1e-3))
    return runs


def test_tip_in_tip_out_compresses_every_segment_and_presses_outward_in_both_directions(tip_runs):
    p, r = tip_runs["consistent"]
    torque = r.damper_torque_pump_side_nm
    loaded = np.abs(torque) > 5.0  # away from the instants the torque passes zero
    compression = run_segment_compressions(p, r)
    # the coil's turns: never in tension beyond rounding (1e-4 of the largest compression; the
    # least, -1.0e-8 m at 0.054 s of 1.1e-3 m, moves with the last bits of the step's arithmetic)
    assert np.all(compression[loaded][:, 1:-1] > -1e-4 * compression.max())
    # an end segment is slack (its coil off the plate) only just after the torque reverses:
    # the far end is not reached yet (measured: 5 of 644 loaded ticks, at 0.054 s and 0.386 s)
    slack = loaded & ((compression[:, 0] <= 0.0) | (compression[:, -1] <= 0.0))
    assert slack.sum() < 0.02 * loaded.sum()
    after_change = ((r.time_s > 0.05) & (r.time_s < 0.06)) | ((r.time_s > 0.35) & (r.time_s < 0.40))
    assert np.all(after_change[slack])
    assert np.all(r.element_normal_force_n[loaded] > 0.0)  # outer guide, drive and coast
    drive = np.searchsorted(r.time_s, 0.3)
    coast = np.searchsorted(r.time_s, 0.65)
    assert torque[drive] > 90.0 and torque[coast] < -40.0
    # friction holds the far coils back: the pushed end is the most compressed, and it changes sides
    assert np.argmax(compression[drive]) == 0
    assert np.argmax(compression[coast]) == compression.shape[1] - 1
    assert r.stats["lowest_damper_torque_nm"] < -100.0  # the tip-out overshoots (measured -127.0)
    # the paper's chain goes into tension in coast and is pulled onto the inner guide
    pp, rp = tip_runs["paper"]
    assert run_segment_compressions(pp, rp)[coast].max() < 0.0
    assert rp.element_normal_force_n[coast].max() < 0.0


def test_pump_side_and_turbine_side_torques_differ_by_the_coils_momentum(params):
    """Summing the coils' equations (s1, s6.3): T_pump - T_turbine = n_s R m sum(a_i), a_i the
    coils' absolute accelerations; the friction's reaction on the turbine cancels its pull on
    the coils.  A wrong sign of that reaction would leave 2 n_s R sum f."""
    p = params.with_overrides({"integrator.time_step_s": 2.5e-4})
    r = run_scenario(p, tip_in_tip_out(p))  # every 0.25 ms: the accelerations by central differences
    ns, R = p["arc_spring.count"], p["arc_spring.radius_m"]
    m = p["arc_spring.mass_kg"] / p["arc_spring.elements"]
    acceleration = np.gradient(r.element_velocity_m_per_s + R * r.speeds_rad_per_s[:, 1:2], r.time_s, axis=0)
    gap = r.damper_torque_pump_side_nm - r.damper_torque_turbine_side_nm
    friction_torque = ns * R * np.abs(r.element_friction_force_n.sum(axis=1)).max()
    assert friction_torque > 10.0  # measured 28.7 N*m
    # differences of a 4 kHz sampled ringing coil: measured 1.10 N*m at most
    assert np.abs(gap - ns * R * m * acceleration.sum(axis=1)).max() < 0.1 * friction_torque


@pytest.mark.parametrize("rpm", [1000.0, 2000.0, 4000.0])
def test_symmetric_bench_loop_is_point_symmetric_and_each_half_a_parallelogram(params, rpm):
    amplitude = 0.15
    scenario = bench_hysteresis(params, rpm_to_rad_per_s(rpm), amplitude, 2.0, 0.0, 3)
    r = run_scenario(params, scenario)
    w, torque, loading, unloading = loop_branches(r, 2.0)
    peak = np.abs(torque).max()
    # the halves dissipate alike (measured 0.007 %, 0.11 %, 0.78 % apart)
    middle = 0.5 * (w[1:] + w[:-1])
    work = 0.5 * (torque[1:] + torque[:-1]) * np.diff(w)
    drive, coast = work[middle > 0].sum(), work[middle < 0].sum()
    assert drive > 0.5 and abs(drive / coast - 1.0) < 0.01
    # point symmetry about the origin: the loading branch at w mirrors the unloading one at -w
    # (measured within 0.31 % of the peak; nearer w = 0 the coils ring after the step there)
    at = np.linspace(0.05, 0.14, 19)
    assert np.abs(loading(at) + unloading(-at)).max() < 0.01 * peak
    assert np.abs(loading(-at) + unloading(at)).max() < 0.01 * peak
    for sign in (1.0, -1.0):  # each half about as thick at its edges as in its middle
        thickness = lambda a: abs(loading(sign * a) - unloading(sign * a))  # noqa: E731
        centre, half = amplitude / 2, amplitude / 2
        ratio = 0.5 * (thickness(centre - 0.8 * half) + thickness(centre + 0.8 * half)) / thickness(centre)
        assert ratio > 0.75  # an ellipse gives 0.6; measured 0.91, 0.89, 0.78
    # friction keeps the coils compressed as w passes 0, so the torque steps there from one
    # flange's edge to the other's (measured 2.3, 7.0, 26.6 N*m: more centrifugal force, more hold)
    assert loading(0.001) - loading(-0.001) > 1.0


def test_the_paper_run_in_both_formulations():
    results = {}
    for formulation in ("consistent", "paper"):
        p = load_parameters().with_overrides({"arc_spring.formulation": formulation})
        from clutch_damper_ros.inputs import paper_step

        results[formulation] = run_scenario(p, paper_step(p), record_interval_s=1e-3).stats
    # calibrated to 145.000 in the default formulation (Radau at rtol 1e-8: 144.99); the default
    # tolerance (1e-3 of the torque per substep) puts the peak 0.03 % above; the two formulations
    # agree to first order (doc/model.md s6)
    assert results["consistent"]["peak_damper_torque_nm"] == pytest.approx(145.0, abs=0.05)
    assert abs(results["paper"]["peak_damper_torque_nm"] - 145.0) < 0.2
    assert results["consistent"]["element_1_end_lifted_s"] == 0.0  # drive throughout: no lift-off


@pytest.mark.parametrize("friction_step", ["end", "midpoint"])
@pytest.mark.parametrize("formulation,bound", [("consistent", 5e-5), ("paper", 1e-3)])
def test_bench_ledger_closes_with_friction_at_speed(params, formulation, bound, friction_step):
    """Both flanges driven at 2000 rpm: the drives' work must equal what the damper stores and
    dissipates.  Booked from the state's friction force instead of the applied impulse, this
    missed 6.5 J of 20.8 J (the guide moves at R w_t = 18.8 m/s).  Measured: 1.4e-5 of the
    input (consistent; its flange forces are booked as applied, the heat is the trapezoid of
    the dissipation rate, 1.1e-6 at 1/10 of the tolerance) and 1.9e-4 (paper, whose
    redirection power is a trapezoid too); the midpoint friction step the same to 3 digits."""
    p = params.with_overrides({"arc_spring.formulation": formulation, "integrator.friction_step": friction_step})
    r = run_scenario(p, bench_hysteresis(p))
    input_work = r.ledger["input_work_j"][-1]
    assert input_work > 5.0 and r.ledger["friction_heat_j"][-1] > 5.0
    residual = np.abs(r.energy_residual_j()).max()
    assert residual < bound * input_work
    if formulation == "consistent":  # a quadrature error: it falls with the tolerance
        tighter = p.with_overrides({"integrator.relative_tolerance": p["integrator.relative_tolerance"] / 10})
        assert np.abs(run_scenario(tighter, bench_hysteresis(tighter)).energy_residual_j()).max() < 0.2 * residual
