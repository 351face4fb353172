"""The extended Dahl model's discrete step against its closed-form behaviour (MODEL.md s2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.model.friction import (
    bristle_rate, bristle_step, dissipation_rate, friction_force, inverse_steady_deflection,
    steady_deflection, steady_friction_coefficient, stepped_friction,
)

MU_S, MU_K, VC, KS, KD = 0.12, 0.08, 0.01, 1e5, 0.01


def test_bristle_step_is_the_exact_solution_for_held_rate_and_velocity():
    z0, v, h = 3e-7, 0.02, 1e-4
    rate = abs(v) * inverse_steady_deflection(v, MU_S, MU_K, 1 / VC, KS)
    decay, phi = bristle_step(rate, h)
    exact = v / rate + (z0 - v / rate) * math.exp(-rate * h)  # z' = v - r z, closed form
    assert decay * z0 + phi * v == pytest.approx(exact, rel=1e-12)
    # small r h (series branch) and r = 0 (pure stick: z1 = z0 + h v)
    d2, p2 = bristle_step(1e-3 / h * 0.5, h)
    assert d2 == pytest.approx(math.exp(-0.5e-3), rel=1e-10) and p2 == pytest.approx((1 - math.exp(-0.5e-3)) / (0.5e-3 / h), rel=1e-9)
    assert bristle_step(0.0, h) == (1.0, h)


@pytest.mark.parametrize("v", [0.003, 0.01, 0.05, -0.2])
def test_steady_sliding_reaches_the_stribeck_curve(v):
    h, normal = 1e-4, 150.0
    z = 0.0
    for _ in range(200):  # many steps at constant sliding velocity
        rate = abs(v) * inverse_steady_deflection(v, MU_S, MU_K, 1 / VC, KS)
        decay, phi = bristle_step(rate, h)
        z = decay * z + phi * v
    g = steady_deflection(v, MU_S, MU_K, VC, KS)
    assert z == pytest.approx(math.copysign(g, v), rel=1e-9)
    f = friction_force(normal, z, v, 1 / g, KS, KD)
    assert f == pytest.approx(-math.copysign(1.0, v) * steady_friction_coefficient(v, MU_S, MU_K, VC) * normal, rel=1e-9)
    assert bristle_rate(z, v, 1 / g) == pytest.approx(0.0, abs=1e-12)


def test_stepped_friction_is_linear_with_negative_slope_and_matches_the_force():
    normal, z0, h = 80.0, -4e-7, 1e-4
    for rate in (0.0, 10.0, 1e4, 1e7):
        decay, phi = bristle_step(rate, h)
        const, slope = stepped_friction(normal, z0, decay, phi, h, KS, KD)
        assert slope < 0.0
        for v1 in (-0.1, 0.0, 0.05):
            z1 = decay * z0 + phi * v1
            assert const + slope * v1 == pytest.approx(-normal * (KS * z1 + KD * (z1 - z0) / h), rel=1e-12, abs=1e-12)


def test_dissipation_is_non_negative_inside_the_bristle_bound():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        v = rng.uniform(-0.5, 0.5)
        g = steady_deflection(v, MU_S, MU_K, VC, KS)
        z = rng.uniform(-1.0, 1.0) * MU_S / KS  # |z| <= mu_s / K_s, reachable from z = 0
        assert dissipation_rate(rng.uniform(0, 500), z, v, 1 / g, KS, KD) >= -1e-12
