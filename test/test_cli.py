"""The clutch-damper command end to end: files written, bad input refused with exit code 2."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys

import pytest
import yaml

from clutch_damper_ros.analyses.calibration import write_yaml_value
from clutch_damper_ros.cli import main
from clutch_damper_ros.model.parameters import DEFAULT_CONFIG, load_parameters

PNG = b"\x89PNG\r\n\x1a\n"


def test_simulate_writes_summary_and_figures(tmp_path):
    assert main(["simulate", "--scenario", "paper_step", "--out", str(tmp_path), "--duration", "0.25"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("peak_damper_torque_nm", "peak_time_s", "final_damper_torque_nm", "engine_speed_rpm_initial",
                "vehicle_speed_kmh_initial", "model", "elements", "time_step_s"):
        assert key in summary
    assert summary["vehicle_speed_kmh_initial"] == pytest.approx(40.0, abs=0.01)
    assert summary["peak_damper_torque_nm"] == pytest.approx(145.0, abs=3.0)
    for name in ("speeds.png", "damper_torque.png", "element_displacements.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG


def test_hysteresis_writes_one_entry_per_loop(tmp_path):
    assert main(["hysteresis", "--out", str(tmp_path), "--engine-speed-rpm", "1500", "--cycles", "1"]) == 0
    loops = json.loads((tmp_path / "hysteresis.json").read_text())["loops"]
    assert [loop["model"] for loop in loops] == ["discrete", "conventional"]
    for loop in loops:
        assert set(loop) >= {"model", "engine_speed_rpm", "loop_area_j", "shape_ratio",
                             "equivalent_stiffness_nm_per_rad", "equivalent_damping_nms_per_rad"}
    assert (tmp_path / "hysteresis.png").read_bytes()[:8] == PNG


def test_bad_config_exits_non_zero_naming_the_key(tmp_path):
    document = yaml.safe_load(DEFAULT_CONFIG.read_text())
    document["clutch_damper"]["ros__parameters"]["arc_spring"]["mass_kg"] = -0.1
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(document))
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--config", str(bad),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "arc_spring.mass_kg" in done.stderr and str(bad) in done.stderr
    assert not (tmp_path / "o" / "summary.json").exists()
    assert main(["simulate", "--set", "arc_spring.elements=0", "--out", str(tmp_path / "o")]) == 2
    assert main(["simulate", "--set", "paper_step.gear=8", "--out", str(tmp_path / "o")]) == 2


def test_calibration_writes_back_the_value_it_found(tmp_path):
    config = tmp_path / "cfg.yaml"
    shutil.copy(DEFAULT_CONFIG, config)
    assert main(["calibrate", "--config", str(config), "--write", str(config), "--target-nm", "150",
                 "--low", "30", "--high", "120", "--duration", "0.3"]) == 0
    found = load_parameters(config)
    assert found["driveline.drive_shafts.damping_nms_per_rad"] != load_parameters()["driveline.drive_shafts.damping_nms_per_rad"]
    assert "CALIBRATED" in config.read_text()  # the comment survived
    again = found.with_overrides({"integrator.time_step_s": found["integrator.time_step_s"]})
    from clutch_damper_ros.analyses.calibration import peak_for
    assert peak_for(again, "driveline.drive_shafts.damping_nms_per_rad", again["driveline.drive_shafts.damping_nms_per_rad"], 0.3) == pytest.approx(150.0, abs=0.05)


def test_write_yaml_value_targets_the_right_section(tmp_path):
    config = tmp_path / "cfg.yaml"
    shutil.copy(DEFAULT_CONFIG, config)
    write_yaml_value(config, "driveline.tyres.damping_nms_per_rad", 123.0)
    p = load_parameters(config)
    assert p["driveline.tyres.damping_nms_per_rad"] == 123.0
    assert p["driveline.drive_shafts.damping_nms_per_rad"] == load_parameters()["driveline.drive_shafts.damping_nms_per_rad"]


def test_bench_prints_and_writes_its_table(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--elements-list", "3", "--speeds-rpm", "2354", "--duration", "0.08", "--repeats", "1",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert {row["integrator"].split()[0] for row in rows} == {"kernel", "solve_ivp", "reference"}
    kernel = rows[0]
    assert set(kernel) >= {"integrator", "elements", "engine_speed_rpm", "real_time_factor", "peak_error_rel"}
    assert kernel["real_time_factor"] > 10 * rows[1]["real_time_factor"]
    assert "speed-up" in capsys.readouterr().out
    scenarios = {row["scenario"]: row for row in json.loads(out.read_text())["scenarios"]}
    assert set(scenarios) == {"engine_start", "idle", "idle_in_gear", "launch", "stall"}
    assert scenarios["launch"]["locks"] == 1 and scenarios["launch"]["clutch_energy_j"] > 500.0
    assert scenarios["engine_start"]["clutch_energy_j"] == 0.0 and all(r["real_time_factor"] > 1.0 for r in scenarios.values())


def test_a_launch_key_out_of_range_on_the_command_line_is_refused_by_name(tmp_path, capsys):
    assert main(["simulate", "--scenario", "launch", "--set", "launch.pedal=1.5", "--out", str(tmp_path / "x")]) == 2
    assert "launch.pedal" in capsys.readouterr().err


def test_an_overlay_on_the_command_line_is_the_same_as_setting_its_keys(tmp_path):
    overlay = tmp_path / "fitted.yaml"
    overlay.write_text("clutch_damper:\n  ros__parameters:\n    arc_spring:\n      rate_n_per_m: 25000.0\n")
    assert main(["simulate", "--overlay", str(overlay), "--duration", "0.3", "--out", str(tmp_path / "a")]) == 0
    assert main(["simulate", "--set", "arc_spring.rate_n_per_m=25000.0", "--duration", "0.3",
                 "--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["peak_damper_torque_nm"] == b["peak_damper_torque_nm"] != pytest.approx(145.0, abs=0.5)
    assert str(overlay) in a["config"]


def test_the_top_level_help_and_every_command_help_print(capsys):
    """The first thing a new user runs: argparse reads a bare % in a help string as a format code."""
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    commands = [name for name in ("simulate", "hysteresis", "bench", "identify", "sweep", "fmu") if name in text]
    assert len(commands) == 6
    for name in commands:
        with pytest.raises(SystemExit) as done:
            main([name, "--help"])
        assert done.value.code == 0
    capsys.readouterr()
    for name, shown in (("simulate", "drive_cycle_3rd"), ("simulate", "(default out/simulate)"),
                        ("hysteresis", "(default 1000 2000 4000)"), ("hysteresis", "bench.cycles"),
                        ("fmu", "(default 2)")):
        with pytest.raises(SystemExit):
            main([name, "--help"])
        assert shown in capsys.readouterr().out, (name, shown)


def _numeric_options():
    """(command, option, checker, nargs) of every option of every command that takes a number."""
    from clutch_damper_ros.cli import build_parser
    from clutch_damper_ros.cli.numbers import Number

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    found = []
    for command, parser in sub.choices.items():
        for action in parser._actions:
            assert action.type not in (int, float) or action.choices, f"{command} {action.option_strings}: unchecked"
            if isinstance(action.type, Number):
                found.append((command, action.option_strings[-1], action.type, action.nargs))
    return found


def test_every_numeric_option_of_every_command_refuses_a_bad_value_with_exit_2(capsys):
    options = _numeric_options()
    assert len(options) > 50 and len({c for c, *_ in options}) >= 14
    for command, option, checker, nargs in options:
        count = nargs if isinstance(nargs, int) else 1
        for bad in {checker.bad, "nan", "inf", "x"}:
            with pytest.raises(SystemExit) as done:
                main([command, option, *[bad] * count])
            assert done.value.code == 2, (command, option, bad)
            err = capsys.readouterr().err
            assert f"argument {option}" in err and bad in err, (command, option, bad, err)


def test_the_numbers_a_new_user_tried_are_refused_in_a_fresh_process_without_a_traceback(tmp_path):
    for args in (["simulate", "--duration", "-1"], ["simulate", "--duration", "0"], ["hysteresis", "--cycles", "0"],
                 ["hysteresis", "--frequency-hz", "-2", "--cycles", "1"], ["hysteresis", "--amplitude-rad", "-0.3"],
                 ["hysteresis", "--engine-speed-rpm", "-1000"], ["modes", "--vehicle-speed-kmh", "-40"]):
        done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", *args, "--out", str(tmp_path / "o")],
                              capture_output=True, text=True)
        assert done.returncode == 2 and "Traceback" not in done.stderr, (args, done.stderr)
        assert f"argument {args[1]}: {args[2]}: must be" in done.stderr, (args, done.stderr)
    assert not (tmp_path / "o").exists()


def test_design_controller_writes_the_schedule_the_closed_loop_takes_and_refuses_a_blind_observer(tmp_path, capsys):
    assert main(["design-controller", "--gears", "3", "--out", str(tmp_path)]) == 0
    from clutch_damper_ros.control.design import load_schedule

    assert sorted(load_schedule(tmp_path / "schedule.json").gears) == [3]
    report = json.loads((tmp_path / "report.json").read_text())
    third = report["gears"]["3"]
    assert third["designed"]["peak_damper_torque_nm"] < third["open_loop"]["peak_damper_torque_nm"] - 40.0
    assert "| 3 |" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "step_responses.png").stat().st_size > 10_000
    assert "gear 3:" in capsys.readouterr().out
    assert main(["design-controller", "--gears", "3", "--measure", "twist", "--out", str(tmp_path / "blind")]) == 2
    assert "cannot see the car's rolling" in capsys.readouterr().err
