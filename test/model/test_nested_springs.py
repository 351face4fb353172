"""The springs nested in the outer arc spring, each its own chain of coils (model/nested_springs.py,
kernel/nested.py), on config/dmf.yaml: the channel carries both springs' centrifugal load, a
frictionless undamped stroke keeps the energy, drive and coast mirror each other, and the
state holds both chains (the characteristic's rates and knee: test/analyses/test_characteristic.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.inputs.scenarios import bench_hysteresis
from clutch_damper_ros.model.nested_springs import nested_rest_displacements
from clutch_damper_ros.model.parameters import DEFAULT_CONFIG, load_parameters
from clutch_damper_ros.model.simulation import Simulation
from clutch_damper_ros.runs import run_scenario

DMF = DEFAULT_CONFIG.parent / "dmf.yaml"
FRICTIONLESS = {"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0, "control_plate.enabled": False}


@pytest.fixture(scope="module")
def dmf():
    return load_parameters(DMF)


def test_the_state_holds_the_outer_coils_then_the_inner_ones(dmf):
    sim = Simulation(dmf)
    outer, inner = dmf.elements, dmf.nested_springs[0].elements
    assert (outer, inner) == (36, 30) and sim.elements == outer + inner
    assert sim.q.shape == (1 + outer + inner + len(dmf.driveline.bodies),)
    assert sim.index(0) == outer + inner + 1  # the secondary after both chains


def test_the_channel_carries_both_springs_centrifugal_load(dmf):
    # spinning unloaded at 3000 rpm: every outer coil presses the channel with its own m (R w)^2 / R
    # and the share of the inner coils' it carries; all together both springs' masses x R w^2
    w = 3000.0 * math.pi / 30.0
    sim = Simulation(dmf.with_overrides({"control_plate.enabled": False}))
    J = sim.elements
    sim.v[0] = sim.v[J + 1] = w
    sim.hold_flange_speeds(w, w)
    buf = sim.record_buffers(3)
    sim.advance(2, buf, record_last=True)
    normal = buf.normal[buf.rows - 1]
    R = dmf["arc_spring.radius_m"]
    outer, inner = dmf.elements, dmf.nested_springs[0]
    channel = dmf["arc_spring.mass_kg"] + inner.mass_kg
    assert normal[:outer].sum() == pytest.approx(channel * R * w * w, rel=1e-9)
    assert normal[outer:] == pytest.approx(inner.element_mass_kg * R * w * w, rel=1e-9)  # each inner coil's own
    own = dmf["arc_spring.mass_kg"] / outer * R * w * w
    assert np.all(normal[:outer] >= own * (1 - 1e-12))  # every outer coil carries some of it, none less than its own


def _stroke(params, mean_deg: float, amplitude_deg: float, rpm: float = 2000.0):
    return run_scenario(params, bench_hysteresis(params, engine_speed_rad_per_s=rpm * math.pi / 30.0,
                                                 amplitude_rad=math.radians(amplitude_deg),
                                                 mean_windup_rad=math.radians(mean_deg), frequency_hz=10.0, cycles=3))


def test_a_frictionless_undamped_stroke_keeps_the_energy_and_mirrors_in_coast(dmf):
    p = dmf.with_overrides({**FRICTIONLESS, "arc_spring.damping_ns_per_m": 0.0, "arc_spring.inner.damping_ns_per_m": 0.0})
    drive, coast = _stroke(p, 42.0, 5.0), _stroke(p, -42.0, 5.0)  # both springs carrying all the way
    for r in (drive, coast):
        assert np.max(np.abs(r.energy_residual_j())) < 1e-5 * r.ledger["spring_energy_j"].max()  # measured 1.2e-9, 1.4e-9
    # the discrete gradient across the chain's own contacts: a stroke over the inner spring's first touch
    touch = _stroke(p, 20.0, 10.0)
    assert np.max(np.abs(touch.energy_residual_j())) < 1e-6 * touch.ledger["spring_energy_j"].max()  # measured 4e-10
    assert np.max(coast.damper_torque_pump_side_nm) < 0.0 < np.min(drive.damper_torque_pump_side_nm)
    # beyond 30 deg both springs carry, in either direction: at 47 deg the outer one's rate over 47
    # deg and the inner one's over 17 (the coils ring undamped at 10 Hz: within 2 %)
    k_outer = p.torsional_rate_nm_per_rad
    k_inner = p["arc_spring.count"] * p["arc_spring.radius_m"] ** 2 * p.nested_springs[0].rate_n_per_m
    want = k_outer * math.radians(47.0) + k_inner * math.radians(17.0)
    assert drive.damper_torque_pump_side_nm.max() == pytest.approx(want, rel=0.02)  # measured -0.14 %
    assert -coast.damper_torque_pump_side_nm.min() == pytest.approx(want, rel=0.02)  # measured +0.04 %


def test_the_rest_state_compresses_an_engaged_inner_spring_evenly(dmf):
    R, inner = dmf["arc_spring.radius_m"], dmf.nested_springs[0]
    gap = 0.5 * R * inner.free_angle_rad
    assert nested_rest_displacements(dmf.nested_springs, R, 0.1) == [0.0] * inner.elements  # not reached: centred
    pushed = nested_rest_displacements(dmf.nested_springs, R, 0.4)  # pushed to the turbine side's edge, not compressed
    assert pushed == pytest.approx([R * 0.4 - gap] * inner.elements)
    x = np.array(nested_rest_displacements(dmf.nested_springs, R, 0.7))
    first, last = R * 0.7 - gap, gap
    steps = np.diff(np.concatenate([[first], x, [last]]))
    assert steps == pytest.approx(np.full(inner.elements + 1, (last - first) / (inner.elements + 1)))


def test_the_error_control_weighs_the_inner_coils_by_their_own_rate_and_mass(dmf):
    """estimate.error_weights: an element's displacement error in N*m is n_s R k_seg, its speed's
    n_s R sqrt(k_seg m); the inner spring's coils by their own (J_c + 1) k_spring,c and mass, not
    the outer spring's (1.6 times as stiff here)."""
    from clutch_damper_ros.model.kernel.estimate import error_weights, nested_weights
    from clutch_damper_ros.model.kernel.workspace import n_weights
    from clutch_damper_ros.model.layout import pack_parameters

    p = pack_parameters(dmf)
    bodies = len(dmf.driveline.bodies)
    weights = np.zeros(n_weights(bodies))
    error_weights(p, dmf.overall_ratio(3), dmf.elements, weights)
    ns, R = dmf["arc_spring.count"], dmf["arc_spring.radius_m"]
    outer = (dmf.elements + 1) * dmf["arc_spring.rate_n_per_m"], dmf["arc_spring.mass_kg"] / dmf.elements
    inner_spring = dmf.nested_springs[0]
    inner = (inner_spring.elements + 1) * inner_spring.rate_n_per_m, inner_spring.mass_kg / inner_spring.elements
    for (k, m), got in ((outer, weights[:2]), (inner, nested_weights(p, dmf.state_elements, bodies, weights,
                                                                       dmf.elements + 1))):
        assert tuple(got) == pytest.approx((ns * R * k, ns * R * math.sqrt(k * m)), rel=1e-12)
    assert inner[0] / outer[0] == pytest.approx(1.63, abs=0.01)
