"""Study files: cases from grids and samplers, every kind of bad file refused by name, and the
metrics against physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.studies.metrics import METRICS
from clutch_damper_ros.studies.study import StudyError, load_study, packaged_studies_dir
from clutch_damper_ros.studies.sweep import run_case


def write(tmp_path, text: str, name: str = "study.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


BASE = """study:
  scenario: paper_step
  duration_s: 0.2
  axes:
    arc_spring.rate_n_per_m: {start: 20000, stop: 30000, num: 3}
    friction.static_coefficient: [0.05, 0.07]
  tie:
    friction.kinetic_coefficient: friction.static_coefficient
"""


def test_a_grid_is_every_combination_with_stable_case_ids(tmp_path):
    study = load_study(write(tmp_path, BASE))
    assert len(study.cases) == 6
    assert {c["values"]["arc_spring.rate_n_per_m"] for c in study.cases} == {20000.0, 25000.0, 30000.0}
    assert all(c["values"]["friction.kinetic_coefficient"] == c["values"]["friction.static_coefficient"]
               for c in study.cases)
    again = load_study(write(tmp_path, BASE, "copy.yaml"))
    assert [c["case_id"] for c in again.cases] == [c["case_id"] for c in study.cases]
    assert len({c["case_id"] for c in study.cases}) == 6


@pytest.mark.parametrize("method, spec", [
    ("sobol", "{low: 20000, high: 30000}"), ("latin_hypercube", "{low: 20000, high: 30000}"),
    ("monte_carlo", "{normal: {mean: 28000, std: 500}}"),
])
def test_samplers_draw_seeded_points_inside_their_bounds(tmp_path, method, spec):
    text = f"""study:
  scenario: paper_step
  axes:
    friction.static_coefficient: [0.07]
  samples:
    method: {method}
    count: 16
    seed: 3
    parameters:
      arc_spring.rate_n_per_m: {spec}
"""
    study = load_study(write(tmp_path, text))
    rates = np.array([c["values"]["arc_spring.rate_n_per_m"] for c in study.cases])
    assert rates.size == 16 and np.unique(rates).size == 16
    if method == "monte_carlo":
        assert abs(rates.mean() - 28000) < 4 * 500 / 4  # 4 standard errors
    else:
        assert rates.min() >= 20000 and rates.max() <= 30000
        # space-filling: every eighth of the range holds at least one point
        assert np.unique(np.floor((rates - 20000) / 1250)).size == 8
    assert np.array_equal(rates, [c["values"]["arc_spring.rate_n_per_m"] for c in load_study(write(tmp_path, text, "b.yaml")).cases])


@pytest.mark.parametrize("change, message", [
    (("arc_spring.rate_n_per_m:", "arc_spring.rate:"), "unknown parameter 'arc_spring.rate' (did you mean 'arc_spring.rate_n_per_m'?)"),
    (("scenario: paper_step", "scenario: paper"), "'paper' is neither a built-in scenario"),
    (("num: 3", "num: 0"), "'num' must be a whole number >= 1"),
    (("[0.05, 0.07]", "[]"), "an empty list of values"),
    (("duration_s: 0.2", "duration_s: -1"), "'study.duration_s' must be > 0"),
    (("  tie:", "  ties:"), "unknown key 'study.ties' (did you mean 'tie'?)"),
    (("kinetic_coefficient: friction.static_coefficient", "kinetic_coefficient: friction.stiffness_per_m"),
     "must be a varied parameter"),
    (("arc_spring.rate_n_per_m:", "publish_rate_hz:"), "'publish_rate_hz' is a setting of the ROS node, not of the model"),
])
def test_a_bad_study_is_refused_by_name(tmp_path, change, message):
    path = write(tmp_path, BASE.replace(*change))
    with pytest.raises(StudyError) as caught:
        load_study(path)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value)


def test_a_bad_metric_and_a_bad_design_are_refused(tmp_path):
    with pytest.raises(StudyError, match="unknown metric 'peak_torque' .did you mean 'peak_time_s'|unknown metric 'peak_torque'"):
        load_study(write(tmp_path, BASE + "  metrics: [peak_torque]\n"))
    with pytest.raises(StudyError, match="minimise: two of the varied parameters and metrics"):
        load_study(write(tmp_path, BASE + "  design: {minimise: [arc_spring.rate_n_per_m]}\n"))
    with pytest.raises(StudyError, match="group_by: 'x' is not one of the axes"):
        load_study(write(tmp_path, BASE + "  design: {minimise: [arc_spring.rate_n_per_m, peak_damper_torque_nm], "
                                          "group_by: x}\n"))


def test_the_shipped_studies_load():
    for path in packaged_studies_dir().glob("*.yaml"):
        study = load_study(path)
        assert study.cases
    assert len(load_study(packaged_studies_dir() / "paper_design.yaml").cases) == 1000


def test_a_refused_value_makes_a_failed_case_with_the_reason(tmp_path):
    study = load_study(write(tmp_path, BASE.replace("[0.05, 0.07]", "[-0.05, 0.07]")))
    rows = [run_case(study.spec(), c) for c in study.cases]
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 3 and all("friction.static_coefficient" in r["reason"] and "must be >= 0" in r["reason"]
                                    for r in failed)
    assert all(math.isnan(r["peak_damper_torque_nm"]) for r in failed)
    assert sum(r["status"] == "ok" for r in rows) == 3


def test_the_metrics_of_a_case_are_those_of_the_run(params):
    """Peak and settling against the run itself, by a different route (every row kept)."""
    from clutch_damper_ros.inputs import paper_step
    from clutch_damper_ros.runs import run_scenario

    case = {"case_id": "x", "values": {}, "sample": -1}
    row = run_case({"scenario": "paper_step", "duration_s": 0.6, "config": None, "fixed": {}, "metrics": list(METRICS)},
                   case)
    run = run_scenario(params, paper_step(params), record_interval_s=1e-3)
    assert row["status"] == "ok", row["reason"]
    assert row["peak_damper_torque_nm"] == run.stats["peak_damper_torque_nm"]
    assert row["max_windup_rad"] == np.abs(run.windup_rad).max()
    final = run.damper_torque_pump_side_nm[-1]
    band = max(0.02 * abs(final - 0.0), 1.0)
    outside = np.flatnonzero(np.abs(run.damper_torque_pump_side_nm - final) > band)
    assert row["settling_time_s"] == pytest.approx(run.time_s[outside[-1] + 1] - 0.05, abs=1e-12)
    assert row["end_stop_margin_rad"] == pytest.approx(params["end_stop.angle_rad"] - row["max_windup_rad"])
    assert math.isnan(row["loop_area_j"])  # not a bench scenario


def test_without_friction_the_spring_compresses_evenly_and_at_its_rate(params):
    """Frictionless, on the bench at 2000 rpm: every segment compressed alike (ratio 1), and the
    loop's equivalent stiffness the closed form n_s R^2 k (doc/model.md s4) within the coils' inertia."""
    spec = {"scenario": "bench_hysteresis", "duration_s": None, "config": None, "metrics": list(METRICS),
            "fixed": {"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0}}
    row = run_case(spec, {"case_id": "x", "values": {}, "sample": -1})
    assert row["status"] == "ok", row["reason"]
    assert row["far_end_compression_ratio"] == pytest.approx(1.0, abs=2e-3)
    k_td = params["arc_spring.count"] * params["arc_spring.radius_m"] ** 2 * params["arc_spring.rate_n_per_m"]
    assert row["equivalent_stiffness_nm_per_rad"] == pytest.approx(k_td, rel=5e-3)
    # with friction the far end lags: the paper's "end coil partly inactive"
    spec["fixed"] = {}
    assert run_case(spec, {"case_id": "y", "values": {}, "sample": -1})["far_end_compression_ratio"] < 0.9


def test_a_launch_case_varies_the_clutch_and_reports_its_energy_as_the_run_does(params):
    """A launch study's case against the same launch run directly: the clutch's energy and the
    engine's dip; a slower release takes more heat (the clutch slips longer)."""
    from clutch_damper_ros.inputs.scenarios import launch
    from clutch_damper_ros.model.simulation import Result
    from clutch_damper_ros.runs.runner import ScenarioRun

    spec = {"scenario": "launch", "duration_s": None, "config": None, "metrics": list(METRICS), "fixed": {}}
    rows = [run_case(spec, {"case_id": str(t), "values": {"launch.clutch_time_s": t}, "sample": -1}) for t in (1.0, 1.5)]
    assert [row["status"] for row in rows] == ["ok", "ok"], [row["reason"] for row in rows]
    run = Result.concatenate(list(ScenarioRun(params, launch(params), 1e-3).chunks()))
    assert rows[1]["clutch_energy_j"] == pytest.approx(run.ledger["clutch_heat_j"][-1], rel=1e-12)
    assert rows[1]["lowest_engine_speed_rpm"] == pytest.approx(run.crank_speed_rad_per_s.min() * 30 / math.pi, rel=1e-12)
    assert rows[0]["clutch_energy_j"] < rows[1]["clutch_energy_j"]


ALSO = """  metrics: [peak_damper_torque_nm]
  also:
    start:
      scenario: engine_start
      duration_s: 1.0
      metrics: [max_windup_rad]
    idle:
      isolation: {gear: 3, engine_speed_rpm: 1500.0, mean_torque_nm: 50.0}
      metrics: [gearbox_speed_amplitude_rpm, gearbox_to_engine_speed_ratio]
"""


def test_more_runs_of_a_case_give_their_metrics_as_those_runs_do(tmp_path, params):
    """``also``: each case runs an engine start and a steady response too; their metrics are the
    runs' own (the start's twist by its rows, the steady response's 2nd order by
    analyses/isolation.py), prefixed with the run's name."""
    from clutch_damper_ros.analyses.isolation import steady_response
    from clutch_damper_ros.inputs.scenarios import named
    from clutch_damper_ros.runs import run_scenario

    study = load_study(write(tmp_path, BASE.replace("num: 3", "num: 1") + ALSO))
    assert study.metrics == ("peak_damper_torque_nm", "start.max_windup_rad", "idle.gearbox_speed_amplitude_rpm",
                             "idle.gearbox_to_engine_speed_ratio")
    plain = load_study(write(tmp_path, BASE.replace("num: 3", "num: 1"), "plain.yaml"))
    assert not {c["case_id"] for c in study.cases} & {c["case_id"] for c in plain.cases}  # other runs, other cases
    case = study.cases[0]
    row = run_case(study.spec(), case)
    assert row["status"] == "ok", row["reason"]
    p = params.with_overrides(case["values"])
    start = run_scenario(p, named(p, "engine_start", 1.0), record_interval_s=1e-3)
    assert row["start.max_windup_rad"] == pytest.approx(np.abs(start.windup_rad).max(), rel=1e-12)
    steady = steady_response(p, 3, 1500.0, 50.0)
    gearbox, engine = (steady.speed_amplitude_rad_per_s[k][0] * 30 / math.pi for k in ("gearbox", "engine"))
    assert row["idle.gearbox_speed_amplitude_rpm"] == pytest.approx(gearbox, rel=1e-12)
    assert row["idle.gearbox_to_engine_speed_ratio"] == pytest.approx(gearbox / engine, rel=1e-12)
    assert 0.0 < gearbox < engine  # the damper isolates at 1500 rpm


@pytest.mark.parametrize("change, message", [
    (("scenario: engine_start", "scenario: start"), "'study.also.start.scenario': 'start' is no built-in scenario"),
    (("metrics: [max_windup_rad]", "metrics: [gearbox_speed_amplitude_rpm]"), "unknown metric 'gearbox_speed_amplitude_rpm'"),
    (("{gear: 3, engine_speed_rpm: 1500.0, mean_torque_nm: 50.0}", "{gear: 3}"), "isolation' must give gear"),
    (("    idle:\n", "    idle two:\n"), "a run's name must be a plain word"),
])
def test_a_bad_extra_run_is_refused_by_name(tmp_path, change, message):
    with pytest.raises(StudyError, match=message):
        load_study(write(tmp_path, BASE + ALSO.replace(*change)))
