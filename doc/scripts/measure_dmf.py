"""The dual-mass flywheel (config/dmf.yaml, doc/dmf.md) against the clutch-disc installation of
the same engine and car (config/default.yaml): the characteristic, loops against speed, the
damper's mode, isolation at the 2nd order, the engine start and the launch.

    .venv/bin/python doc/scripts/measure_dmf.py [--quick]
    .venv/bin/python doc/scripts/measure_dmf.py --study out/dmf_design   # after `clutch-damper sweep dmf_design`
    .venv/bin/python doc/scripts/measure_dmf.py --study out/dmf_launch   # ... or dmf_launch

Prints the figures doc/dmf.md quotes, from the shipped parameter files; ``--quick`` skips the
loops at speed and the isolation table (a minute instead of several); ``--study`` prints the
design study's tables from its results instead.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from clutch_damper_ros.analyses.characteristic import SLOW_HZ, SLOW_RPM, characteristic, sorted_branch
from clutch_damper_ros.analyses.isolation import steady_response
from clutch_damper_ros.analyses.linear import damper_mode, operating_point, variant_parameters, vehicle_speed_for
from clutch_damper_ros.analyses.measures import last_cycle, loop_figures
from clutch_damper_ros.inputs.scenarios import bench_hysteresis, named
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.clutch import ClutchCharacteristic
from clutch_damper_ros.model.simulation import Result
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.runs.runner import ScenarioRun
from clutch_damper_ros.units import rad_per_s_to_rpm, rpm_to_rad_per_s

ROOT = Path(__file__).resolve().parents[2]
DMF = ROOT / "config" / "dmf.yaml"
GEAR = 3  # the paper's gear; the isolation and the modes are taken in it
ISOLATION_RPM = (800.0, 1000.0, 1500.0, 2000.0, 3000.0)
LOOP_RPM = (0.0, 1000.0, 2000.0, 4000.0, 6000.0)
LOCK_UP_RPM = (8000.0, 10000.0, 15000.0)  # beyond the engine's range: where the whole spring would lock up
LOOP_STROKE = (0.0, 0.5)  # rad: from unwound to 0.5 rad (28.6 deg), 2 Hz, the last of 3 cycles
# launches in 1st from idle (launch.*): the file's, doc/model.md s8's hard one, full load with
# the clutch let in over 0.5 s, and a racing start (the engine revved first, the clutch dumped)
LAUNCHES = {"launch": {},
            "hard launch (pedal 0.8 over 0.3 s, clutch over 0.8 s)":
                {"launch.pedal": 0.8, "launch.pedal_time_s": 0.3, "launch.clutch_time_s": 0.8},
            "full-load launch (pedal 1.0 over 0.1 s, clutch over 0.5 s)":
                {"launch.pedal": 1.0, "launch.pedal_time_s": 0.1, "launch.clutch_time_s": 0.5},
            "racing start (pedal 1.0 over 0.1 s, the clutch 0.2 s later over 0.1 s)":
                {"launch.pedal": 1.0, "launch.pedal_time_s": 0.1, "launch.clutch_delay_s": 0.2,
                 "launch.clutch_time_s": 0.1}}
CLAMP_SCALES = (1.28, 1.6)  # the clutch's clamp loads times these: closed 1.75 x and 2.19 x the engine's maximum


def loops(params, speeds=LOOP_RPM) -> list[dict]:
    out = []
    amp, mean = 0.5 * (LOOP_STROKE[1] - LOOP_STROKE[0]), 0.5 * (LOOP_STROKE[0] + LOOP_STROKE[1])
    for rpm in speeds:
        result = run_scenario(params, bench_hysteresis(params, engine_speed_rad_per_s=rpm_to_rad_per_s(rpm),
                                                       amplitude_rad=amp, mean_windup_rad=mean, frequency_hz=2.0,
                                                       cycles=3))
        rows = last_cycle(result, 2.0)
        w, torque = result.windup_rad[rows], result.damper_torque_pump_side_nm[rows]
        figures = loop_figures(w, torque, result.time_s[rows], 2.0)
        rising = np.gradient(w) > 0
        thickness = (np.interp(mean, *sorted_branch(w[rising], torque[rising]))
                     - np.interp(mean, *sorted_branch(w[~rising], torque[~rising])))
        coils = result.element_velocity_m_per_s[rows]
        sliding = np.abs(coils).max(axis=0) > 1e-4  # coils that still slide on their guide (x_i' > 0.1 mm/s)
        J = params.elements  # the outer spring's; the inner spring's after them
        out.append({"rpm": rpm, "area_j": figures.loop_area_j, "thickness_nm": float(thickness),
                    "peak_nm": float(result.damper_torque_pump_side_nm[rows].max()),
                    "sliding_coils": int(np.sum(sliding[:J])), "coils": J,
                    "inner_sliding": int(np.sum(sliding[J:])), "inner_coils": coils.shape[1] - J,
                    "pattern": "".join("s" if x else "." for x in sliding[:J]) + " | "
                               + "".join("s" if x else "." for x in sliding[J:]),
                    "windup_rad": w, "torque_nm": torque})
    return out


def nested_checks(dmf) -> None:
    """The inner spring's chain against closed forms (test/model/test_nested_springs.py): a
    frictionless, undamped stroke of 42 +- 5 deg at 2000 rpm, 10 Hz (both springs carrying), its
    ledger and its peak against both rates; spinning unloaded at 3000 rpm, the channel's load."""
    from clutch_damper_ros.model.simulation import Simulation

    p = dmf.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
                            "control_plate.enabled": False, "arc_spring.damping_ns_per_m": 0.0,
                            "arc_spring.inner.damping_ns_per_m": 0.0})
    inner = p.nested_springs[0]
    scale = p["arc_spring.count"] * p["arc_spring.radius_m"] ** 2
    want = p.torsional_rate_nm_per_rad * math.radians(47.0) + scale * inner.rate_n_per_m * math.radians(17.0)
    for mean in (42.0, -42.0):
        r = run_scenario(p, bench_hysteresis(p, engine_speed_rad_per_s=rpm_to_rad_per_s(2000.0),
                                             amplitude_rad=math.radians(5.0), mean_windup_rad=math.radians(mean),
                                             frequency_hz=10.0, cycles=3))
        peak = float(np.abs(r.damper_torque_pump_side_nm).max())
        print(f"  frictionless, undamped, {mean:+.0f} +- 5 deg at 2000 rpm: ledger residual "
              f"{np.abs(r.energy_residual_j()).max() / r.ledger['spring_energy_j'].max():.1e} of the spring energy; "
              f"peak {peak:.1f} N*m against {want:.1f} from both rates ({peak / want - 1:+.2%})")
    w = rpm_to_rad_per_s(3000.0)
    sim = Simulation(dmf.with_overrides({"control_plate.enabled": False}))
    J = sim.elements
    sim.v[0] = sim.v[J + 1] = w
    sim.hold_flange_speeds(w, w)
    buf = sim.record_buffers(3)
    sim.advance(2, buf, record_last=True)
    load = float(buf.normal[buf.rows - 1, :dmf.elements].sum())
    closed = (dmf["arc_spring.mass_kg"] + inner.mass_kg) * dmf["arc_spring.radius_m"] * w * w
    print(f"  spinning unloaded at 3000 rpm: the outer coils press the channel with {load:.2f} N, both springs' "
          f"(m + m_inner) R w^2 = {closed:.2f} N ({load / closed - 1:+.1e})")


def first_resonance(params, rpm: float = 1000.0, torque_nm: float = 50.0) -> tuple[float, float]:
    """(Hz, engine rpm of the 2nd order) of the damper's mode (linear.damper_mode) in GEAR at
    ``rpm``, the springs without friction (the sliding limit: their rate alone)."""
    quiet = variant_parameters(params.with_overrides({"engine.pulsation": False}), "discrete sliding")
    hz, _ = damper_mode(operating_point(quiet, GEAR, vehicle_speed_for(quiet, GEAR, rpm), torque_nm))
    return hz, hz * 60.0 / 2.0


def isolation(params, rpm: float) -> tuple[float, float]:
    """(gearbox input's 2nd-order speed amplitude in rpm, the linear one) at ``rpm`` in GEAR."""
    response = steady_response(params, GEAR, rpm, 50.0, linear=True)
    k = response.orders.index(2.0)
    return (rad_per_s_to_rpm(response.speed_amplitude_rad_per_s["gearbox"][k]),
            rad_per_s_to_rpm(response.linear_speed_amplitude_rad_per_s["gearbox"][k]))


def engine_start(params) -> dict:
    result = run_scenario(params, named(params, "engine_start"), record_interval_s=1e-3)
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    twist = result.windup_rad
    idle = params["engine.idle_speed_rpm"]
    reached = result.time_s[np.argmax(rpm >= idle)] if (rpm >= idle).any() else math.nan
    stop = params["end_stop.angle_rad"] if params["end_stop.enabled"] else math.inf
    return {"peak_twist_deg": math.degrees(float(np.abs(twist).max())),
            "peak_torque_nm": float(np.abs(result.damper_torque_pump_side_nm).max()),
            "end_stop": bool(np.any(np.abs(twist) > stop)),
            "idle_at_s": float(reached - params["engine_start.key_on_s"]), "overshoot": float(rpm.max() / idle - 1.0),
            "plate_heat_j": float(result.ledger["plate_heat_j"][-1]), "time_s": result.time_s, "twist_rad": twist}


def idle_twist(params) -> tuple[float, float]:
    """Idling in neutral with the firing pulses (``idle``), its last second: the twist's swing
    peak to peak and its mean, deg."""
    result = run_scenario(params, named(params, "idle"), record_interval_s=1e-3)
    last = result.time_s >= result.time_s[-1] - 1.0
    twist = np.degrees(result.windup_rad[last])
    return float(np.ptp(twist)), float(twist.mean())


def launch(params, overrides: dict) -> dict:
    p = params.with_overrides({**overrides, "launch.duration_s": 2.5})
    run = ScenarioRun(p, named(p, "launch"), 1e-3, chunk_s=1.0)
    result = Result.concatenate(list(run.chunks()))
    spring = result.damper_torque_pump_side_nm
    twist = result.windup_rad
    lock = run.clutch.log.locks[0] if run.clutch.log.locks else math.nan
    rpm = rad_per_s_to_rpm(result.crank_speed_rad_per_s)
    stop = params["end_stop.angle_rad"] if params["end_stop.enabled"] else math.inf
    return {"peak_nm": float(spring.max()), "at_s": float(result.time_s[np.argmax(spring)]), "lock_s": lock,
            "locks": len(run.clutch.log.locks), "unlocks": len(run.clutch.log.unlocks),
            "engine_max_rpm": float(rpm[result.time_s <= lock].max()), "heat_kj": result.ledger["clutch_heat_j"][-1] / 1e3,
            "twist_deg": math.degrees(float(twist.max())), "end_stop": bool(np.any(np.abs(twist) > stop)),
            "residual_j": float(np.abs(result.energy_residual_j()).max()),
            "input_kj": result.ledger["input_work_j"][-1] / 1e3, "state": run.engine.state}


def plate_loop(dmf) -> None:
    """The plate's closed form on the bench: a 0 -> 0.5 rad stroke at 100 rpm, 0.2 Hz, the coils
    frictionless and one stage, two cycles; the last one's plate heat against 2 T_p (stroke -
    alpha - 2 T_p / k_p) (test/model/test_powertrain.py)."""
    stroke = 0.5
    base = dmf.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
                               "arc_spring.springs": ["outer"]})
    t_p, alpha, k_p = (dmf[f"control_plate.{k}"] for k in ("friction_torque_nm", "clearance_rad", "stiffness_nm_per_rad"))
    for on in (True, False):
        p = base.with_overrides({"control_plate.enabled": on})
        r = run_scenario(p, bench_hysteresis(p, engine_speed_rad_per_s=rpm_to_rad_per_s(SLOW_RPM),
                                             amplitude_rad=stroke / 2, mean_windup_rad=stroke / 2, frequency_hz=0.2,
                                             cycles=2))
        heat = r.ledger["plate_heat_j"]
        rows = last_cycle(r, 0.2)
        residual = float(np.abs(r.energy_residual_j()).max())
        print(f"plate {'on' if on else 'off'}, bench 0 -> {stroke:g} rad at {SLOW_RPM:g} rpm, 0.2 Hz, coils frictionless: "
              f"plate heat over the last cycle {heat[-1] - heat[rows][0]:.3f} J against "
              f"{2 * t_p * (stroke - alpha - 2 * t_p / k_p) if on else 0.0:.3f} J; ledger residual {residual:.1e} J of "
              f"{r.ledger['input_work_j'][-1]:.1f} J input")


def speed(dmf, disc, rounds: int = 2) -> None:
    """Real-time factors of the tip-in (paper_step) and the launch, the two installations taking
    turns ``rounds`` times (after a first run each that compiles and warms)."""
    cases = [(name, p, scenario) for scenario in ("paper_step", "launch") for name, p in (("dmf", dmf), ("clutch disc", disc))]
    for _, p, scenario in cases:
        run_scenario(p, named(p, scenario))
    rtf: dict[tuple[str, str], list[float]] = {}
    for _ in range(rounds):
        for name, p, scenario in cases:
            rtf.setdefault((name, scenario), []).append(run_scenario(p, named(p, scenario)).real_time_factor)
    for (name, scenario), values in rtf.items():
        print(f"speed, {scenario}, {name}: real-time factor {', '.join(f'{x:.0f}' for x in values)}")


def study_tables(folder: Path) -> None:
    """The dmf_design sweep's peak twist (deg, the largest over the other axes) by first-stage
    rate and by the plate's clearance, against the plate's torque; the margins and the ledger."""
    import pyarrow.parquet as pq

    table = pq.read_table(str(folder / "results.parquet")).to_pandas()
    if "clutch.clamp_load_n" in table:  # dmf_launch: the racing start's peak by rate and clutch
        table["clamp closed [N]"] = [float(np.asarray(c)[-1]) for c in table["clutch.clamp_load_n"]]
        for values in ("peak_damper_torque_nm", "end_stop_margin_rad"):
            print(table.pivot_table(index="arc_spring.rate_n_per_m", columns="clamp closed [N]", values=values,
                                    aggfunc="max" if values.startswith("peak") else "min").round(3).to_string())
        print(table.pivot_table(index="control_plate.friction_torque_nm", columns="arc_spring.inner.free_angle_rad",
                                values="peak_damper_torque_nm", aggfunc="max").round(1).to_string())
        print(f"{len(table)} cases, {int((table['status'] == 'ok').sum())} ok; relative ledger residual at most "
              f"{table['energy_residual_relative'].max():.1e}")
        return
    table["peak twist [deg]"] = np.degrees(table["max_windup_rad"])
    for rows in ("arc_spring.rate_n_per_m", "control_plate.clearance_rad", "friction.static_coefficient"):
        print(table.pivot_table(index=rows, columns="control_plate.friction_torque_nm", values="peak twist [deg]",
                                aggfunc="max").round(2).to_string())
    if "idle.gearbox_speed_amplitude_rpm" in table:  # the launch and idle runs of each design (study.also)
        for values, how in (("idle.gearbox_speed_amplitude_rpm", "min"), ("launch.peak_damper_torque_nm", "max"),
                            ("launch.end_stop_margin_rad", "min")):
            print(f"{values} ({how} over the other axes):")
            print(table.pivot_table(index="arc_spring.rate_n_per_m", columns="arc_spring.inner.free_angle_rad",
                                    values=values, aggfunc=how).round(3).to_string())
        print(table.pivot_table(index="control_plate.friction_torque_nm", columns="control_plate.clearance_rad",
                                values="idle.gearbox_speed_amplitude_rpm", aggfunc="min").round(3).to_string())
        a, b = "idle.gearbox_speed_amplitude_rpm", "launch.peak_damper_torque_nm"
        ok = table[(table["end_stop_margin_rad"] >= 0.0) & (table["launch.end_stop_margin_rad"] >= 0.0)]
        front = ok[[not ((ok[a] <= r[a]) & (ok[b] <= r[b]) & ((ok[a] < r[a]) | (ok[b] < r[b]))).any()
                    for _, r in ok.iterrows()]].sort_values(a)
        print(f"Pareto front, idle isolation against the launch's peak ({len(front)} of {len(ok)} feasible designs):")
        keys = ["arc_spring.rate_n_per_m", "arc_spring.inner.free_angle_rad", "control_plate.friction_torque_nm",
                "control_plate.clearance_rad", "friction.static_coefficient", a, b, "max_windup_rad"]
        print(front[keys].round(4).to_string(index=False))
    print(f"{len(table)} cases, {int((table['status'] == 'ok').sum())} ok; end-stop margin at least "
          f"{table['end_stop_margin_rad'].min():.3f} rad; relative ledger residual at most "
          f"{table['energy_residual_relative'].max():.1e}; plate heat at most {table['plate_heat_j'].max():.2f} J"
          + (f"; launch residual at most {table['launch.energy_residual_relative'].max():.1e}"
             if "launch.energy_residual_relative" in table else ""))


def identify(dmf) -> None:
    """identify on synthetic DMF loops of a known truth (1 % noise), fitted from config/dmf.yaml."""
    import subprocess
    import sys
    import tempfile

    from clutch_damper_ros.identification.loops import synthetic_loops

    truth = dmf.with_overrides({"friction.static_coefficient": 0.09, "friction.kinetic_coefficient": 0.09,
                                "arc_spring.rate_n_per_m": 16000.0})
    print("identify: truth mu_s 0.09, k 16000 N/m, the rest as config/dmf.yaml; loops at 1000, 2000, 4000 rpm")
    with tempfile.TemporaryDirectory() as tmp:
        synthetic_loops(truth, [1000.0, 2000.0, 4000.0], Path(tmp) / "loops", noise=0.01, seed=1)
        done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "identify", str(Path(tmp) / "loops"),
                               "--config", str(DMF), "--out", str(Path(tmp) / "fit")],
                              capture_output=True, text=True, check=True)
    for line in done.stdout.splitlines()[:-1]:
        print("  " + line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--picture", type=Path, default=None, help="also draw doc/dmf.md's picture here")
    parser.add_argument("--study", type=Path, default=None, help="print the dmf_design sweep's tables from this folder")
    args = parser.parse_args()
    if args.study is not None:
        study_tables(args.study)
        return
    dmf, disc = load_parameters(DMF), load_parameters()
    c = characteristic(dmf)
    print(f"characteristic ({SLOW_RPM:g} rpm, {SLOW_HZ:g} Hz, 0 -> {c.stroke_rad:.2f} rad):")
    for stage, (got, want) in enumerate(zip(c.rates, c.configured), 1):
        print(f"  stage {stage}: {got:.1f} N*m/rad against {want:.1f} configured ({got / want - 1:+.2%}), "
              f"{math.radians(1) * got:.2f} N*m/deg")
    smooth = characteristic(dmf.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0}))
    print("  the coils frictionless: " + ", ".join(f"stage {stage} {got:.1f} ({got / want - 1:+.2%})" for stage, (got, want)
                                                   in enumerate(zip(smooth.rates, smooth.configured), 1))
          + f", knee at {math.degrees(smooth.knee_rad):.3f} deg")
    print(f"  knee at {math.degrees(c.knee_rad):.2f} deg against the free angle {math.degrees(c.free_angle_rad):.2f}; "
          f"solid at {math.degrees(c.solid_rad):.2f} deg against {math.degrees(c.stop_angle_rad):.2f}; "
          f"hysteresis at {math.degrees(c.free_angle_rad / 2):.0f} deg {c.hysteresis_nm:.2f} N*m")
    print("the inner spring, its own chain of coils:")
    nested_checks(dmf)
    for name, p in (("dmf", dmf), ("clutch disc", disc)):
        hz, rpm = first_resonance(p)
        print(f"{name}: the damper's mode in gear {GEAR} at 1000 rpm, 50 N*m: {hz:.2f} Hz, the 2nd order's at "
              f"{rpm:.0f} rpm (idle {p['engine.idle_speed_rpm']:g})")
    plate_loop(dmf)
    no_plate = dmf.with_overrides({"control_plate.enabled": False})
    starts = {}
    for name, p in (("dmf", dmf), ("dmf without the control plate", no_plate), ("clutch disc", disc)):
        s = starts[name] = engine_start(p)
        print(f"{name} engine start: peak twist {s['peak_twist_deg']:.2f} deg, peak damper torque (springs and plate) "
              f"{s['peak_torque_nm']:.1f} N*m, end stop {'yes' if s['end_stop'] else 'no'}, idle {s['idle_at_s']:.3f} s "
              f"after the key, overshoot {s['overshoot']:.1%}, plate heat {s['plate_heat_j']:.2f} J")
    for name, p in (("dmf", dmf), ("dmf without the control plate", no_plate)):
        swing, mean = idle_twist(p)
        print(f"{name} idling in neutral, firing pulses on: twist {swing:.2f} deg peak to peak about {mean:.2f} deg "
              f"(the plate's clearance {math.degrees(dmf['control_plate.clearance_rad']):.1f} deg)")
    engine_max = max(dmf["engine.full_load_torque_nm"])
    capacity = ClutchCharacteristic.of(dmf).static(1.0)
    print(f"launches in 1st from idle; the engine's maximum {engine_max:g} N*m, the clutch's closed capacity "
          f"{capacity:.1f} N*m ({capacity / engine_max:.2f} x), the same on both:")
    for title, overrides in LAUNCHES.items():
        for name, p in (("dmf", dmf), ("clutch disc", disc)):
            s = launch(p, overrides)
            print(f"  {title}, {name}: peak damper torque {s['peak_nm']:.1f} N*m = {s['peak_nm'] / engine_max:.2f} x "
                  f"the engine's maximum, at {s['at_s']:.3f} s; the clutch locks at {s['lock_s']:.3f} s ({s['locks']} "
                  f"lock, {s['unlocks']} unlocks), the engine up to {s['engine_max_rpm']:.0f} rpm before; heat "
                  f"{s['heat_kj']:.3f} kJ; peak twist {s['twist_deg']:.1f} deg, end stop "
                  f"{'yes' if s['end_stop'] else 'no'}; ledger residual {s['residual_j']:.1e} J of {s['input_kj']:.1f} kJ; "
                  f"engine {s['state']}")
    for title in list(LAUNCHES)[2:]:
        for scale in CLAMP_SCALES:
            stronger = dmf.with_overrides({"clutch.clamp_load_n": [f * scale for f in dmf["clutch.clamp_load_n"]]})
            s = launch(stronger, LAUNCHES[title])
            print(f"  {title}, dmf, the clutch {scale:g} x as strong ({scale * capacity / engine_max:.2f} x the engine's "
                  f"maximum): peak damper torque {s['peak_nm']:.1f} N*m = {s['peak_nm'] / engine_max:.2f} x, the lock at "
                  f"{s['lock_s']:.3f} s, the engine up to {s['engine_max_rpm']:.0f} rpm")
    speed(dmf, disc)
    if args.quick:
        return
    identify(dmf)
    print(f"loops at speed (bench, {LOOP_STROKE[0]:g} -> {LOOP_STROKE[1]:g} rad, 2 Hz, last of 3 cycles), dmf:")
    at_speed = loops(dmf)
    for row in at_speed:
        print(f"  {row['rpm']:5.0f} rpm: area {row['area_j']:7.2f} J, thickness at mid-stroke {row['thickness_nm']:6.2f} "
              f"N*m, peak {row['peak_nm']:6.1f} N*m, {row['sliding_coils']} of {row['coils']} outer coils sliding, "
              f"{row['inner_sliding']} of {row['inner_coils']} inner")
    print("  without the control plate:", ", ".join(f"{row['rpm']:.0f} rpm {row['area_j']:.2f} J" for row in loops(no_plate)))
    for row in loops(dmf, LOCK_UP_RPM):
        print(f"  {row['rpm']:5.0f} rpm: {row['sliding_coils']} of {row['coils']} outer coils sliding, "
              f"{row['inner_sliding']} of {row['inner_coils']} inner; element 1 (primary's end) to J, then the "
              f"inner spring's: {row['pattern']}")
    print(f"isolation, gearbox input's 2nd-order speed amplitude in gear {GEAR}, 50 N*m "
          f"({dmf['engine.amplitudes_nm'][0]:g} N*m of 2nd order on both): rpm, time domain / linear")
    table = {"dmf": [], "disc": [], "no_plate": []}
    for rpm in ISOLATION_RPM:
        a = isolation(dmf, rpm)
        b = isolation(disc, rpm)
        bare = isolation(no_plate, rpm)
        table["dmf"].append(a)
        table["disc"].append(b)
        table["no_plate"].append(bare)
        print(f"  {rpm:5.0f} rpm: dmf {a[0]:7.3f} / {a[1]:7.3f}, clutch disc {b[0]:7.3f} / {b[1]:7.3f}, "
              f"dmf / disc {a[0] / b[0]:.3f}; dmf without the plate {bare[0]:7.3f} / {bare[1]:7.3f}, / disc "
              f"{bare[0] / b[0]:.3f}")
    smooth = dmf.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
                                 "control_plate.enabled": False})
    if args.picture is not None:
        from clutch_damper_ros.visual.figures import dmf_figure, dmf_passage_figure

        dmf_figure(c, {"DMF": [(r, a[0]) for r, a in zip(ISOLATION_RPM, table["dmf"])],
                       "DMF without the plate": [(r, a[0]) for r, a in zip(ISOLATION_RPM, table["no_plate"])],
                       "clutch disc": [(r, b[0]) for r, b in zip(ISOLATION_RPM, table["disc"])]}, args.picture)
        dmf_passage_figure(at_speed, {name: (s["time_s"], s["twist_rad"]) for name, s in starts.items()},
                           args.picture.with_name(args.picture.stem + "_passage.png"))
    print("isolation, dmf with the coils' friction and the plate off: rpm, time domain / linear")
    for rpm in ISOLATION_RPM:
        a = isolation(smooth, rpm)
        print(f"  {rpm:5.0f} rpm: {a[0]:7.3f} / {a[1]:7.3f} ({a[0] / a[1] - 1:+.2%})")


if __name__ == "__main__":
    main()
