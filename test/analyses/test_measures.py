"""Loop figures on loops whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.analyses.measures import loop_figures

F, A, CENTRE = 2.0, 0.15, 0.15
T = np.linspace(0.0, 1.0 / F, 4001)
W = 2 * math.pi * F
THETA = CENTRE - A * np.cos(W * T)


def test_viscoelastic_loop_is_an_ellipse_with_exact_coefficients():
    k, c = 450.0, 3.0
    torque = k * THETA + c * A * W * np.sin(W * T)
    fig = loop_figures(THETA, torque, T, F)
    assert fig.loop_area_j == pytest.approx(math.pi * c * W * A**2, rel=1e-5)
    assert fig.equivalent_stiffness_nm_per_rad == pytest.approx(k, rel=1e-5)
    assert fig.equivalent_damping_nms_per_rad == pytest.approx(c, rel=1e-5)
    assert fig.shape_ratio == pytest.approx(0.6, abs=1e-3)


def test_a_loop_that_crosses_itself_or_has_no_thickness_has_no_shape_ratio():
    # a figure eight: the branches swap sides halfway, so thicknesses of both signs
    eight = 450.0 * THETA + 5.0 * np.sin(2.0 * W * T)
    assert math.isnan(loop_figures(THETA, eight, T, F).shape_ratio)
    assert math.isnan(loop_figures(THETA, 450.0 * THETA, T, F).shape_ratio)  # a line: no loop


def test_coulomb_loop_is_a_parallelogram():
    k, friction = 450.0, 20.0
    torque = k * THETA + friction * np.sign(np.sin(W * T))
    fig = loop_figures(THETA, torque, T, F)
    assert fig.loop_area_j == pytest.approx(4 * friction * A, rel=1e-3)
    assert fig.shape_ratio == pytest.approx(1.0, abs=0.02)
    # describing function of Coulomb friction: c_eq = 4 F_c / (pi w A)
    assert fig.equivalent_damping_nms_per_rad == pytest.approx(4 * friction / (math.pi * W * A), rel=2e-3)


def test_cycle_rows_cover_one_period_each_and_the_last_is_last_cycles():
    from types import SimpleNamespace

    from clutch_damper_ros.analyses.measures import cycle_rows, last_cycle

    run = SimpleNamespace(time_s=np.arange(0, 1501) * 1e-3)  # 3 cycles at 2 Hz, 1 ms rows
    rows = [cycle_rows(run, F, c) for c in range(3)]
    assert [(r.start, r.stop) for r in rows] == [(0, 501), (500, 1001), (1000, 1501)]  # both ends in
    assert rows[2] == last_cycle(run, F)
