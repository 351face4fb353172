"""The integrator against physics: energy, convergence in step and in J, the reference."""

from __future__ import annotations

import numpy as np

from test.conftest import paper_reference, paper_run


def test_energy_ledger_closes_and_improves_as_the_step_shrinks():
    closures, heat_gaps = [], []
    for h in (2.5e-4, 1.25e-4):
        r = paper_run(h, 0.6)
        input_work = r.ledger["input_work_j"][-1]
        assert input_work > 1000.0
        closures.append(np.abs(r.energy_residual_j()).max() / input_work)
        heat = r.ledger["friction_heat_j"]
        assert np.all(np.diff(heat) >= -1e-9 * input_work)  # friction heat never decreases
        assert np.all(np.diff(r.friction_dissipation_j) >= -1e-6 * input_work)
        assert np.all(np.diff(r.ledger["viscous_dissipation_j"]) >= 0.0)
        assert heat[-1] > 1.0  # the friction does work in this run
        # the heat booked from the dissipation rate (friction.dissipation_rate) against the work the
        # friction force did less the bristle energy it stores: two routes to one number
        heat_gaps.append(abs(heat[-1] / r.friction_dissipation_j[-1] - 1.0))
    assert closures[0] < 1e-4
    assert closures[1] < closures[0]
    assert heat_gaps[0] < 5e-3 and heat_gaps[1] < heat_gaps[0] / 1.6  # measured 0.11 % and 0.058 %: first order


def test_peak_converges_to_the_reference_as_the_step_halves():
    reference_peak = float(paper_reference().damper_torque_pump_side_nm.max())
    errors = [abs(paper_run(h, 0.3).stats["peak_damper_torque_nm"] / reference_peak - 1.0) for h in (1e-3, 5e-4, 2.5e-4)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.005  # default step: within 0.5 % of the tight-tolerance solution (measured 0.02 %)


def test_trajectory_converges_in_the_step_to_the_reference():
    """Each halving of the fixed step must at least halve the change it makes (first order: the
    friction's end force is backward Euler, for its L-stability), and the limit those changes
    point to, 2 T(h/2) - T(h), must lie within 0.03 N*m (2e-4 of the peak) of the independent
    Radau reference: a bound from the kernel's convergence, not from a last result."""
    reference = paper_reference()
    steps = (2.5e-4, 1.25e-4, 6.25e-5)
    torque = {h: paper_run(h, 0.3, 1e-3).damper_torque_pump_side_nm for h in steps}
    n = min(reference.time_s.size, *(t.size for t in torque.values()))
    ref = reference.damper_torque_pump_side_nm[:n]
    changes = [np.abs(torque[a][:n] - torque[b][:n]).max() for a, b in zip(steps, steps[1:])]
    assert changes[1] < changes[0] / 1.8  # measured 0.067 -> 0.019 N*m
    assert np.abs(2.0 * torque[steps[2]][:n] - torque[steps[1]][:n] - ref).max() < 0.03  # measured 0.012
    assert np.abs(torque[2.5e-4][:n] - ref).max() < 0.15  # measured 0.10 (0.76 with the one-shot reversal pass)
    r = paper_run(None, 0.3, 1e-3)
    speeds = reference.states[6:12, :n].T
    assert np.abs(r.speeds_rad_per_s[:n] - speeds).max() < 5e-4 * speeds[0, 0]  # measured 3.1e-5 (3.7e-4 with the end step)


def test_peak_converges_as_j_grows():
    peaks = {j: paper_run(None, 0.3, None, arc_spring__elements=j).stats["peak_damper_torque_nm"] for j in (5, 10, 20, 40)}
    assert abs(peaks[40] - peaks[20]) < abs(peaks[10] - peaks[5])
    assert abs(peaks[40] - peaks[20]) / peaks[40] < 0.01


def test_outputs_are_finite_and_contact_side_is_reported():
    r = paper_run()
    for values in (r.damper_torque_pump_side_nm, r.element_normal_force_n, r.element_friction_force_n, r.speeds_rad_per_s):
        assert np.all(np.isfinite(values))
    assert np.all(r.element_contact_side == 1)  # compressed and spinning: the outer guide throughout
    # the paper's chain in coast is in tension and pulled onto the inner guide: side -1 is reached
    from clutch_damper_ros.model import load_parameters
    from clutch_damper_ros.runs import run_scenario
    from clutch_damper_ros.inputs.scenarios import tip_in_tip_out

    p = load_parameters().with_overrides({"arc_spring.formulation": "paper"})
    coast = run_scenario(p, tip_in_tip_out(p), record_interval_s=1e-3)
    sides = coast.element_contact_side[coast.time_s > 0.64]
    assert np.all(sides == -1) and np.all(coast.element_normal_force_n[coast.time_s > 0.64] < 0.0)


def test_calls_of_any_length_give_the_same_trajectory(params):
    """The node steps 1 ms at a time, offline runs step 50 ms: both must agree (re-simulation)."""
    from clutch_damper_ros.inputs import paper_step
    from clutch_damper_ros.runs import run_scenario
    from clutch_damper_ros.model.simulation import Simulation

    offline = run_scenario(params, paper_step(params, 0.3), record_interval_s=1e-3)
    sim = Simulation(params)
    sim.set_rolling(params["paper_step.initial_vehicle_speed_m_per_s"], params["paper_step.gear"])
    buf = sim.record_buffers(1)
    steps = int(round(1e-3 / sim.time_step_s))
    torque = []
    for _ in range(300):
        sim.engine_torque_nm = 100.0 if sim.time_s >= params["paper_step.step_time_s"] - 1e-12 else 0.0
        buf.rows = 0
        sim.advance(steps, buf, 0, True)  # the end state only
        torque.append(buf.torque[0, 0])
    assert np.abs(np.array(torque) - offline.damper_torque_pump_side_nm[1:301]).max() < 1e-12


def test_the_driveline_block_is_made_again_when_its_parameters_or_gear_change(params):
    """The driveline's inverses are kept from call to call (kernel/driveline.py, DR_KEY): a
    changed shaft stiffness in the parameter vector, or another gear, must still reach the step.
    Each is checked against a fresh simulation, which makes them from nothing, from the same state."""
    from clutch_damper_ros.model.layout import pack_parameters
    from clutch_damper_ros.model.simulation import Simulation

    key = "driveline.drive_shafts.stiffness_nm_per_rad"
    stiffer = params.with_overrides({key: 2.0 * params[key]})

    def fresh_from(sim: Simulation, new) -> Simulation:
        other = Simulation(new)
        for name in ("q", "v", "z", "ledger", "stats", "inputs", "bench"):
            getattr(other, name)[:] = getattr(sim, name)
        other.step_count, other.time_s, other.gear = sim.step_count, sim.time_s, sim.gear
        other.workspace[4][:] = sim.workspace[4]  # the error estimate's history (saved states)
        return other

    sim = Simulation(params)
    sim.set_rolling(params["paper_step.initial_vehicle_speed_m_per_s"], params["paper_step.gear"])
    sim.engine_torque_nm = 100.0
    sim.advance(50)
    sim.packed[:] = pack_parameters(stiffer)  # as a parameter set through the FMU does
    sim.params = stiffer
    reference = fresh_from(sim, stiffer)
    sim.advance(50)
    reference.advance(50)
    assert sim.q.tobytes() == reference.q.tobytes() and sim.v.tobytes() == reference.v.tobytes()
    sim.set_gear(4)
    reference = fresh_from(sim, stiffer)
    sim.advance(50)
    reference.advance(50)
    assert sim.q.tobytes() == reference.q.tobytes() and sim.v.tobytes() == reference.v.tobytes()
    unchanged = fresh_from(sim, params)  # the old stiffness: a different run, so the check can fail
    sim.advance(50)
    unchanged.advance(50)
    assert sim.v.tobytes() != unchanged.v.tobytes()


def test_no_kernel_function_counts_references():
    """Every compiled block of model/kernel runs without numba's runtime: with it, each array
    passed from one block to the next was reference-counted (21 % of a substep's time)."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import clutch_damper_ros.model.kernel as kernel

    compiled, with_runtime = [], []
    for module in pkgutil.iter_modules(kernel.__path__):
        mod = importlib.import_module(f"{kernel.__name__}.{module.name}")
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                compiled.append(name)
                if obj.targetoptions.get("_nrt", True):
                    with_runtime.append(f"{module.name}.{name}")
    assert {"advance", "solve_and_update", "evaluate_state", "solve_bordered", "chord_pass"} <= set(compiled)
    assert with_runtime == []
