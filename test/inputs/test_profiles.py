"""Input profiles: the shipped ones, interpolation checked against closed forms, and every kind
of bad file refused with its file, line and column."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.inputs.profiles import ProfileError, load_profile, packaged_profiles_dir
from clutch_damper_ros.inputs.scenarios import from_profile, tip_in_tip_out
from clutch_damper_ros.analyses.conservation import engine_side_momentum


def write(tmp_path, text: str, name: str = "profile.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


GOOD = """# a test profile
# initial_vehicle_speed_m_per_s: 11.1111111
# initial_gear: 3
time_s,engine_torque_nm,gear
0.0,0.0,3
0.1,50.0,3
"""


def test_the_shipped_paper_profile_is_the_built_in_scenario_to_the_bit(params):
    built_in = run_scenario(params, paper_step(params))
    from_file = run_scenario(params, from_profile(params, "paper_tip_in"))
    assert built_in.time_s.size == from_file.time_s.size
    assert np.array_equal(built_in.damper_torque_pump_side_nm, from_file.damper_torque_pump_side_nm)
    built_in = run_scenario(params, tip_in_tip_out(params), record_interval_s=1e-3)
    from_file = run_scenario(params, from_profile(params, "tip_in_tip_out"), record_interval_s=1e-3)
    assert np.array_equal(built_in.speeds_rad_per_s, from_file.speeds_rad_per_s)


def test_every_shipped_profile_loads(params):
    names = sorted(p.stem for p in packaged_profiles_dir().glob("*.csv"))
    assert {"paper_tip_in", "tip_in_tip_out", "launch_1_2_3", "drive_cycle_3rd", "clutch_launch"} <= set(names)
    for name in names:
        profile = load_profile(name, params)
        assert profile.duration_s > 0 and profile.time_s.size >= 2


def test_the_shipped_clutch_launch_is_the_launch_scenario(params):
    from clutch_damper_ros.inputs.scenarios import launch
    from clutch_damper_ros.runs.runner import ScenarioRun
    from clutch_damper_ros.model.simulation import Result

    runs = [ScenarioRun(params, scenario, chunk_s=1.0) for scenario in (launch(params), from_profile(params, "clutch_launch"))]
    built_in, from_file = (Result.concatenate(list(run.chunks())) for run in runs)
    assert [len(run.clutch.log.locks) for run in runs] == [1, 1]
    assert runs[1].clutch.log.locks[0] == pytest.approx(runs[0].clutch.log.locks[0], abs=1e-6)
    assert from_file.ledger["clutch_heat_j"][-1] == pytest.approx(built_in.ledger["clutch_heat_j"][-1], rel=1e-6)
    assert np.allclose(from_file.crank_speed_rad_per_s, built_in.crank_speed_rad_per_s, rtol=1e-6)


def test_a_linear_torque_ramp_gives_the_closed_form_impulse(tmp_path, params):
    """In neutral nothing but T_e acts on pump, coils, turbine and gearbox: their angular
    momentum must grow by the integral of the ramp, 1/2 T t_r then T per second (friction on)."""
    path = write(tmp_path, """# initial_vehicle_speed_m_per_s: 10.0
# initial_gear: 0
# duration_s: 0.2
time_s,engine_torque_nm
0.0,0.0
0.02,0.0
0.12,100.0
""")
    r = run_scenario(params, from_profile(params, path), record_interval_s=1e-3)
    t = r.time_s
    impulse = np.where(t < 0.02, 0.0, np.where(t < 0.12, 0.5 * 100.0 * (t - 0.02) ** 2 / 0.1, 5.0 + 100.0 * (t - 0.12)))
    momentum = engine_side_momentum(params, r)
    assert r.ledger["friction_heat_j"][-1] > 0.0
    assert np.abs(momentum - momentum[0] - impulse).max() < 1e-9 * 15.0  # impulse reaches 13 N*m*s
    # the recorded engine torque is the ramp's mean over each step
    inside = (t > 0.021) & (t < 0.119)
    half_step = 0.5 * params["integrator.time_step_s"]
    assert np.allclose(r.engine_torque_nm[inside], 1000.0 * (t[inside] + half_step - 0.02), atol=1e-9)


def test_held_columns_change_at_their_row_and_resistance_is_applied(tmp_path, params):
    """A held extra resistance of 300 N*m at the wheels from 0.05 s: the road work it does is
    its torque times the wheels' angle travelled since (the ledger against the closed form)."""
    path = write(tmp_path, """# initial_vehicle_speed_m_per_s: 11.1111111
# initial_gear: 3
# duration_s: 0.15
# interpolation.extra_resistance_nm: held
time_s,engine_torque_nm,extra_resistance_nm
0.0,20.0,0.0
0.05,20.0,300.0
""")
    r = run_scenario(params, from_profile(params, path), record_interval_s=2.5e-4)
    vehicle_angle = r.angles_rad[:, 5]
    after = r.time_s >= 0.05 - 1e-9
    i0 = int(np.argmax(after))
    road = r.ledger["road_work_j"]
    assert np.abs(road[:i0]).max() == 0.0
    expected = 300.0 * (vehicle_angle[after] - vehicle_angle[i0])
    assert np.abs(road[after] - expected).max() < 1e-3 * expected.max()


def test_a_repeated_profile_goes_round_again(tmp_path, params):
    path = write(tmp_path, """# initial_vehicle_speed_m_per_s: 11.1111111
# initial_gear: 3
# duration_s: 0.1
# repeat: true
# interpolation.engine_torque_nm: held
time_s,engine_torque_nm
0.0,10.0
0.05,30.0
""")
    profile = load_profile(path, params)
    torque, _ = profile.per_step(0, 1200, 2.5e-4)
    t = np.arange(1201) * 2.5e-4
    assert np.array_equal(torque, np.where(np.mod(t + 1e-9, 0.1) < 0.05, 10.0, 30.0))


def test_a_launch_shifts_through_the_gears_without_a_jump(params):
    r = run_scenario(params, from_profile(params, "launch_1_2_3"), record_interval_s=1e-3)
    ratios = [params.overall_ratio(g) for g in (1, 2, 3)]
    engaged = [x for x in np.unique(r.overall_ratio) if x != 0.0]
    assert sorted(engaged, reverse=True) == pytest.approx(ratios)
    assert (r.overall_ratio == 0.0).any()  # the synchroniser's neutral
    # no jump: the damper torque moves by less than 20 N*m per 1 ms row through the shifts
    assert np.abs(np.diff(r.damper_torque_pump_side_nm)).max() < 20.0
    assert np.abs(r.energy_residual_j()).max() < 1e-6 * r.ledger["input_work_j"][-1]


@pytest.mark.parametrize("text, message", [
    (GOOD.replace("0.1,50.0,3", "0.0,50.0,3"), "line 6, column 'time_s': 0 repeats the time 0 of line 5"),
    (GOOD.replace("0.1,50.0,3", "0.1,50.0,3\n0.05,1.0,3"), "line 7, column 'time_s': 0.05 is before the time 0.1"),
    (GOOD.replace("0.1,50.0,3", "0.1,fifty,3"), "line 6, column 'engine_torque_nm': 'fifty' is not a number"),
    (GOOD.replace("0.1,50.0,3", "0.1,nan,3"), "line 6, column 'engine_torque_nm': 'nan' is not a finite number"),
    (GOOD.replace("0.1,50.0,3", "0.1,50.0,9"), "line 6, column 'gear': unknown gear 9"),
    (GOOD.replace("0.1,50.0,3", "0.1,50.0,2.5"), "line 6, column 'gear': '2.5' is not a whole number"),
    (GOOD.replace("time_s,engine_torque_nm,gear", "time_s,gear"), "line 4 (header): missing column 'engine_torque_nm'"),
    (GOOD.replace("time_s,engine_torque_nm,gear", "time_s,engine_torque,gear"),
     "line 4 (header): unknown column 'engine_torque' (did you mean 'engine_torque_nm'?)"),
    (GOOD.replace("0.1,50.0,3", "0.1,50.0"), "line 6: 2 values for 3 columns"),
    (GOOD.replace("# initial_gear: 3", "# intial_gear: 3"), "line 3: unknown setting 'intial_gear' (did you mean 'initial_gear'?)"),
    (GOOD.replace("# initial_vehicle_speed_m_per_s: 11.1111111\n", ""), "missing setting 'initial_vehicle_speed_m_per_s'"),
    (GOOD + "# interpolation.gear: linear\n", "column 'gear': interpolation 'linear' is not one of held"),
    (GOOD.replace("0.0,0.0,3", "-0.1,0.0,3"), "line 5, column 'time_s': -0.1 is before 0"),
    ("# initial_vehicle_speed_m_per_s: 1\n", "no header line"),
    (GOOD.split("0.0,0.0,3")[0], "no data rows after the header (line 4)"),
    (GOOD.replace("time_s,engine_torque_nm,gear\n0.0,0.0,3", "time_s,engine_torque_nm,gear,clutch\n0.0,0.0,3,1.5")
     .replace("0.1,50.0,3\n", "0.1,50.0,3,1.0\n"), "line 5, column 'clutch': 1.5 is not in [0, 1]"),
    (GOOD.replace("time_s,engine_torque_nm,gear\n0.0,0.0,3", "time_s,pedal,gear\n0.0,-0.2,3"),
     "line 5, column 'pedal': -0.2 is not in [0, 1]"),
    (GOOD.replace("time_s,engine_torque_nm,gear\n0.0,0.0,3", "time_s,engine_torque_nm,gear,clutch\n0.0,0.0,3,0.5")
     .replace("0.1,50.0,3\n", "0.1,50.0,3,1.0\n# repeat: true\n"), "a profile with a 'clutch' or 'pedal' column cannot repeat"),
])
def test_a_bad_profile_is_refused_naming_file_line_and_column(tmp_path, params, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ProfileError) as caught:
        load_profile(path, params)
    assert str(caught.value).startswith(str(path))
    assert message in str(caught.value)


def test_the_yaml_form_reads_the_same_and_its_errors_carry_lines(tmp_path, params):
    yaml_text = """profile:
  initial_vehicle_speed_m_per_s: 11.1111111
  initial_gear: 3
  interpolation: {engine_torque_nm: held}
  columns: [time_s, engine_torque_nm, gear]
  rows:
    - [0.0, 0.0, 3]
    - [0.05, 100.0, 3]
"""
    from_yaml = load_profile(write(tmp_path, yaml_text, "p.yaml"), params)
    from_csv = load_profile("paper_tip_in", params)
    assert np.array_equal(from_yaml.per_step(0, 2400, 2.5e-4)[0], from_csv.per_step(0, 2400, 2.5e-4)[0])
    with pytest.raises(ProfileError, match=r"p2.yaml, line 8, column 'gear': unknown gear 7"):
        load_profile(write(tmp_path, yaml_text.replace("[0.05, 100.0, 3]", "[0.05, 100.0, 7]"), "p2.yaml"), params)
    with pytest.raises(ProfileError, match=r"no such profile file \(shipped profiles: .*launch_1_2_3"):
        load_profile(tmp_path / "missing.csv", params)
