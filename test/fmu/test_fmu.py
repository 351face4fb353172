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
    # stop_time / 500, refused with a fatal status)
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


def test_a_reset_fmu_runs_the_same_again(fmu):
    first, second = run_importer("fmpy", fmu, 1e-2, twice=True)["runs"]
    assert first["torque"] == second["torque"]


def test_a_communication_step_that_is_not_a_whole_number_of_steps_is_refused(fmu, tmp_path, capsys):
    with pytest.raises(RuntimeError, match=r"communication_step_s = 0.0003 s is not a whole number of integrator steps"):
        run_importer("fmpy", fmu, 3e-4)
    assert main(["fmu", "--communication-step", "3e-4", "--out", str(tmp_path)]) == 2
    assert "not a whole number of integrator steps" in capsys.readouterr().err


@pytest.mark.parametrize("step, bound", [(2.5e-4, 0.5), (1e-3, 5.0)])
def test_the_damper_alone_driven_by_a_full_runs_speeds_gives_its_torque(tmp_path, step, bound):
    """The damper-only FMU, in fmpy, fed the paper run's flange speeds (each step's mean, held):
    the run's damper torque, to 0.32 N*m at 0.25 ms (0.09 in fixed steps: the rest is the error
    control's tolerance, 0.01 N*m + 1e-3 of the torque a step) and 3.5 N*m at 1 ms (the coils ring
    at the speed steps; measured), the peak within 0.1 N*m either way."""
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


def test_an_fmi_3_fmu_validates_and_gives_the_kernels_torque(tmp_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    path = build_fmu(load_parameters(), tmp_path, fmi_version=3)
    assert path.name == "ClutchDamperFmi3.fmu" and validate_fmu(str(path)) == []
    assert read_model_description(str(path)).fmiVersion == "3.0"
    run = run_importer("fmpy-simulate", path, 1e-2)["runs"][0]
    kernel, _ = kernel_tip_in(load_parameters(), 1e-2)
    assert np.abs(np.array(run["torque"]) - kernel).max() < 1e-9
