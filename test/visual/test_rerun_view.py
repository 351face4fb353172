"""The Rerun view written to .rrd files, verified by `rerun rrd verify` and read back."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.visual.rerun_view import RerunError, RerunView, parse_mode
from test.visual.rrd import entities, series, table, verify

VIEW_ENTITIES = {
    "/torque", "/speeds", "/vehicle/speed",
    "/elements/displacement", "/elements/normal_force", "/spring/displacement", "/spring/normal_force",
    "/hysteresis/loop", "/status/gear", "/status/command_age", "/status/rejected_inputs", "/status/real_time_factor",
}


def _cli(*args: str) -> str:
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", *args], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    _cli("simulate", "--out", str(out), "--record", "--rerun", "save")
    return out


def test_simulate_writes_a_verified_rrd_with_every_entity_of_the_view(simulated):
    verify(simulated / "run.rrd")
    t = table(simulated / "run.rrd")
    assert VIEW_ENTITIES <= entities(t)
    names = [n for n in t.column("/torque:SeriesLines:names").to_pylist() if n][0]
    assert names == ["damper torque, pump side [N·m]", "damper torque, turbine side [N·m]",
                     "engine torque applied [N·m]"]  # named once, with units
    speeds = [n for n in t.column("/speeds:SeriesLines:names").to_pylist() if n][0]
    assert speeds == ["engine [rpm]", "turbine [rpm]", "gearbox [rpm]", "wheel_left x G [rpm]", "wheel_right x G [rpm]",
                      "vehicle x G [rpm]"]


def test_the_values_read_back_are_the_model_outputs(simulated):
    params = load_parameters()
    result = run_scenario(params, paper_step(params))
    t = table(simulated / "run.rrd")
    times, torque = series(t, "/torque:Scalars:scalars")
    rows = np.rint(times / result.time_step_s).astype(int)
    every = int(round(1e-3 / result.time_step_s))  # simulate's output interval: 1 ms
    assert np.array_equal(rows, np.arange(0, len(result.time_s), every))
    np.testing.assert_allclose(torque, result.damper_torque_pump_side_nm[rows], rtol=0, atol=1e-9)
    _, turbine = series(t, "/torque:Scalars:scalars", 1)
    np.testing.assert_allclose(turbine, result.damper_torque_turbine_side_nm[rows], rtol=0, atol=1e-9)
    _, rpm = series(t, "/speeds:Scalars:scalars", 0)
    np.testing.assert_allclose(rpm, result.speeds_rad_per_s[rows, 0] * 30 / np.pi, rtol=1e-12)
    _, wheel = series(t, "/speeds:Scalars:scalars", 3)  # referred to the engine side: times G of 3rd
    ratio = params["gears.ratios"][2] * params["gears.final_drive_ratio"]
    np.testing.assert_allclose(wheel, result.speeds_rad_per_s[rows, 3] * ratio * 30 / np.pi, rtol=1e-12)
    loop = [v for v in t.column("/hysteresis/loop:Points2D:positions").to_pylist() if v]
    k_td = params["arc_spring.count"] * params["arc_spring.radius_m"] ** 2 * params["arc_spring.rate_n_per_m"]
    np.testing.assert_allclose([p[0][0] for p in loop[::50]], result.windup_rad[rows][::50] * k_td, rtol=1e-6)
    np.testing.assert_allclose([p[0][1] for p in loop[::50]], result.damper_torque_pump_side_nm[rows][::50],
                               rtol=1e-6)
    _, kmh = series(t, "/vehicle/speed:Scalars:scalars")
    assert kmh[0] == pytest.approx(40.0, rel=1e-6)
    x = t.column("/elements/displacement:Scalars:scalars").to_pylist()
    np.testing.assert_allclose([v for v in x if v][300], result.element_displacement_m[rows[300]] * 1e3, rtol=1e-12)


def test_a_recorded_bag_gives_the_same_view(simulated):
    _cli("replay", str(simulated / "bag"), "--rerun", "save")
    rrd = simulated / "bag.rrd"
    verify(rrd)
    from_bag, direct = table(rrd), table(simulated / "run.rrd")
    assert entities(from_bag) >= VIEW_ENTITIES - {f"/status/{k}" for k in ("gear", "command_age", "rejected_inputs",
                                                                            "real_time_factor")}
    assert entities(from_bag) - {"/events"} <= entities(direct)
    t_bag, torque_bag = series(from_bag, "/torque:Scalars:scalars")
    t_run, torque_run = series(direct, "/torque:Scalars:scalars")
    by_time = {round(t * 1e6): v for t, v in zip(t_run, torque_run)}
    assert len(t_bag) == 600
    np.testing.assert_allclose(torque_bag, [by_time[round(t * 1e6)] for t in t_bag], rtol=0, atol=1e-9)


def test_hysteresis_writes_one_view_per_loop(tmp_path):
    _cli("hysteresis", "--out", str(tmp_path), "--engine-speed-rpm", "2000", "--cycles", "1", "--rerun", "save")
    verify(tmp_path / "run.rrd")
    found = entities(table(tmp_path / "run.rrd"))
    assert {"/discrete_2000rpm/hysteresis/loop", "/conventional_2000rpm/hysteresis/loop",
            "/discrete_2000rpm/spring/normal_force"} <= found
    assert "/conventional_2000rpm/spring/normal_force" not in found  # no coil elements


def test_modes_are_checked_and_spawn_without_a_display_is_a_clear_error(tmp_path, monkeypatch):
    assert parse_mode(False) == "off"  # YAML's bare `off`
    with pytest.raises(RerunError, match="expected one of"):
        parse_mode("sometimes")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RerunError, match="needs a display"):
        RerunView("spawn", 10)
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--out", str(tmp_path),
                           "--duration", "0.01", "--rerun", "spawn"], capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")})
    assert done.returncode == 2 and "needs a display" in done.stderr


def test_serve_listens_on_loopback_until_interrupted(tmp_path):
    import signal
    import socket
    import time

    port = 20000 + __import__("os").getpid() % 20000
    proc = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--out", str(tmp_path),
                             "--duration", "0.05", "--rerun", "save+serve", "--rerun-port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = ""
        end = time.monotonic() + 120
        while "serving at" not in line and time.monotonic() < end and proc.poll() is None:
            line = proc.stdout.readline()
        assert f"serving at rerun+http://127.0.0.1:{port}/proxy" in line
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass  # a viewer elsewhere could connect here
    finally:
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, out
    verify(tmp_path / "run.rrd")  # file + live together


def test_the_dual_mass_flywheels_view_verifies_and_shows_its_nested_coils(tmp_path):
    """config/dmf.yaml (doc/dmf.md): the same view, one displacement per coil, the outer spring's
    36 and the inner spring's 30; along the spring the inner coils drawn where they sit inside
    the outer ones (spring/inner/...)."""
    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG, load_parameters

    dmf = load_parameters(DEFAULT_CONFIG.parent / "dmf.yaml")
    _cli("simulate", "--config", str(DEFAULT_CONFIG.parent / "dmf.yaml"), "--scenario", "engine_start",
         "--duration", "0.5", "--out", str(tmp_path), "--rerun", "save")
    verify(tmp_path / "run.rrd")
    t = table(tmp_path / "run.rrd")
    assert VIEW_ENTITIES | {"/spring/inner/displacement", "/spring/inner/normal_force"} <= entities(t)
    rows = [v for v in t.column("/elements/displacement:Scalars:scalars").to_pylist() if v]
    assert len(rows[-1]) == 36 + 30 and max(abs(x) for x in rows[-1][:36]) > 0.0  # the start has wound the springs
    outer = [v for v in t.column("/spring/displacement:Points2D:positions").to_pylist() if v][-1]
    inner = [v for v in t.column("/spring/inner/displacement:Points2D:positions").to_pylist() if v][-1]
    assert len(outer) == 36 and len(inner) == 30
    beta, spring = dmf.element_arc_angle_rad, dmf.nested_springs[0]
    # the inner spring's first coil half its free angle and one of its pitches in, in outer pitches
    assert inner[0][0] == pytest.approx((0.5 * spring.free_angle_rad + spring.element_arc_angle_rad) / beta, rel=1e-6)
    assert outer[0][0] < inner[0][0] < inner[-1][0] < outer[-1][0]  # inside the outer spring, shorter
