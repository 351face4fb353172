"""Modes from the kernel's linearised step, against closed forms and against the simulated ringing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from clutch_damper_ros.cli import main
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.analyses.linear import (campbell, driveline_modes, modes, operating_point, step_jacobian,
                                               variant_parameters)


def neutral_matrices(p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K of the conventional powertrain in neutral, written out from doc/model.md s4 and the
    parameter file: pump -k_td- turbine -k_ts- gearbox, and the two wheels each -k_tyre- the
    vehicle (I_c = M r^2); drive shafts open.  Order: pump, turbine, gearbox, wheels, vehicle."""
    inertia = np.diag([(p["driveline.engine.inertia_kg_m2"] + p["driveline.flywheel.inertia_kg_m2"] + p["driveline.disc.inertia_kg_m2"]), p["driveline.hub.inertia_kg_m2"], p["driveline.gearbox.inertia_kg_m2"],
                       p["driveline.wheels.inertia_kg_m2"], p["driveline.wheels.inertia_kg_m2"],
                       p["vehicle.mass_kg"] * p["vehicle.tyre_radius_m"] ** 2])
    K, C = np.zeros((6, 6)), np.zeros((6, 6))
    for a, b, k, c in ((0, 1, p["conventional.stiffness_nm_per_rad"], p["conventional.damping_nms_per_rad"]),
                       (1, 2, p["driveline.input_shaft.stiffness_nm_per_rad"], p["driveline.input_shaft.damping_nms_per_rad"]),
                       (3, 5, p["driveline.tyres.stiffness_nm_per_rad"], p["driveline.tyres.damping_nms_per_rad"]),
                       (4, 5, p["driveline.tyres.stiffness_nm_per_rad"], p["driveline.tyres.damping_nms_per_rad"])):
        for M, x in ((K, k), (C, c)):
            M[a, a] += x
            M[b, b] += x
            M[a, b] -= x
            M[b, a] -= x
    return inertia, C, K


def _neutral_closed_form(p) -> np.ndarray:
    """Continuous eigenvalues of the neutral powertrain (neutral_matrices)."""
    inertia, C, K = neutral_matrices(p)
    Minv = np.linalg.inv(inertia)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ K, -Minv @ C]])
    s = np.linalg.eigvals(A)
    return np.sort_complex(s[np.abs(s) > 0.1])  # without the two free bodies' zeros


def test_the_conventional_powertrain_in_neutral_has_its_closed_form_eigenvalues(params):
    p = variant_parameters(params, "conventional")
    point = operating_point(p, 0, 11.1111111, 0.0, settle_s=0.0)
    expected = _neutral_closed_form(p)
    lam = np.linalg.eigvals(step_jacobian(point))
    s = (2.0 / point.sim.time_step_s) * (lam - 1.0) / (lam + 1.0)  # the linearisation's fixed step
    got = np.sort_complex(s[np.abs(s) > 0.1])
    assert got.size == expected.size == 8  # 2 oscillatory pairs, 4 overdamped (the tyres' 800 N*m*s/rad)
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    found = modes(point)
    assert [m.eigenvalue for m in found] == pytest.approx(sorted(expected[expected.imag > 0], key=lambda z: z.imag))
    for mode in found:  # the engine side moves alone: the drive shafts are open
        assert mode.inertias["engine"] + mode.inertias["turbine"] > 0.3
        assert max(mode.inertias["wheel_left"], mode.inertias["vehicle"]) < 1e-6


def test_frequencies_do_not_depend_on_the_step(params):
    """The kernel's step is trapezoidal in its linear part: the Tustin inverse is exact."""
    p = variant_parameters(params, "conventional")
    coarse = [m.damped_frequency_hz for m in modes(operating_point(p, 3, 11.1111111, 100.0))]
    fine = [m.damped_frequency_hz for m in modes(operating_point(p.with_overrides({"integrator.time_step_s": 1.25e-4}),
                                                          3, 11.1111111, 100.0))]
    np.testing.assert_allclose(coarse[:3], fine[:3], rtol=1e-4)


def _ringing_hz(result) -> float:
    """The frequency of the damper torque's ringing after the peak: a damped cosine fitted."""
    t0 = result.stats["peak_time_s"]
    keep = result.time_s >= t0
    t, y = result.time_s[keep] - t0, result.damper_torque_pump_side_nm[keep]

    def ring(t, a, decay, w, phase, c, slope):
        return a * np.exp(-decay * t) * np.cos(w * t + phase) + c + slope * t

    best = None
    for w0 in (20.0, 30.0, 40.0):
        popt, _ = curve_fit(ring, t, y, p0=[y[0] - y[-1], 5.0, w0, 0.0, y[-1], 0.0], maxfev=20000)
        err = float(np.sum((ring(t, *popt) - y) ** 2))
        if best is None or err < best[0]:
            best = (err, popt)
    return abs(best[1][2]) / (2 * math.pi)


def test_damped_and_undamped_frequencies_are_what_open_torsion_gives_for_the_same_driveline(params):
    # issue 20: openTorsion's modal analysis of this driveline (conventional damper, 3rd gear,
    # 40 km/h) gives 4.843 / 16.104 / 104.069 Hz damped and 4.949 / 17.298 / 104.754 Hz undamped
    found = driveline_modes(modes(operating_point(variant_parameters(params, "conventional"), 3, 11.1111111, 100.0)))
    assert [m.damped_frequency_hz for m in found[:3]] == pytest.approx([4.843, 16.104, 104.069], abs=2e-3)
    assert [m.undamped_frequency_hz for m in found[:3]] == pytest.approx([4.949, 17.298, 104.754], abs=2e-3)
    for m in found:
        assert m.damped_frequency_hz == pytest.approx(m.undamped_frequency_hz * math.sqrt(1.0 - m.damping_ratio ** 2))


def test_the_lowest_mode_is_the_ringing_after_the_paper_tip_in(params):
    """Conventional: the lowest mode at the tip-in's operating point (100 N*m, 40 km/h, 3rd)
    rings in the simulated run within 2 %.  Discrete: its stick-slip ringing lies between the
    sticking and the sliding limit."""
    lowest = {}
    for variant in ("conventional", "discrete sticking", "discrete sliding"):
        p = variant_parameters(params, variant)
        lowest[variant] = driveline_modes(modes(operating_point(p, 3, 11.1111111, 100.0)))[0].damped_frequency_hz
    conventional = params.with_overrides({"damper.model": "conventional"})
    ring = _ringing_hz(run_scenario(conventional, paper_step(conventional, 1.0), record_interval_s=1e-3))
    assert ring == pytest.approx(lowest["conventional"], rel=0.02)  # measured 0.15 %
    ring = _ringing_hz(run_scenario(params, paper_step(params, 1.0), record_interval_s=1e-3))
    assert lowest["discrete sliding"] < ring < lowest["discrete sticking"]  # measured 4.92 < 5.16 < 5.64 Hz


def test_campbell_crossings_lie_on_the_order_lines(params):
    rpm = np.linspace(1000.0, 6000.0, 6)
    table, crossings = campbell(params, 3, rpm, [2.0], 50.0, variants=("conventional",), settle_s=1.0)
    assert table["conventional"].shape == (6, 3)
    assert crossings
    for c in crossings:
        assert c.frequency_hz == pytest.approx(2.0 * c.engine_speed_rpm / 60.0)
        column = table["conventional"][:, c.mode_index]
        assert column.min() - 1e-9 <= c.frequency_hz <= column.max() + 1e-9


@pytest.mark.parametrize("argv, message", [
    (["campbell", "--rpm", "3000", "1000"], "needs 0 < low < high"),
    (["campbell", "--orders", "2", "0"], "argument --orders: 0: must be > 0"),  # where argparse reads it
    (["campbell", "--gear", "0"], "neutral ties no engine speed"),
    (["campbell", "--points", "1"], "needs at least 2"),
    (["modes", "--gear", "9"], "unknown gear 9"),
    (["modes", "--engine-rpm", "-5"], "argument --engine-rpm: -5: must be > 0"),
])
def test_bad_vibration_inputs_are_refused_with_a_clear_message(tmp_path, capsys, argv, message):
    try:
        code = main([*argv, "--out", str(tmp_path)])
    except SystemExit as refused:  # argparse's own exit, for a number it refuses as it parses
        code = refused.code
    assert code == 2
    assert message in capsys.readouterr().err
