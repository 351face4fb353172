"""The FMU, built in the test run, in importers the project did not write: fmpy's validation and
its FMI 2.0 API, and libcosim (each run a process of its own), against the model itself."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.cli import main
from clutch_damper_ros.fmu.build import build_fmu
from clutch_damper_ros.fmu.measure import kernel_tip_in, run_importer
from clutch_damper_ros.model import load_parameters


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return build_fmu(load_parameters(), tmp_path_factory.mktemp("fmu"))


@pytest.fixture(scope="module")
def fmu3(tmp_path_factory):
    return build_fmu(load_parameters(), tmp_path_factory.mktemp("fmu3"), fmi_version=3)


def test_the_fmu_validates_in_fmpy(fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    names = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert names["engine_torque_nm"].causality == "input" and names["gear"].type == "Integer"
    assert names["element_10_normal_force_n"].causality == "output"
    assert names["arc_spring.rate_n_per_m"].causality == "parameter"
    assert float(names["arc_spring.rate_n_per_m"].start) == load_parameters()["arc_spring.rate_n_per_m"]
    # an importer's defaults take the one communication step the FMU accepts (fmpy's own was
    # stop_time / 500, refused)
    experiment = read_model_description(str(fmu)).defaultExperiment
    assert float(experiment.stepSize) == 1e-3 and float(experiment.stopTime) == 0.6


@pytest.mark.parametrize("step", [1e-3, 1e-2])
def test_fmpy_gives_the_kernels_damper_torque_at_every_communication_point(fmu, step):
    run = run_importer("fmpy", fmu, step)["runs"][0]
    kernel, _ = kernel_tip_in(load_parameters(), step)
    assert len(run["torque"]) == kernel.size == int(round(0.6 / step)) + 1
    assert np.abs(np.array(run["torque"]) - kernel).max() < 1e-9
    assert max(run["torque"]) > 140.0  # the tip-in's overshoot, not a quiet run


def test_libcosim_gives_the_kernels_damper_torque(fmu):
    run = run_importer("libcosim", fmu, 1e-3)["runs"][0]
    kernel, _ = kernel_tip_in(load_parameters(), 1e-3)
    assert np.abs(np.array(run["torque"]) - kernel[1:]).max() < 1e-9  # libcosim reports after each step


def test_a_parameter_set_through_fmi_changes_the_run_as_in_the_model(fmu):
    run = run_importer("fmpy", fmu, 1e-3, {"arc_spring.rate_n_per_m": 25000.0})["runs"][0]
    softer, _ = kernel_tip_in(load_parameters().with_overrides({"arc_spring.rate_n_per_m": 25000.0}), 1e-3)
    default, _ = kernel_tip_in(load_parameters(), 1e-3)
    assert np.abs(np.array(run["torque"]) - softer).max() < 1e-9
    assert np.abs(np.array(run["torque"]) - default).max() > 1.0


def test_the_clutch_inputs_open_and_close_the_clutch_in_fmpy(fmu):
    # open at rest in 1st: nothing holds the engine side, so it gains T_e / J_e while the disc stays
    run = run_importer("fmpy-clutch", fmu, 1e-3)
    params = load_parameters()
    J_e = params.driveline.engine_side_inertia_kg_m2
    t, slip = np.array(run["time_s"]), np.array(run["clutch_slip_rad_per_s"])
    opened = t <= 0.2 + 1e-9
    assert np.allclose(slip[opened], 30.0 / J_e * t[opened], rtol=1e-9)
    assert np.all(np.array(run["clutch_locked"])[opened] == 0.0) and run["clutch_locked"][-1] == 1.0
    # closed at 0.2 s: some of the engine side's 0.5 J_e w^2 (92 J) goes into heat, the rest on
    assert 0.0 == run["clutch_energy_j"][0] < run["clutch_energy_j"][-1] < 0.5 * J_e * slip[opened][-1] ** 2
    assert slip[-1] == 0.0


def test_a_reset_fmu_runs_the_same_again(fmu):
    first, second = run_importer("fmpy", fmu, 1e-2, twice=True)["runs"]
    assert first["torque"] == second["torque"]


def test_a_communication_step_that_is_not_a_whole_number_of_steps_is_refused(fmu, tmp_path, capsys):
    with pytest.raises(RuntimeError, match=r"communication_step_s = 0.0003 s is not a whole number of integrator steps"):
        run_importer("fmpy", fmu, 3e-4)
    assert main(["fmu", "--communication-step", "3e-4", "--out", str(tmp_path)]) == 2
    assert "not a whole number of integrator steps" in capsys.readouterr().err


@pytest.mark.parametrize("step, bound", [(2.5e-4, 0.5), (1e-3, 1.0)])
def test_the_damper_alone_driven_by_a_full_runs_speeds_gives_its_torque(tmp_path, step, bound):
    """The damper-only FMU, in fmpy, fed the paper run's flange speeds (each step's mean, held):
    the run's damper torque, to 0.19 N*m at 0.25 ms and 0.37 N*m at 1 ms (measured; the coils
    take the held speed's steps), the peak within 0.1 N*m either way."""
    from fmpy.validation import validate_fmu

    from clutch_damper_ros.fmu.measure import flange_speeds_of_a_run

    params = load_parameters().with_overrides({"integrator.time_step_s": step})  # the grid: the communication step
    path = build_fmu(params, tmp_path, damper_only=True)
    assert validate_fmu(str(path)) == [] and path.name == "ClutchDamperOnly.fmu"
    means, torque = flange_speeds_of_a_run(params, step)
    np.save(tmp_path / "speeds.npy", means)
    run = run_importer("fmpy-speeds", path, step, speeds_file=tmp_path / "speeds.npy")["runs"][0]
    out = np.array(run["torque"])
    assert out.size == torque.size
    assert np.abs(out - torque).max() < bound
    assert out.max() == pytest.approx(torque.max(), abs=0.1)


def test_an_fmi_3_fmu_validates_and_gives_the_kernels_torque(fmu3):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    path = fmu3
    assert path.name == "ClutchDamperFmi3.fmu" and validate_fmu(str(path)) == []
    assert read_model_description(str(path)).fmiVersion == "3.0"
    # the project's own binary (pythonfmu3's aborted about 1 run in 4 at exit): every run exits 0
    run = run_importer("fmpy-simulate", path, 1e-2)["runs"][0]
    kernel, _ = kernel_tip_in(load_parameters(), 1e-2)
    assert np.abs(np.array(run["torque"]) - kernel).max() < 1e-9
    import ctypes
    import subprocess
    import sys
    import zipfile

    from clutch_damper_ros.fmu.native import fmi_library

    with zipfile.ZipFile(path) as z:
        assert z.read("binaries/x86_64-linux/ClutchDamperFmi3.so") == fmi_library().read_bytes()
    library = ctypes.CDLL(str(fmi_library()))
    for name in FMI3_FUNCTIONS:
        assert hasattr(library, "fmi3" + name), name
    library.fmi3GetVersion.restype = ctypes.c_char_p
    assert library.fmi3GetVersion() == b"3.0"
    script = ("import sys; from fmpy import simulate_fmu; "
              "r = simulate_fmu(sys.argv[1], stop_time=0.05); print(float(r['damper_torque_pump_side_nm'][-1]))")
    codes = [subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, timeout=120).returncode
             for _ in range(6)]
    assert codes == [0] * 6


# every function of the FMI 3.0 standard (fmi3FunctionTypes.h), for all three interface types
FMI3_FUNCTIONS = (
    "GetVersion", "SetDebugLogging", "InstantiateModelExchange", "InstantiateCoSimulation",
    "InstantiateScheduledExecution", "FreeInstance", "EnterInitializationMode", "ExitInitializationMode",
    "EnterEventMode", "Terminate", "Reset", "GetFloat32", "GetFloat64", "GetInt8", "GetUInt8", "GetInt16", "GetUInt16",
    "GetInt32", "GetUInt32", "GetInt64", "GetUInt64", "GetBoolean", "GetString", "GetBinary", "GetClock", "SetFloat32",
    "SetFloat64", "SetInt8", "SetUInt8", "SetInt16", "SetUInt16", "SetInt32", "SetUInt32", "SetInt64", "SetUInt64",
    "SetBoolean", "SetString", "SetBinary", "SetClock", "GetNumberOfVariableDependencies", "GetVariableDependencies",
    "GetFMUState", "SetFMUState", "FreeFMUState", "SerializedFMUStateSize", "SerializeFMUState",
    "DeserializeFMUState", "GetDirectionalDerivative", "GetAdjointDerivative", "EnterConfigurationMode",
    "ExitConfigurationMode", "GetIntervalDecimal", "GetIntervalFraction", "GetShiftDecimal", "GetShiftFraction",
    "SetIntervalDecimal", "SetIntervalFraction", "SetShiftDecimal", "SetShiftFraction", "EvaluateDiscreteStates",
    "UpdateDiscreteStates", "EnterContinuousTimeMode", "CompletedIntegratorStep", "SetTime", "SetContinuousStates",
    "GetContinuousStateDerivatives", "GetEventIndicators", "GetContinuousStates", "GetNominalsOfContinuousStates",
    "GetNumberOfEventIndicators", "GetNumberOfContinuousStates", "EnterStepMode", "GetOutputDerivatives", "DoStep",
    "ActivateModelPartition",
)


def test_the_linux_binary_is_the_projects_own_and_serves_every_fmi_2_function(fmu):
    import ctypes
    import zipfile

    from clutch_damper_ros.fmu.native import fmi_library

    with zipfile.ZipFile(fmu) as z:
        binary = z.read("binaries/linux64/ClutchDamper.so")
    assert binary == fmi_library().read_bytes()
    library = ctypes.CDLL(str(fmi_library()))
    for name in ("GetTypesPlatform", "GetVersion", "SetDebugLogging", "Instantiate", "FreeInstance", "SetupExperiment",
                 "EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset", "GetReal", "GetInteger",
                 "GetBoolean", "GetString", "SetReal", "SetInteger", "SetBoolean", "SetString", "GetFMUstate",
                 "SetFMUstate", "FreeFMUstate", "SerializedFMUstateSize", "SerializeFMUstate", "DeSerializeFMUstate",
                 "GetDirectionalDerivative", "SetRealInputDerivatives", "GetRealOutputDerivatives", "DoStep",
                 "CancelStep", "GetStatus", "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus", "GetStringStatus"):
        assert hasattr(library, "fmi2" + name), name
    library.fmi2GetVersion.restype = ctypes.c_char_p
    assert library.fmi2GetVersion() == b"2.0"


def test_single_loads_in_fresh_processes_all_exit_0(fmu):
    """Issue 21: fmpy's simulate_fmu with only a stop time, each run a process of its own; with
    pythonfmu 0.7.0's binary 8 to 15 of 15 such runs aborted at exit.  50 runs:
    doc/scripts/measure_fmu_exits.py."""
    import subprocess
    import sys

    script = ("import sys; from fmpy import simulate_fmu; "
              "r = simulate_fmu(sys.argv[1], stop_time=0.05); print(float(r['damper_torque_pump_side_nm'][-1]))")
    codes = [subprocess.run([sys.executable, "-c", script, str(fmu)], capture_output=True, timeout=120).returncode
             for _ in range(8)]
    assert codes == [0] * 8


def test_a_hundred_load_simulate_free_cycles_in_one_process(fmu):
    result = run_importer("fmpy-cycles", fmu, 1e-3, extra=("100",))
    assert result["all_equal"] and result["first"] == result["last"]
    resident = result["resident_mb"]
    # measured 172.1 MB after 10 cycles, 173.2 after 100 (fmpy with a minimal FMU grows as much)
    assert resident[-1] - resident[9] < 5.0, resident[::10]


def test_two_instances_at_once_each_run_as_alone(fmu):
    result = run_importer("fmpy-pair", fmu, 1e-3)
    (a, b), (a_alone, b_alone) = result["together"], result["alone"]
    assert a == a_alone and b == b_alone  # bit for bit
    kernel, _ = kernel_tip_in(load_parameters(), 1e-3)
    assert np.abs(np.array(a) - kernel[:len(a)]).max() < 1e-9  # 100 N*m: the model's own run
    assert max(b) < 0.7 * max(a)  # 60 N*m: a different run, not a copy


def test_two_fmi_3_instances_at_once_each_run_as_alone(fmu3):
    result = run_importer("fmpy-pair", fmu3, 1e-3)
    (a, b), (a_alone, b_alone) = result["together"], result["alone"]
    assert a == a_alone and b == b_alone  # bit for bit
    kernel, _ = kernel_tip_in(load_parameters(), 1e-3)
    assert np.abs(np.array(a) - kernel[:len(a)]).max() < 1e-9
    assert max(b) < 0.7 * max(a)


def test_libcosim_refuses_an_fmi_3_fmu_with_a_reason_instead_of_crashing(fmu3):
    """libcosim reads FMI 1.0 and 2.0 only (its issue #741); libcosimpy 0.0.6 handed an FMI 3.0
    FMU dies of SIGSEGV, so the importer checks the version first."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.fmu.importers", "libcosim", str(fmu3), "0.01"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1 and "FMI 1.0 and 2.0 only" in done.stderr, (done.returncode, done.stderr[-500:])


def test_fmpy_and_libcosim_one_after_the_other_in_one_process(fmu):
    first, second = run_importer("fmpy-then-libcosim", fmu, 1e-3)["runs"]
    kernel, _ = kernel_tip_in(load_parameters(), 1e-3)
    assert np.abs(np.array(first["torque"]) - kernel).max() < 1e-9
    assert np.abs(np.array(second["torque"]) - kernel[1:]).max() < 1e-9


def test_the_dual_mass_flywheels_fmu_gives_its_kernels_torque_in_fmpy(tmp_path):
    """config/dmf.yaml (doc/dmf.md): 36 coils per spring, the stage list's inertias as parameters."""
    from fmpy import read_model_description

    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG

    dmf = load_parameters(DEFAULT_CONFIG.parent / "dmf.yaml")
    fmu = build_fmu(dmf, tmp_path)
    names = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert "element_36_normal_force_n" in names and "element_37_normal_force_n" not in names
    assert float(names["driveline.secondary_flywheel.inertia_kg_m2"].start) == 0.075
    run = run_importer("fmpy", fmu, 1e-3)["runs"][0]
    kernel, _ = kernel_tip_in(dmf, 1e-3)
    assert np.abs(np.array(run["torque"]) - kernel).max() < 1e-9
