"""The driveline as stages (model/stages.py): what the default list makes, lists that do not
close refused at load with the key named, and a list of other stages against series springs."""

from __future__ import annotations

import pytest

from clutch_damper_ros.analyses.linear import modes, operating_point
from clutch_damper_ros.model.parameters import ParameterError, load_parameters
from clutch_damper_ros.model.stages import ROLE_GEARBOX, ROLE_VEHICLE, ROLE_WHEEL

DEFAULT = ["engine", "flywheel", "clutch", "disc", "damper", "hub", "input_shaft", "gearbox", "final_drive",
           "drive_shafts", "wheels", "tyres", "vehicle"]


def _stages(names, *extra):
    return [f"driveline.stages=[{', '.join(names)}]", *extra]


def test_the_default_list_makes_the_papers_six_bodies_with_the_clutch_in_the_pump():
    d = load_parameters().driveline
    assert d.pump_stages == ("engine", "flywheel", "clutch", "disc") and d.clutch == "clutch"
    assert d.pump_inertia_kg_m2 == 0.2 and d.disc_inertia_kg_m2 == 0.005  # 0.045 + 0.15 + 0.005, exactly
    assert [b.name for b in d.bodies] == ["hub", "gearbox", "wheels[0]", "wheels[1]", "vehicle"]
    assert [b.role for b in d.bodies][1:] == [ROLE_GEARBOX, ROLE_WHEEL, ROLE_WHEEL, ROLE_VEHICLE]
    assert d.bodies[-1].inertia_kg_m2 == pytest.approx(1400.0 * 0.3 ** 2)
    assert [(link.name, link.upstream, link.downstream, link.geared) for link in d.links] == [
        ("input_shaft", 0, 1, False), ("drive_shafts", 1, 2, True), ("drive_shafts", 1, 3, True),
        ("tyres", 2, 4, False), ("tyres", 3, 4, False)]


@pytest.mark.parametrize("overrides, named", [
    (_stages([n for n in DEFAULT if n != "damper"]), "driveline.stages"),  # no damper
    (["driveline.hub.inertia_kg_m2=0.0"], "driveline.hub.inertia_kg_m2"),  # a zero inertia
    (["driveline.hub.kind=flange"], "driveline.hub.kind"),  # an unknown kind
    (_stages(DEFAULT + ["spare"]), "driveline.spare.kind"),  # a stage without its kind
    (_stages(DEFAULT[1:]), "driveline.stages"),  # not from the engine
    (_stages(DEFAULT[:-1]), "driveline.stages"),  # not to the vehicle
    (_stages(DEFAULT[:4] + ["clutch"] + DEFAULT[4:]), "driveline.stages"),  # the clutch twice
    (_stages(DEFAULT[:6] + ["drive_shafts"] + DEFAULT[6:9] + DEFAULT[10:]), "driveline.stages"),  # shafts in series
    (_stages(["engine", "flywheel", "disc", "clutch", "damper"] + DEFAULT[5:]), "driveline.stages"),  # clutch at the damper
    (_stages(DEFAULT[:5] + DEFAULT[6:]), "driveline.stages"),  # the damper straight onto a shaft
    (["driveline.final_drive.sides=0"], "driveline.final_drive.sides"),
])
def test_a_stage_list_that_does_not_close_is_refused_at_load_with_the_key_named(overrides, named):
    with pytest.raises(ParameterError, match=named.replace(".", r"\.")):
        load_parameters(overrides=overrides)


def test_a_shaft_split_by_a_light_inertia_is_the_two_halves_in_series():
    """The input shaft (8000 N*m/rad) as two shafts of 16 000 with 1e-4 kg*m^2 between them: in
    series the same rate, so the same shuffle and damper modes, within what the light body's own
    mode (near 2 kHz) moves them.  Conventional damper, fixed steps: the linearisation's."""
    base = load_parameters(overrides=["damper.model=conventional"])
    names = DEFAULT[:7] + ["countershaft", "second_shaft"] + DEFAULT[7:]
    split = base.with_overrides(_stages(names, "driveline.countershaft.kind=inertia",
                                        "driveline.countershaft.inertia_kg_m2=1e-4",
                                        "driveline.second_shaft.kind=shaft",
                                        "driveline.second_shaft.stiffness_nm_per_rad=16000.0",
                                        "driveline.second_shaft.damping_nms_per_rad=0.0",
                                        "driveline.input_shaft.stiffness_nm_per_rad=16000.0"))
    assert len(split.driveline.bodies) == 6 and len(split.driveline.links) == 6
    found = [modes(operating_point(p, 3, 11.1, 50.0, settle_s=0.05))[:2] for p in (base, split)]
    for one, two in zip(*found):
        assert two.undamped_frequency_hz == pytest.approx(one.undamped_frequency_hz, rel=2e-3)


def test_the_default_list_runs_the_fixed_blocks_bits():
    """The stage list replaced a fixed block of five inertias (commit f80edfd), whose bags must
    re-simulate bit for bit (doc/model.md s4).  Its paper run's peak and substeps, to the last
    bit as that commit ran them here: a change of the kernel's arithmetic shows here first.  With
    the friction step of then (``end``, which such bags get: ADDED_KEYS)."""
    from clutch_damper_ros.inputs import paper_step
    from clutch_damper_ros.runs import run_scenario

    params = load_parameters(overrides=["integrator.friction_step=end"])
    stats = run_scenario(params, paper_step(params)).stats
    assert (stats["peak_damper_torque_nm"], stats["substeps"]) == (145.03765223284566, 950)
