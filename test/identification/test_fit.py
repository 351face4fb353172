"""The fit against a known truth: synthetic loops from the model with other parameters and 1 %
torque noise, fitted from the defaults."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clutch_damper_ros.cli import main
from clutch_damper_ros.identification.fit import DEFAULT_FIT, fit, overlay_yaml
from clutch_damper_ros.identification.loops import read_loops, synthetic_loops
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.parameters import apply_overlay

TRUTH = {"friction.static_coefficient": 0.09, "friction.kinetic_coefficient": 0.09, "arc_spring.rate_n_per_m": 25000.0,
         "arc_spring.mass_kg": 0.14, "friction.stiffness_per_m": 150000.0, "arc_spring.damping_ns_per_m": 3.0}


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    folder = tmp_path_factory.mktemp("loops")
    # synthetic_loops makes them at converged stepping, not the fit's: a bench measures physics
    truth = load_parameters().with_overrides({**TRUTH, "integrator.friction_passes": 4})
    synthetic_loops(truth, [1000.0, 2000.0, 4000.0], folder, noise=0.01, seed=1)
    return folder


@pytest.fixture(scope="module")
def recovered(measured):
    return fit(load_parameters(), read_loops(measured))


def test_every_true_value_lies_inside_its_interval(recovered):
    assert recovered.unidentifiable == []
    for key in DEFAULT_FIT:
        low, high = recovered.range_95[key]
        assert low <= TRUTH[key] <= high, (key, low, TRUTH[key], high)
    assert recovered.tied["friction.kinetic_coefficient"] == recovered.values["friction.static_coefficient"]
    # the fit ends at the noise: 1 % of each loop's torque spread, 0.33-0.44 N*m
    assert max(recovered.rms_per_loop_nm) < 0.5


def test_fitted_sample_by_sample_it_ends_at_the_noise_too(measured):
    # issue 19's friction passes (no switch of model at a reversal) make the samples smooth
    # enough in the parameters: before, this stopped at 4-18 times the noise
    result = fit(load_parameters(), read_loops(measured), residual="samples")
    assert result.unidentifiable == []
    for key in DEFAULT_FIT:
        low, high = result.range_95[key]
        assert low <= TRUTH[key] <= high, (key, low, TRUTH[key], high)
    assert max(result.rms_per_loop_nm) < 0.5  # measured 0.33-0.45 N*m, the noise put in


def test_the_overlay_it_writes_is_taken_by_the_command_line(recovered, tmp_path):
    path = tmp_path / "fitted.yaml"
    path.write_text(overlay_yaml(recovered))
    params = apply_overlay(load_parameters(), path)
    for key, value in {**recovered.values, **recovered.tied}.items():
        assert params[key] == pytest.approx(value, rel=1e-5)
    assert main(["simulate", "--overlay", str(path), "--duration", "0.2", "--out", str(tmp_path / "run")]) == 0


def test_a_held_out_speed_is_predicted_and_the_conventional_model_fits_worse(measured, tmp_path, capsys):
    assert main(["identify", str(measured), "--hold-out", "4000", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "fit.json").read_text())
    held = next(l for l in report["loops"] if l["held_out"])
    assert abs(held["discrete"]["loop_area_error"]) < 0.05 and abs(held["discrete"]["stiffness_error"]) < 0.05
    for loop in report["loops"]:  # the paper's claim as a number: the parallelogram is the discrete model's
        assert loop["conventional"]["rms_nm"] > 5 * loop["discrete"]["rms_nm"]
    assert (tmp_path / "fitted.yaml").exists() and (tmp_path / "loops_fitted.png").exists()
    assert "held out: predicted" in capsys.readouterr().out


def test_a_parameter_the_data_cannot_see_is_named_not_given_an_interval(measured):
    """On the bench the pump is driven: its inertia leaves no trace in the torque."""
    result = fit(load_parameters(), read_loops(measured)[:1], ["arc_spring.rate_n_per_m", "driveline.engine.inertia_kg_m2"])
    assert ["driveline.engine.inertia_kg_m2"] in result.unidentifiable
    assert result.range_95["driveline.engine.inertia_kg_m2"] is None
    assert result.range_95["arc_spring.rate_n_per_m"] is not None


@pytest.mark.parametrize("extra, message", [
    (["--fit", "arc_spring.rate"], "--fit arc_spring.rate: unknown parameter"),
    (["--fit", "arc_spring.elements"], "not a real-valued parameter"),
    (["--fit", "integrator.friction_tolerance"], "a key of the integrator group, not a property of the damper"),
    (["--hold-out", "3000"], "--hold-out 3000: no loop at that speed"),
    (["--hold-out", "1000", "2000", "4000"], "every loop is held out"),
])
def test_bad_identify_requests_are_refused(measured, tmp_path, capsys, extra, message):
    assert main(["identify", str(measured), *extra, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_a_missing_or_bad_loop_file_is_refused_with_its_name(tmp_path, capsys):
    assert main(["identify", str(tmp_path / "nothing.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "nothing.csv: cannot read the loop file" in capsys.readouterr().err
    assert main(["identify", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no *.csv loop files" in capsys.readouterr().err


def test_with_a_stribeck_drop_and_mu_k_free_the_fit_moves_and_finds_mu_k(tmp_path):
    """Loops of a model with mu_k = 0.8 mu_s, fitted with mu_k free from 0.9 mu_s.  The fit takes
    its Jacobian in steps of 1 % of each parameter; with scipy's diff_step it stepped 1.5e-8 at
    the start (the log coordinates are 0 there), saw only the stick/slip's discontinuities and
    did not move (9.7 N*m RMS).  It does not reach the noise (the true model's irregular cycles
    do not repeat the loops'): it settles on a nearly flat curve at mu_k."""
    truth = {**TRUTH, "friction.kinetic_coefficient": 0.072}
    model = load_parameters().with_overrides({**truth, "integrator.friction_passes": 4})
    synthetic_loops(model, [1000.0, 2000.0, 4000.0], tmp_path, noise=0.01, seed=1)
    start = load_parameters().with_overrides({"friction.kinetic_coefficient": 0.063})
    result = fit(start, read_loops(tmp_path), [*DEFAULT_FIT, "friction.kinetic_coefficient"])
    assert max(result.rms_per_loop_nm) < 1.0  # measured 0.55-0.71 N*m (noise 0.32-0.41); before 9.2-9.7
    assert abs(result.values["friction.kinetic_coefficient"] / 0.072 - 1.0) < 0.05  # measured +1.5 %
    # the rate within 0.2 % (measured -0.05 %, inside its 95 % interval 24 975-24 999 N/m; with
    # the end step, outside 24 978-24 996): the fitted flat curve is not the truth's Stribeck drop,
    # so the residual is not the noise alone and the interval is no coverage statement
    assert abs(result.values["arc_spring.rate_n_per_m"] / TRUTH["arc_spring.rate_n_per_m"] - 1.0) < 2e-3


START, TRUE = np.array([1.0, 2.0, 10.0]), np.array([1.5, 0.8, 30.0])


def _linear_fits(draws: int, noise: float, seed: int = 7):
    """Least squares on a problem linear in the logarithms of three parameters, as fit() moves
    them; per draw the intervals from ``covariance`` and ``range_95``, the design and the data."""
    from clutch_damper_ros.identification.fit import covariance, range_95

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(200, 3))  # m - p = 197: the normal quantile covers 94.9 %, as in a measured fit
    clean = x @ np.log(TRUE / START)
    for _ in range(draws):
        measured = clean + noise * rng.normal(size=clean.size)
        y = np.linalg.lstsq(x, measured, rcond=None)[0]
        cov, *_ = covariance(x, x @ y - measured)
        value = START * np.exp(y)
        yield [range_95(float(v), float(np.sqrt(c))) for v, c in zip(value, np.diag(cov))], x, measured


def test_the_intervals_have_the_closed_form_width_of_a_linear_problem():
    (ranges, x, measured), = _linear_fits(1, 0.122)
    # the textbook interval of linear least squares in y = log(p / p0): y +- 1.96 s sqrt((X^T X)^-1_ii)
    beta, rss, *_ = np.linalg.lstsq(x, measured, rcond=None)
    s = float(np.sqrt(rss[0] / (200 - 3)))
    half = 1.96 * s * np.sqrt(np.diag(np.linalg.inv(x.T @ x)))
    for (low, high), h, b, start in zip(ranges, half, beta, START):
        assert np.log(high / low) / 2.0 == pytest.approx(h, rel=1e-9)
        assert np.sqrt(low * high) == pytest.approx(start * np.exp(b), rel=1e-9)


def test_95_percent_intervals_cover_the_truth_in_95_percent_of_seeded_fits():
    covered = [low <= t <= high for ranges, _, _ in _linear_fits(400, 0.122) for (low, high), t in zip(ranges, TRUE)]
    # 1200 intervals: 95 % +- 0.63 % (one binomial standard error); 1.645 for 1.96 gives 90 %,
    # a covariance without s^2 (s = 0.122) gives 100 %
    assert 0.93 <= np.mean(covered) <= 0.97, np.mean(covered)


def test_the_dual_mass_flywheels_fit_from_its_file_reaches_the_noise(tmp_path):
    """config/dmf.yaml's loops (measure_dmf.py's case: its own truth, 1 % noise), fitted from the
    file.  With mu_s fitted alone first the fit ends at the truth's own residual (measured 0.38 /
    0.50 / 0.90 N*m, mu_s -0.07 %, k -0.02 %); in one stage, with the midpoint friction step, it
    ended in a local minimum at 2-4 times that (mu_s 0.0753, the coil mass 0.59 kg)."""
    from clutch_damper_ros.identification.fit import fit_parameters, model_torque

    dmf = load_parameters("config/dmf.yaml")
    truth = dmf.with_overrides({"friction.static_coefficient": 0.09, "friction.kinetic_coefficient": 0.09,
                                "arc_spring.rate_n_per_m": 16000.0})
    synthetic_loops(truth, [1000.0, 2000.0, 4000.0], tmp_path, noise=0.01, seed=1)
    loops = read_loops(tmp_path)
    result = fit(dmf, loops)
    at_truth = [float(np.sqrt(np.mean((model_torque(fit_parameters(truth), l) - l.torque_nm) ** 2))) for l in loops]
    assert all(r < 1.02 * t for r, t in zip(result.rms_per_loop_nm, at_truth)), (result.rms_per_loop_nm, at_truth)
    assert abs(result.values["friction.static_coefficient"] / 0.09 - 1.0) < 0.005
    assert abs(result.values["arc_spring.rate_n_per_m"] / 16000.0 - 1.0) < 0.002
