"""A 3 -> 4 shift under load: no jump in wind-up or torque, synchronised, energy booked."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.model.gearshift import GearShift
from clutch_damper_ros.model.simulation import Simulation


def _drive_shaft_torque(sim):
    return sim.link_torque("drive_shafts")[0]


def test_upshift_under_load_has_no_jump_and_books_its_energy(params):
    sim = Simulation(params)
    sim.set_rolling(40 / 3.6, 3)
    tick = 1e-3
    steps = int(round(tick / sim.time_step_s))
    shift = GearShift(sim, tick)
    history = []
    engaged_at = None
    for k in range(1500):
        if k == 500:
            shift.request(4)
        was_shifting = shift.shifting
        sim.engine_torque_nm = shift.engine_torque(60.0)
        if was_shifting and not shift.shifting:
            engaged_at = len(history)
        sim.advance(steps)
        history.append((sim.time_s, _drive_shaft_torque(sim), sim.gear, shift.mismatch() if shift.shifting else 0.0))
    t, t_lds, gear, _ = (np.array(c) for c in zip(*history))
    assert engaged_at is not None and gear[-1] == 4
    assert t[engaged_at] - t[500] >= 0.3  # the shift took its time
    loaded = abs(t_lds[490])
    assert loaded > 50.0  # the shafts carried the drive before the shift
    assert np.abs(t_lds[engaged_at - 50:engaged_at]).max() < 1e-6 * loaded  # unloaded in neutral
    # no step anywhere in the shift: out of gear, in neutral, back in, torque back
    assert np.abs(np.diff(t_lds[495:engaged_at + 200])).max() < 0.05 * loaded
    J = sim.elements
    assert sim.v[J + 2] == pytest.approx(params.overall_ratio(4) * 0.5 * (sim.v[J + 3] + sim.v[J + 4]), rel=2e-3)
    residual = sim.ledger  # closure over the whole run, synchroniser work included
    from clutch_damper_ros.model.layout import (L_BRISTLE, L_FRICTION_WORK, L_INPUT_WORK, L_KINETIC, L_POTENTIAL,
                                                L_REDIRECTION_WORK, L_ROAD_WORK, L_SHIFT_RELEASE,
                                                L_VISCOUS_DISSIPATION)
    start = Simulation(params)
    start.set_rolling(40 / 3.6, 3)
    start.advance(0)
    stored = (residual[L_KINETIC] - start.ledger[L_KINETIC]) + (residual[L_POTENTIAL] - start.ledger[L_POTENTIAL])
    stored += residual[L_BRISTLE] - start.ledger[L_BRISTLE]
    lost = residual[L_FRICTION_WORK] + residual[L_VISCOUS_DISSIPATION] + residual[L_REDIRECTION_WORK] + residual[L_ROAD_WORK]
    lost += residual[L_SHIFT_RELEASE]
    assert residual[L_SHIFT_RELEASE] > 0.0
    assert abs(residual[L_INPUT_WORK] - stored - lost) < 1e-4 * abs(residual[L_INPUT_WORK])


def test_an_unknown_gear_is_refused(params):
    shift = GearShift(Simulation(params), 1e-3)
    with pytest.raises(ValueError, match="unknown gear"):
        shift.request(11)
