"""Parameter files: the default loads; every kind of bad file is refused with the key named."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from clutch_damper_ros.model.layout import pack_parameters
from clutch_damper_ros.model.parameters import (
    ADDED_KEYS, DEFAULT_CONFIG, GROUPS, SCHEMA, ParameterError, group_of, load_parameters, parse_parameters, with_added_keys,
)


def _write(tmp_path: Path, mutate) -> Path:
    document = yaml.safe_load(DEFAULT_CONFIG.read_text())
    mutate(document["clutch_damper"]["ros__parameters"])
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


def test_default_file_loads_with_units_and_derived_values(params):
    assert params["arc_spring.elements"] == 10
    assert params.overall_ratio(3) == pytest.approx(6.654, abs=5e-4)  # paper s4.2
    assert params.torsional_rate_nm_per_rad == pytest.approx(2 * 0.09**2 * 28000.0)
    assert params.segment_stiffness_n_per_m == pytest.approx(11 * 28000.0)
    assert params.element_mass_kg == pytest.approx(0.012)


@pytest.mark.parametrize(
    "mutate, key, words",
    [
        (lambda p: p["arc_spring"].pop("radius_m"), "arc_spring.radius_m", "missing"),
        (lambda p: p["driveline"]["engine"].__setitem__("inertia_kg_m2", -0.2), "driveline.engine.inertia_kg_m2", "> 0"),
        (lambda p: p["arc_spring"].__setitem__("rate_n_per_m", 0.0), "arc_spring.rate_n_per_m", "> 0"),
        (lambda p: p["arc_spring"].__setitem__("elements", 0), "arc_spring.elements", ">= 1"),
        (lambda p: p["arc_spring"].__setitem__("elements", 2.5), "arc_spring.elements", "integer"),
        (lambda p: p["arc_spring"].__setitem__("radius_m", "90 mm"), "arc_spring.radius_m", "unit"),
        (lambda p: p["arc_spring"].__setitem__("radius_mm", 90.0), "arc_spring.radius_mm", "did you mean"),
        (lambda p: p["damper"].__setitem__("model", "lumped"), "damper.model", "discrete"),
        (lambda p: p["inner_damper"].__setitem__("enabled", "yes"), "inner_damper.enabled", "true or false"),
        (lambda p: p["gears"].__setitem__("ratios", []), "gears.ratios", "non-empty"),
        (lambda p: p["friction"].__setitem__("kinetic_coefficient", 0.5), "friction.kinetic_coefficient", "exceed"),
        (lambda p: p["vehicle"].__setitem__("mass_kg", float("nan")), "vehicle.mass_kg", "finite"),
    ],
)
def test_bad_files_are_refused_naming_key_and_file(tmp_path, mutate, key, words):
    path = _write(tmp_path, mutate)
    with pytest.raises(ParameterError) as caught:
        load_parameters(path)
    message = str(caught.value)
    assert key in message and str(path) in message and words in message


def test_malformed_yaml_and_missing_file(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("clutch_damper: {ros__parameters: [unclosed\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_parameters(broken)
    with pytest.raises(ParameterError, match="cannot read"):
        load_parameters(tmp_path / "absent.yaml")
    wrong_top = tmp_path / "top.yaml"
    wrong_top.write_text("a: 1\nb: 2\n")
    with pytest.raises(ParameterError, match="ros__parameters"):
        load_parameters(wrong_top)


def test_overrides_are_validated_the_same_way(params):
    assert params.with_overrides(["integrator.time_step_s=5e-5"])["integrator.time_step_s"] == 5e-5
    with pytest.raises(ParameterError, match="arc_spring.mass_kg"):
        params.with_overrides(["arc_spring.mass_kg=-1"])
    with pytest.raises(ParameterError, match="unknown key 'arc_spring.radius'"):
        params.with_overrides(["arc_spring.radius=0.1"])
    with pytest.raises(ParameterError, match="key=value"):
        params.with_overrides(["arc_spring.radius_m"])


def test_unknown_gear_is_refused_and_neutral_is_zero(params):
    assert params.overall_ratio(0) == 0.0
    assert params.overall_ratio(-1) < 0.0
    with pytest.raises(ValueError, match="unknown gear 9"):
        params.overall_ratio(9)


def test_parameters_round_trip_through_ros_yaml(tmp_path, params):
    path = tmp_path / "again.yaml"
    path.write_text(params.as_ros_yaml())
    again = load_parameters(path)
    assert dict(again.values) == dict(params.values)
    assert all(not isinstance(v, float) or math.isfinite(v) for v in again.values.values())


def test_an_overlay_changes_only_its_keys_and_is_checked_like_a_file(tmp_path):
    from clutch_damper_ros.model.parameters import apply_overlay

    base = load_parameters()
    overlay = tmp_path / "o.yaml"
    overlay.write_text("clutch_damper:\n  ros__parameters:\n    arc_spring:\n      rate_n_per_m: 25000.0\n")
    changed = apply_overlay(base, overlay)
    assert changed["arc_spring.rate_n_per_m"] == 25000.0
    assert {k: v for k, v in changed.values.items() if k != "arc_spring.rate_n_per_m"} == \
        {k: v for k, v in base.values.items() if k != "arc_spring.rate_n_per_m"}
    overlay.write_text("clutch_damper:\n  ros__parameters:\n    arc_spring:\n      rate_n_per_mm: 1.0\n")
    with pytest.raises(ParameterError, match=r"o.yaml: unknown key 'arc_spring.rate_n_per_mm' \(did you mean"):
        apply_overlay(base, overlay)
    overlay.write_text("clutch_damper:\n  ros__parameters:\n    friction:\n      kinetic_coefficient: 0.5\n")
    with pytest.raises(ParameterError, match="must not exceed"):
        apply_overlay(base, overlay)


def test_every_key_has_its_comment_from_the_parameter_file_and_the_range_its_check_enforces():
    from clutch_damper_ros.model.parameters import SCHEMA, parameter_comments, schema_for

    comments = parameter_comments()
    every = schema_for(load_parameters().values)  # with the stages' keys
    assert [key for key in every if not comments.get(key)] == []  # unit and source, as the file says them
    assert comments["friction.static_coefficient"].startswith("mu_s, greased steel on steel")
    assert "doc/integrator.md" in comments["integrator.friction_passes"]  # a continuation line joined
    for key, spec in SCHEMA.items():
        bounds = spec.bounds()
        if bounds is None:
            continue
        low, high = bounds
        assert low < high, key
        # the check refuses what lies outside the range (a closed range: the check decides the ends)
        for outside in (low - 1.0, high + 1.0):
            if math.isfinite(outside) and spec.kind in ("float", "int"):
                value = int(outside) if spec.kind == "int" else outside
                assert not spec.check(value), (key, value)
    assert SCHEMA["road.grade_rad"].bounds() == pytest.approx((-math.pi / 2, math.pi / 2))
    assert SCHEMA["rerun_grpc_port"].bounds() == (1024.0, 65535.0)
    assert SCHEMA["record.max_bag_size_bytes"].bounds() is None  # 0 or >= 65536: not one interval


def test_plant_integrator_scenarios_and_node_keys_are_apart(params):
    """Each key in exactly one group; the kernel reads plant and integrator keys only: changing
    every scenario and node key leaves what it is given bit for bit the same."""
    assert sum(len(g) for g in GROUPS.values()) == len(SCHEMA)
    assert group_of("friction.static_coefficient") == "plant" and group_of("integrator.time_step_s") == "integrator"
    assert group_of("bench.frequency_hz") == "scenarios" and group_of("record.path") == "node"
    stages = {key for key in params.values if key.startswith("driveline.")}
    assert set(params.plant) == set(GROUPS["plant"]) | stages and "publish_rate_hz" not in params.plant
    assert len(stages) == 27 and {group_of(key) for key in stages} == {"plant"}
    others = {"paper_step.duration_s": 0.3, "tip_out.engine_torque_nm": -20.0, "bench.cycles": 5,
              "publish_rate_hz": 250.0, "real_time_factor": 0.0, "scenario": "hysteresis", "record.enabled": True,
              "rerun": "save", "max_command_rate_hz": 10.0, "lockstep_period_ticks": 10}
    assert {group_of(k) for k in others} == {"scenarios", "node"}
    assert pack_parameters(params.with_overrides(others)).tobytes() == pack_parameters(params).tobytes()
    moved = params.with_overrides({"friction.static_coefficient": 0.08})
    assert pack_parameters(moved).tobytes() != pack_parameters(params).tobytes()


@pytest.mark.parametrize("key, old_meaning", [("error_estimate", "step_doubling"), ("relative_to", "damper_torque"),
                                              ("hold_at_zero_windup", "substep"),
                                              ("bristle_estimate", "second_difference")])
def test_a_recorded_set_without_a_later_key_gets_its_old_meaning_and_a_users_file_does_not(tmp_path, key,
                                                                                          old_meaning):
    """A bag recorded before integrator.error_estimate (or .relative_to, .hold_at_zero_windup,
    .bristle_estimate) existed re-simulates as it ran: with step doubling, the tolerance of the
    damper torque, the crossing substep alone held at zero wind-up, the bristles' error from
    their second difference (a bag of the commit
    before issue 20's move replays bit for bit: doc/recording.md); a parameter file of the
    user's must name the key."""
    document = yaml.safe_load(DEFAULT_CONFIG.read_text())
    del document["clutch_damper"]["ros__parameters"]["integrator"][key]
    filled, added = with_added_keys(document)
    assert added == [f"integrator.{key}"]
    assert {"integrator.error_estimate", "integrator.relative_to", "integrator.hold_at_zero_windup",
            "integrator.bristle_estimate", "record.chunk_size_bytes", "engine.model"} <= set(ADDED_KEYS)
    assert parse_parameters(filled, "bag")[f"integrator.{key}"] == old_meaning
    assert key not in document["clutch_damper"]["ros__parameters"]["integrator"]  # a copy
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ParameterError, match=key):
        load_parameters(path)
