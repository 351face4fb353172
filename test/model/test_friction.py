"""The extended Dahl model's discrete step against independent integration (doc/model.md s2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.model.friction import (
    bristle_along_ramp, bristle_rate, dissipation_rate, friction_force, midpoint_sliding_terms, ramp_reach,
    sliding_terms, steady_deflection, steady_friction_coefficient, stepped_friction, stribeck_terms,
)

MU_S, MU_K, VC, KS, KD = 0.12, 0.08, 0.01, 1e5, 0.01


def _rk4_bristle(z0, v, h, n=20000):
    """z' = v (1 - sign(v) z / g(v)) by RK4 with many small steps: an independent solution."""
    g = steady_deflection(v, MU_S, MU_K, VC, KS)
    z, dt = z0, h / n
    rate = lambda zz: v - abs(v) * zz / g  # noqa: E731
    for _ in range(n):
        k1 = rate(z)
        k2 = rate(z + 0.5 * dt * k1)
        k3 = rate(z + 0.5 * dt * k2)
        k4 = rate(z + dt * k3)
        z += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


@pytest.mark.parametrize("z0, v", [(0.0, 1e-4), (3e-7, 0.002), (-9e-7, 0.02), (8e-7, -0.3), (1e-6, 0.0)])
def test_step_solves_the_bristle_equation_exactly(z0, v):
    h, normal = 1e-4, 120.0
    g, dg, decay = sliding_terms(v, h, MU_S, MU_K, 1 / VC, KS)
    f, df, z1 = stepped_friction(normal, z0, v, h, g, dg, decay, KS, KD)
    assert z1 == pytest.approx(_rk4_bristle(z0, v, h), rel=1e-9, abs=1e-18)
    assert f == pytest.approx(-normal * (KS * z1 + KD * (z1 - z0) / h), rel=1e-12)
    if v != 0.0:  # the slope the integrator linearises with
        dv = abs(v) * 1e-6
        g2, dg2, e2 = sliding_terms(v + dv, h, MU_S, MU_K, 1 / VC, KS)
        f2, _, _ = stepped_friction(normal, z0, v + dv, h, g2, dg2, e2, KS, KD)
        assert df == pytest.approx((f2 - f) / dv, rel=1e-4, abs=1e-6)


def _rk4_bristle_on_ramp(z0, u0, u1, h, n=4000):
    """z' = v (1 - sign(v) z / g(v)) with v going linearly from u0 to u1 over h, by RK4, split
    where v changes sign so that each part is smooth."""
    accel = (u1 - u0) / h
    parts = [(0.0, -u0 / accel), (-u0 / accel, h)] if u0 * u1 < 0.0 else [(0.0, h)]
    z = z0

    def rate(t, zz):
        v = u0 + accel * t
        return v - abs(v) * zz / steady_deflection(v, MU_S, MU_K, VC, KS)

    for t0, t1 in parts:
        dt = (t1 - t0) / n
        for j in range(n):
            t = t0 + j * dt
            k1 = rate(t, z)
            k2 = rate(t + 0.5 * dt, z + 0.5 * dt * k1)
            k3 = rate(t + 0.5 * dt, z + 0.5 * dt * k2)
            k4 = rate(t + dt, z + dt * k3)
            z += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


@pytest.mark.parametrize("reversal", [False, True])
def test_the_ramp_state_is_an_order_above_the_held_step(reversal):
    """The error control's bristle term is |held step - ramp state| (kernel/control.py): that is
    the held step's own error only if the ramp state's error is of higher order.  Local errors
    on a velocity ramp of 40 m/s^2 (through zero at a third of the step, or from 4 mm/s)."""
    accel, z0 = 40.0, -3e-7
    errors = []
    for h in (5e-5, 2.5e-5):
        u0 = -accel * h / 3.0 if reversal else 0.004
        u1 = u0 + accel * h
        exact = _rk4_bristle_on_ramp(z0, u0, u1, h)
        g, dg, decay = sliding_terms(u1, h, MU_S, MU_K, 1 / VC, KS)
        held = stepped_friction(100.0, z0, u1, h, g, dg, decay, KS, KD)[2]
        ramp = bristle_along_ramp(z0, u0, u1, h, MU_S, MU_K, 1 / VC, KS)
        errors.append((abs(held - exact), abs(ramp - exact)))
        assert abs(ramp - exact) < 0.01 * abs(held - exact)
    (held_coarse, ramp_coarse), (held_fine, ramp_fine) = errors
    assert 3.0 < held_coarse / held_fine < 5.0  # local error h^2: first order
    assert ramp_coarse / ramp_fine > 6.0  # h^3: second order


@pytest.mark.parametrize("mu_k", [MU_S, MU_K])
def test_the_ramp_state_stays_within_its_reach(mu_k):
    """The error control skips the ramp state of a coil whose bound (ramp_reach) cannot raise the
    estimate; the bound must hold for every start, velocity pair and step."""
    rng = np.random.default_rng(3)
    g_max, inv_g_min = max(MU_S, mu_k) / KS, KS / min(MU_S, mu_k)
    closest = 0.0
    for _ in range(20000):
        h = 10.0 ** rng.uniform(-6, -3)
        u0, u1 = rng.choice([-1.0, 1.0], 2) * 10.0 ** rng.uniform(-5, 0, 2)
        z0 = rng.uniform(-1.0, 1.0) * g_max
        moved = abs(bristle_along_ramp(z0, u0, u1, h, MU_S, mu_k, 1 / VC, KS) - z0)
        reach = ramp_reach(z0, u0, u1, h, g_max, inv_g_min)
        assert moved <= reach
        closest = max(closest, moved / reach)
    assert closest > 0.3  # a bound, not a wild one


@pytest.mark.parametrize("v", [0.003, 0.01, 0.05, -0.2])
def test_steady_sliding_reaches_the_stribeck_curve(v):
    h, normal, z = 1e-4, 150.0, 0.0
    g, dg, decay = sliding_terms(v, h, MU_S, MU_K, 1 / VC, KS)
    for _ in range(300):
        f, _, z = stepped_friction(normal, z, v, h, g, dg, decay, KS, KD)
    assert z == pytest.approx(math.copysign(g, v), rel=1e-9)
    mu = steady_friction_coefficient(v, MU_S, MU_K, VC)
    assert f == pytest.approx(-math.copysign(mu * normal, v), rel=1e-9)
    assert friction_force(normal, z, v, 1 / g, KS, KD) == pytest.approx(f, rel=1e-9)
    assert bristle_rate(z, v, 1 / g) == pytest.approx(0.0, abs=1e-12)


def test_flat_curve_needs_no_velocity_dependence():
    g1, dg1, _ = sliding_terms(0.001, 1e-4, 0.07, 0.07, 1 / VC, KS)
    g2, dg2, _ = sliding_terms(0.5, 1e-4, 0.07, 0.07, 1 / VC, KS)
    assert g1 == g2 == pytest.approx(0.07 / KS) and dg1 == dg2 == 0.0


def test_dissipation_is_non_negative_inside_the_bristle_bound():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        v = rng.uniform(-0.5, 0.5)
        g = steady_deflection(v, MU_S, MU_K, VC, KS)
        z = rng.uniform(-1.0, 1.0) * MU_S / KS  # |z| <= mu_s / K_s, reachable from z = 0
        assert dissipation_rate(rng.uniform(0, 500), z, v, 1 / g, KS, KD) >= -1e-12


def test_the_midpoint_terms_take_g_after_a_reversal_and_keep_the_stuck_bristle_implicit():
    """Across a reversal g is the part after it (its mean velocity u1 / 2, as bristle_along_ramp);
    E stays at the end velocity, so a stuck bristle's step is backward Euler (L-stable), not the
    trapezoid that rang at the bristle's 4 kHz."""
    h = 1e-4
    g, dg, decay = midpoint_sliding_terms(-0.004, 0.01, h, MU_S, MU_K, 1 / VC, KS)
    g_after, dg_after = stribeck_terms(0.005, MU_S, MU_K, 1 / VC, KS)
    assert g == g_after and dg == 0.5 * dg_after
    assert decay == math.exp(-0.01 * h / g)
    g, _, _ = midpoint_sliding_terms(0.02, 0.04, h, MU_S, MU_K, 1 / VC, KS)
    assert g == stribeck_terms(0.03, MU_S, MU_K, 1 / VC, KS)[0]
    # stuck: the end force's slope in v1 is the backward-Euler bristle's, -|N| (K_s h + K_d)
    normal, v1 = 150.0, 1e-9
    f, df, _ = stepped_friction(normal, 0.0, v1, h, *midpoint_sliding_terms(0.0, v1, h, MU_S, MU_K, 1 / VC, KS), KS, KD)
    assert df == pytest.approx(-normal * (KS * h + KD), rel=1e-3)
