"""Run the FMU on the paper's tip-in in an importer the project did not write: fmpy or libcosim.

``python -m clutch_damper_ros.fmu.importers fmpy|libcosim FMU STEP [KEY=VALUE ...]`` (or
``fmpy-speeds FMU STEP SPEEDS.npy`` for the damper-only FMU) prints one
JSON line: the damper torque at every communication point (t = 0 first) and the wall time of
the stepping alone (instantiation and initialisation apart).  Each run is its own process, as
in the tools that import FMUs; the exit status is not the test's (pythonfmu 0.7.0's wrapper
releases its interpreter holder twice at exit: doc/fmu.md, "Known defect").

With ``--twice`` (fmpy) the FMU is reset after the run and run again; both runs are printed.
``fmpy-cycles FMU STEP N``: N load-simulate-free cycles in one process; ``fmpy-pair FMU STEP``:
two instances at once, stepped alternately, then each alone; ``fmpy-then-libcosim FMU STEP``:
both importers in one process, one after the other; ``fmpy-clutch FMU STEP``: the clutch opened
and closed at rest in 1st.
"""

from __future__ import annotations

import json
import sys
import time

TORQUE = "damper_torque_pump_side_nm"


def _tip_in_torque(t: float) -> float:
    return 100.0 if t >= 0.05 - 1e-12 else 0.0


def run_fmpy(path: str, step: float, starts: dict[str, float], twice: bool = False) -> dict:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(path)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="damper")
    fmu.instantiate(loggingOn=True)  # the FMU's own messages (a refused step says why) reach stdout
    runs = []
    for _ in range(2 if twice else 1):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["communication_step_s"]], [step])
        for key, value in starts.items():
            fmu.setReal([vr[key]], [value])
        fmu.exitInitializationMode()
        out = [fmu.getReal([vr[TORQUE]])[0]]
        n = int(round(0.6 / step))
        started = time.perf_counter()
        for k in range(n):
            fmu.setReal([vr["engine_torque_nm"]], [_tip_in_torque(k * step)])
            fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            out.append(fmu.getReal([vr[TORQUE]])[0])
        runs.append({"torque": out, "stepping_wall_s": time.perf_counter() - started})
        fmu.terminate()
        fmu.reset()  # from terminated: the state right after instantiation (FMI 2.0 s4.2.4)
    fmu.freeInstance()
    return {"runs": runs}


def run_fmpy_simulate(path: str, step: float) -> dict:
    """fmpy's own driver (`simulate_fmu`), which reads FMI 2.0 and 3.0 alike: the tip-in."""
    import numpy as np
    from fmpy import simulate_fmu

    signal = np.array([(0.0, 0.0), (0.05, 0.0), (0.05, 100.0), (0.6, 100.0)],
                      dtype=[("time", np.float64), ("engine_torque_nm", np.float64)])
    started = time.perf_counter()
    result = simulate_fmu(path, stop_time=0.6, step_size=step, output_interval=step, input=signal, output=[TORQUE],
                          start_values={"communication_step_s": step})
    return {"runs": [{"torque": [float(x) for x in result[TORQUE]], "stepping_wall_s": time.perf_counter() - started}]}


def run_fmpy_speeds(path: str, step: float, speeds_file: str) -> dict:
    """The damper-only FMU driven by flange speeds held over each step (an .npy of shape (n, 2):
    pump, turbine, rad/s)."""
    import numpy as np

    speeds = np.load(speeds_file)
    fmu, vr = _initialising_fmu2(path, "damper")
    fmu.setReal([vr["communication_step_s"], vr["pump_speed_rad_per_s"], vr["turbine_speed_rad_per_s"]],
                [step, float(speeds[0, 0]), float(speeds[0, 1])])
    fmu.exitInitializationMode()
    out = [fmu.getReal([vr[TORQUE]])[0]]
    started = time.perf_counter()
    for k, (pump, turbine) in enumerate(speeds):
        fmu.setReal([vr["pump_speed_rad_per_s"], vr["turbine_speed_rad_per_s"]], [float(pump), float(turbine)])
        fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
        out.append(fmu.getReal([vr[TORQUE]])[0])
    wall = time.perf_counter() - started
    fmu.terminate()
    fmu.freeInstance()
    return {"runs": [{"torque": out, "stepping_wall_s": wall}]}


def run_libcosim(path: str, step: float, starts: dict[str, float]) -> dict:
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    description = read_model_description(path)
    if not description.fmiVersion.startswith(("1", "2")):
        # libcosim reads FMI 1.0 and 2.0 only (its issue #741, open); libcosimpy 0.0.6 crashes
        # (SIGSEGV) on an FMI 3.0 FMU instead of refusing it
        raise SystemExit(f"libcosim cannot import an FMI {description.fmiVersion} FMU ({path}): it reads FMI 1.0 "
                         "and 2.0 only; build one with --fmi 2")
    vr = {v.name: v.valueReference for v in description.modelVariables}
    execution = CosimExecution.from_step_size(step_size=int(round(step * 1e9)))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="damper"))
    execution.real_initial_value(index, vr["communication_step_s"], step)
    for key, value in starts.items():
        execution.real_initial_value(index, vr[key], value)
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    out = []
    n = int(round(0.6 / step))
    started = time.perf_counter()
    for k in range(n):
        manipulator.slave_real_values(index, [vr["engine_torque_nm"]], [_tip_in_torque(k * step)])
        execution.step()
        out.append(observer.last_real_values(index, [vr[TORQUE]])[0])
    return {"runs": [{"torque": out, "stepping_wall_s": time.perf_counter() - started, "first_point_s": step}]}


def _resident_mb() -> float:
    """This process's resident memory now, MB (/proc/self/status)."""
    for line in open("/proc/self/status", encoding="ascii"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run_fmpy_cycles(path: str, cycles: int) -> dict:
    """``cycles`` times in this process: load, instantiate, simulate 0.05 s, free and unload
    (fmpy's simulate_fmu with only a stop time: the FMU's default experiment); the first and the
    last run's torque and the resident memory after each cycle."""
    from fmpy import simulate_fmu

    torques, resident = [], []
    for _ in range(cycles):
        result = simulate_fmu(path, stop_time=0.05)
        torques.append([float(x) for x in result[TORQUE]])
        resident.append(_resident_mb())
    return {"first": torques[0], "last": torques[-1], "all_equal": all(t == torques[0] for t in torques),
            "resident_mb": resident}


def _stepped(fmu, vr, step: float, demand_nm: float, n: int):
    """One instance's tip-in to ``demand_nm`` as a generator: each next() steps it once and
    gives the torque after the step (FMI 2.0 or 3.0, by the slave's class)."""
    fmi3 = hasattr(fmu, "setFloat64")
    set_real = fmu.setFloat64 if fmi3 else fmu.setReal
    get_real = fmu.getFloat64 if fmi3 else fmu.getReal
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    set_real([vr["communication_step_s"]], [step])
    fmu.exitInitializationMode()
    yield get_real([vr[TORQUE]])[0]
    for k in range(n):
        set_real([vr["engine_torque_nm"]], [demand_nm * _tip_in_torque(k * step) / 100.0])
        fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
        yield get_real([vr[TORQUE]])[0]


def run_fmpy_pair(path: str, step: float, demands=(100.0, 60.0)) -> dict:
    """Two instances alive at once, stepped alternately with different demands; then each
    demand again in an instance of its own, in the same process (FMI 2.0 or 3.0)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    description = read_model_description(path)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    folder = extract(path)
    n = int(round(0.3 / step))

    def instance(name):
        if description.fmiVersion.startswith("3"):
            fmu = FMU3Slave(guid=description.instantiationToken, unzipDirectory=folder,
                            modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        else:
            fmu = FMU2Slave(guid=description.guid, unzipDirectory=folder,
                            modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(loggingOn=True)
        return fmu

    pair = [instance(f"damper_{k}") for k in range(len(demands))]
    runs = [_stepped(fmu, vr, step, d, n) for fmu, d in zip(pair, demands)]
    together = [[] for _ in demands]
    for _ in range(n + 1):
        for k, run in enumerate(runs):  # alternately: instance 0, then 1, then 0 ...
            together[k].append(next(run))
    for fmu in pair:
        fmu.terminate()
        fmu.freeInstance()
    alone = []
    for k, demand in enumerate(demands):
        fmu = instance(f"alone_{k}")
        alone.append(list(_stepped(fmu, vr, step, demand, n)))
        fmu.terminate()
        fmu.freeInstance()
    return {"together": together, "alone": alone}


def _initialising_fmu2(path: str, name: str):
    """An FMI 2.0 instance of ``path`` in fmpy, in initialisation mode from t = 0, and its value
    references by name."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(path)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, vr


def run_fmpy_clutch(path: str, step: float, engine_torque_nm: float = 30.0) -> dict:
    """At rest in 1st: the clutch open for 0.2 s under ``engine_torque_nm``, then closed for
    0.3 s; the clutch's outputs at every communication point."""
    fmu, vr = _initialising_fmu2(path, "clutch")
    fmu.setReal([vr["communication_step_s"], vr["paper_step.initial_vehicle_speed_m_per_s"]], [step, 0.0])
    fmu.setInteger([vr["gear"]], [1])
    fmu.exitInitializationMode()
    names = ["engine_speed_rad_per_s", "clutch_slip_rad_per_s", "clutch_torque_nm", "clutch_energy_j", "clutch_locked"]
    out = {name: [] for name in ["time_s"] + names}
    for k in range(int(round(0.5 / step))):
        fmu.setReal([vr["engine_torque_nm"], vr["clutch_engagement"]], [engine_torque_nm, 0.0 if k * step < 0.2 - 1e-12 else 1.0])
        fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
        out["time_s"].append((k + 1) * step)
        for name, value in zip(names, fmu.getReal([vr[n] for n in names])):
            out[name].append(value)
    fmu.terminate()
    fmu.freeInstance()
    return out


def main(argv: list[str]) -> int:
    tool, path, step = argv[0], argv[1], float(argv[2])
    twice = "--twice" in argv
    starts = {k: float(v) for k, v in (a.split("=", 1) for a in argv[3:] if "=" in a)}
    if tool == "fmpy-cycles":
        result = run_fmpy_cycles(path, int(argv[3]))
    elif tool == "fmpy-pair":
        result = run_fmpy_pair(path, step)
    elif tool == "fmpy-then-libcosim":
        result = {"runs": run_fmpy(path, step, starts)["runs"] + run_libcosim(path, step, starts)["runs"]}
    elif tool == "fmpy-speeds":
        result = run_fmpy_speeds(path, step, argv[3])
    elif tool == "fmpy-simulate":
        result = run_fmpy_simulate(path, step)
    elif tool == "fmpy-clutch":
        result = run_fmpy_clutch(path, step)
    else:
        result = run_fmpy(path, step, starts, twice) if tool == "fmpy" else run_libcosim(path, step, starts)
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
