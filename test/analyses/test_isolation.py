"""Engine-order excitation and isolation: closed forms, time domain against the linear response,
the discrete model between its limits, and bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.cli import main
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.analyses.isolation import continuous_system, order_amplitude, steady_response
from clutch_damper_ros.analyses.linear import operating_point, variant_parameters
from test.analyses.test_linear import neutral_matrices


def test_the_order_amplitude_of_a_known_signal_is_exact():
    theta = np.linspace(0.0, 37.0, 4001) ** 1.1  # a crank angle at a varying speed
    t = np.linspace(0.0, 0.5, theta.size)
    y = 3.0 + 0.7 * t + 1.25 * np.cos(2.0 * theta + 0.4) + 0.3 * np.cos(4.0 * theta)
    assert order_amplitude(theta, t, y, 2.0) == pytest.approx(1.25, rel=1e-3)


def test_the_pulsation_closes_the_energy_ledger_and_leaves_the_mean(params):
    pulsed = params.with_overrides({"engine.pulsation": True, "integrator.time_step_s": 2.5e-4})  # rows of 0.25 ms
    run = run_scenario(pulsed, paper_step(pulsed), record_interval_s=2.5e-4)
    residual = np.abs(run.energy_residual_j()).max() / run.ledger["input_work_j"][-1]
    assert residual < 1e-6  # measured 1.3e-7
    swing = run.engine_torque_nm[run.time_s > 0.1] - 100.0
    assert swing.max() == pytest.approx(60.0, rel=0.01) and swing.min() == pytest.approx(-60.0, rel=0.01)
    assert not load_parameters()["engine.pulsation"]  # the paper run is unchanged by default


def _closed_form_frf(p, omega: float) -> np.ndarray:
    """Speed amplitudes of pump, turbine and gearbox in neutral for a unit engine torque at
    omega, from M, C, K written out (test_linear.neutral_matrices): j w (K - w^2 M + j w C)^-1 e_pump."""
    inertia, C, K = neutral_matrices(p)
    angles = np.linalg.solve(K - omega ** 2 * inertia + 1j * omega * C, np.eye(6)[0])
    return np.abs(1j * omega * angles[:3])


@pytest.mark.parametrize("frequency_hz", [5.0, 16.0, 60.0, 104.0, 200.0])
def test_the_linear_response_is_the_closed_form_one(params, frequency_hz):
    p = variant_parameters(params, "conventional")
    a, b = continuous_system(operating_point(p, 0, 11.1111111, 0.0, settle_s=0.0))
    omega = 2.0 * math.pi * frequency_hz
    response = np.linalg.solve(1j * omega * np.eye(a.shape[0]) - a, b)
    n = a.shape[0] // 2
    got = np.abs(response[[n + 0, n + 1, n + 2]])
    np.testing.assert_allclose(got, _closed_form_frf(p, omega), rtol=1e-6)


def _peak_rpm(rpm: np.ndarray, values: np.ndarray) -> float:
    """The peak of a sampled curve, by a parabola through its highest sample and the neighbours."""
    i = int(np.argmax(values))
    y0, y1, y2 = np.log(values[i - 1:i + 2])
    return float(rpm[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (rpm[1] - rpm[0]))


def test_on_the_conventional_model_time_domain_and_linear_agree(params):
    """Amplitude within 2 % over 1000-3500 rpm (order 2: up to 117 Hz) at the default step, the
    gap being the integrator's: it shrinks about fourfold when h halves.  The resonance of the
    isolation curve within 1 %."""
    p = variant_parameters(params, "conventional")
    rpm = np.linspace(2700.0, 3400.0, 15)
    rows = [steady_response(p, 3, r, 50.0, linear=True) for r in rpm]
    time_domain = np.array([r.transmissibility()[0] for r in rows])
    linear = np.array([r.transmissibility(linear=True)[0] for r in rows])
    assert _peak_rpm(rpm, time_domain) == pytest.approx(_peak_rpm(rpm, linear), rel=0.01)
    gaps = {}
    for h in (2.5e-4, 1.25e-4):
        q = p.with_overrides({"integrator.time_step_s": h, "integrator.error_control": False})
        gaps[h] = []
        for r in (1000.0, 2000.0, 3000.0, 3500.0):
            row = steady_response(q, 3, r, 50.0, linear=True)
            for point in ("engine", "gearbox", "wheels"):
                gaps[h].append(abs(row.speed_amplitude_rad_per_s[point][0] / row.linear_speed_amplitude_rad_per_s[point][0] - 1))
    assert max(gaps[2.5e-4]) < 0.02
    assert max(gaps[1.25e-4]) < 0.4 * max(gaps[2.5e-4])


def test_at_the_default_tolerance_time_domain_and_linear_agree_up_to_6000_rpm(params):
    """Issue 19: within 2 % at the defaults up to 6000 rpm (fixed 0.25 ms steps left 3.6 %)."""
    p = variant_parameters(params, "conventional")
    for r in (4000.0, 5000.0, 6000.0):
        row = steady_response(p, 3, r, 50.0, linear=True)
        gap = row.transmissibility()[0] / row.transmissibility(linear=True)[0] - 1.0
        assert abs(gap) < 0.02, (r, gap)  # measured -0.54 %, -0.59 %, -0.75 %


def test_a_slow_run_up_gives_the_steady_points(params):
    """Conventional, 200 rpm/s, order-tracked in 0.25 s windows: the steady points' transmissibility
    within 1 % away from the resonance (measured 0.3 %)."""
    from clutch_damper_ros.analyses.isolation import run_up

    p = variant_parameters(params, "conventional")
    rows = run_up(p, 3, 1500.0, 5200.0, 50.0, 200.0)
    assert rows[0].engine_speed_rpm < 1600.0 and rows[-1].engine_speed_rpm >= 5200.0
    rpm = np.array([r.engine_speed_rpm for r in rows])
    tr = np.array([r.transmissibility()[0] for r in rows])
    assert np.all(np.diff(rpm) > 0)
    for target in (2000.0, 5000.0):
        steady = steady_response(p, 3, target, 50.0).transmissibility()[0]
        assert np.interp(target, rpm, tr) == pytest.approx(steady, rel=0.01)


def test_the_discrete_model_lies_between_its_sliding_and_sticking_limits(params):
    for rpm in (1500.0, 3000.0, 5000.0):
        full = steady_response(params, 3, rpm, 50.0, linear=True)
        sliding = steady_response(variant_parameters(params, "discrete sliding"), 3, rpm, 50.0, linear=True)
        # at 5000 rpm the coils stick: the run is the sticking limit to 2e-4 (0.037948 against
        # 0.037941), which the linearisation's finite differences move in the fourth digit
        stuck = full.transmissibility(linear=True)[0]
        assert sliding.transmissibility(linear=True)[0] < full.transmissibility()[0] < stuck * 1.001


@pytest.mark.parametrize("argv, message", [
    (["isolation", "--rpm", "6000", "1000"], "needs 0 < low < high"),
    (["isolation", "--orders", "-2"], "argument --orders: -2: must be > 0"),  # where argparse reads it
    (["isolation", "--orders", "3"], "no amplitude for order 3"),
    (["isolation", "--orders", "2", "4", "--amplitudes-nm", "60"], "one amplitude > 0 per order"),
    (["isolation", "--gear", "0"], "neutral ties no engine speed"),
    (["isolation", "--run-up", "0"], "argument --run-up: 0: must be > 0"),
])
def test_bad_isolation_inputs_are_refused_with_a_clear_message(tmp_path, capsys, argv, message):
    try:
        code = main([*argv, "--out", str(tmp_path)])
    except SystemExit as refused:  # argparse's own exit, for a number it refuses as it parses
        code = refused.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_bad_engine_harmonics_in_the_parameter_file_are_refused(params):
    from clutch_damper_ros.model.parameters import ParameterError

    with pytest.raises(ParameterError, match="must have the same length"):
        params.with_overrides({"engine.orders": [2.0, 4.0]})
    with pytest.raises(ParameterError, match="engine.orders"):
        params.with_overrides({"engine.orders": [0.0]})


def test_the_excitation_converges_in_the_step_at_second_order(params):
    """Fixed steps of 0.25 and 0.125 ms, conventional model, 4000 rpm: the engine torque's order
    amplitude on the rows is A sinc(n w h / 2) (the step's mean, held), and the time domain's
    gap to the linear response falls by about 4 when the step halves (measured -2.04 % and
    -0.53 %: 3.8)."""
    p0 = variant_parameters(params, "conventional").with_overrides(
        {"engine.orders": [2.0], "engine.amplitudes_nm": [60.0], "engine.phases_rad": [0.0],
         "integrator.error_control": False})
    gaps = []
    for h in (2.5e-4, 1.25e-4):
        row = steady_response(p0.with_overrides({"integrator.time_step_s": h}), 3, 4000.0, 50.0, linear=True)
        half = 0.5 * 2.0 * row.engine_speed_rpm * 2.0 * math.pi / 60.0 * h
        assert row.torque_amplitude_nm["engine"][0] == pytest.approx(60.0 * math.sin(half) / half, rel=2e-4)
        gaps.append(row.transmissibility()[0] / row.transmissibility(linear=True)[0] - 1.0)
    assert 3.0 < gaps[0] / gaps[1] < 5.0, gaps


@pytest.mark.parametrize("rpm", [800.0, 3000.0])
def test_the_dual_mass_flywheels_coils_without_friction_respond_as_its_linear_model(rpm):
    """config/dmf.yaml: 36 coils per spring, the inner spring's 30 beyond 30 deg (not reached
    here: it floats in the window).  With the coils' friction and the plate off, the time domain
    is the linear response within 2 % (measured -0.25 % at 800 rpm, doc/dmf.md).  (With the
    plate on and no friction the floating inner spring rattles between the flange edges: +4 %.)"""
    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG

    dmf = load_parameters(DEFAULT_CONFIG.parent / "dmf.yaml").with_overrides(
        {"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0, "control_plate.enabled": False})
    response = steady_response(dmf, 3, rpm, 50.0, linear=True)
    k = response.orders.index(2.0)
    got, linear = response.speed_amplitude_rad_per_s["gearbox"][k], response.linear_speed_amplitude_rad_per_s["gearbox"][k]
    assert got == pytest.approx(linear, rel=0.02)
