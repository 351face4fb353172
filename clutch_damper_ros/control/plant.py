"""The plant a controller is designed on (no ROS import): the kernel's own step linearised at a
gear's operating point, over a controller period, and reduced to the driveline's slow modes
(steps 1-3 of `control.design`), and the model its observer predicts with.

1. **Linearise** (`linear_plant`): X = (q, v, z) goes one kernel step h to Phi(X, T_e);
   A_h = dPhi/dX and b_h = dPhi/dT_e by central differences of the kernel itself.
2. **Period**: A = A_h^N and b = (A_h^(N-1) + ... + 1) b_h for T_e held over T = N h.
3. **Reduce** (`reduce_plant`): the modes below the cut-off in real modal coordinates, the
   faster ones' steady share kept as a feedthrough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.parameters import Parameters

if TYPE_CHECKING:
    from .design import GearDesign

# the measured speeds an ECU may use, as weights on (engine, turbine, gearbox, wheel_left,
# wheel_right, vehicle) speeds; "twist" = w_e / G - (w_l + w_r) / 2 (needs the gear's G)
MEASUREMENTS = ("engine", "turbine", "gearbox", "wheels", "vehicle", "twist")
DEFAULT_MEASUREMENTS = ("engine", "wheels")
RIGID_HZ = 0.2  # |s| / 2 pi below this: the car rolling, estimated but not fed back
DEFAULT_CUTOFF_HZ = 30.0  # modes kept: the shuffle (~5 Hz) and the gearbox mode (~17 Hz at 100 N*m)
OBSERVABLE_RATIO = 1e-6  # a mode is unobservable if |C v| / |v| (per unit speed) is below this
LIMITS = ("sliding", "sticking")


class DesignError(ValueError):
    """A design request that cannot be met (the message says why)."""


def measurement_rows(names, ratio: float) -> np.ndarray:
    """(len(names), 6): each measurement as weights on the six body speeds."""
    rows = []
    for name in names:
        w = np.zeros(6)
        if name == "engine":
            w[0] = 1.0
        elif name == "turbine":
            w[1] = 1.0
        elif name == "gearbox":
            w[2] = 1.0
        elif name == "wheels":
            w[3] = w[4] = 0.5
        elif name == "vehicle":
            w[5] = 1.0
        elif name == "twist":
            w[0] = 1.0 / ratio
            w[3] = w[4] = -0.5
        else:
            raise DesignError(f"unknown measurement {name!r}: one of {', '.join(MEASUREMENTS)}")
        rows.append(w)
    if not rows:
        raise DesignError("no measurement: the observer needs at least one speed (e.g. engine, wheels)")
    return np.array(rows)


# ---------------------------------------------------------------------------------------------
@dataclass
class LinearPlant:
    """The kernel's step at one gear's operating point, over one controller period."""

    gear: int
    overall_ratio: float
    period_s: float
    a: np.ndarray  # (n, n) X(k+1) = a X(k) + b u(k), deviations from the operating point, the
    #                angles relative to the vehicle's (X without the vehicle's angle)
    b: np.ndarray  # (n,) per N*m of engine torque
    b_resistance: np.ndarray  # (n,) per N*m of extra road resistance at the wheels
    c_speeds: np.ndarray  # (6, n): the six body speeds
    c_torque: np.ndarray  # (n,): the damper torque T_1 (pump side)
    engine_torque_nm: float  # the operating point: T_e, the extra resistance balancing it, the six speeds, T_1
    resistance_nm: float
    speeds_rad_per_s: np.ndarray
    damper_torque_nm: float
    vehicle_speed_m_per_s: float


def gear_ratio(params: Parameters, gear: int) -> float:
    """G of ``gear``; DesignError for neutral or an unknown gear."""
    try:
        ratio = params.overall_ratio(gear)
    except ValueError as exc:
        raise DesignError(f"gear {gear}: {exc}") from None
    if ratio == 0.0:
        raise DesignError(f"gear {gear} has no ratio (neutral): there is no driveline to damp")
    return ratio


def linear_plant(params: Parameters, gear: int, period_s: float, vehicle_speed_m_per_s: float,
                 engine_torque_nm: float, limit: str = "sliding") -> LinearPlant:
    """Linearise the kernel's step at rolling in ``gear`` under ``engine_torque_nm`` (steps 1-2)."""
    from ..analyses.linear import (damper_torque_at, limit_parameters, one_step, operating_point, step_jacobian,
                                   _state)

    if limit not in LIMITS:
        raise DesignError(f"unknown limit {limit!r}: one of {', '.join(LIMITS)}")
    ratio = gear_ratio(params, gear)
    point = operating_point(limit_parameters(params, limit), gear, vehicle_speed_m_per_s, engine_torque_nm)
    sim = point.sim
    h = sim.time_step_s
    steps = period_s / h
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise DesignError(f"the period {period_s} s is not a whole number of kernel steps of {h} s")
    steps = int(round(steps))
    a_h = step_jacobian(point)
    du = 1.0
    b_h = (one_step(sim, _state(sim), du) - one_step(sim, _state(sim), -du)) / (2.0 * du)
    bw_h = (one_step(sim, _state(sim), resistance_change_nm=du)
            - one_step(sim, _state(sim), resistance_change_nm=-du)) / (2.0 * du)
    a = np.eye(a_h.shape[0])
    b = np.zeros(a_h.shape[0])
    bw = np.zeros(a_h.shape[0])
    for _ in range(steps):  # b = sum A_h^k b_h, A = A_h^N
        b = a_h @ b + b_h
        bw = a_h @ bw + bw_h
        a = a_h @ a
    n = sim.q.size
    body = sim.body_indices
    c_speeds = np.zeros((len(body), a.shape[0]))
    for k, index in enumerate(body):
        c_speeds[k, n + index] = 1.0
    base = _state(sim)
    scale = np.maximum(np.abs(base) * 1e-7, 1e-9)
    c_torque = np.empty(base.size)
    for j in range(base.size):
        e = np.zeros(base.size)
        e[j] = scale[j]
        c_torque[j] = (damper_torque_at(sim, base + e) - damper_torque_at(sim, base - e)) / (2.0 * scale[j])
    # Turning every body on by the same angle (engine side by G) changes no force: A r = r, a
    # double eigenvalue 1 with the car's speed that differences split into +-0.02 1/s.  The
    # angles are taken relative to the vehicle's instead (its own angle dropped).
    vehicle = sim.vehicle_index
    rigid = np.zeros(base.size)
    rigid[body] = 1.0  # after the differential
    rigid[sim.engine_side_indices] = ratio
    keep = np.array([i for i in range(base.size) if i != vehicle])
    relative = np.eye(base.size) - np.outer(rigid, np.eye(base.size)[vehicle])
    a = (relative @ a)[np.ix_(keep, keep)]
    b, bw = (relative @ b)[keep], (relative @ bw)[keep]
    return LinearPlant(gear, ratio, steps * h, a, b, bw, c_speeds[:, keep], c_torque[keep], engine_torque_nm,
                       float(sim.extra_resistance_nm), sim.v[body].copy(), damper_torque_at(sim, base), vehicle_speed_m_per_s)


# ---------------------------------------------------------------------------------------------
@dataclass
class ReducedPlant:
    """The kept modes in real coordinates xi (step 3): x ~ basis @ xi."""

    a: np.ndarray  # (m, m)
    b: np.ndarray  # (m,)
    b_resistance: np.ndarray  # (m,)
    c_speeds: np.ndarray  # (6, m)
    c_torque: np.ndarray  # (m,)
    d_torque: float  # the discarded modes' steady T_1 per N*m held ...
    d_torque_resistance: float  # ... and per N*m of resistance
    d_speeds: np.ndarray  # (6,) the discarded modes' steady speeds per N*m held ...
    d_speeds_resistance: np.ndarray  # (6,) ... and per N*m of resistance
    rigid: np.ndarray  # (m,) bool: coordinates of rigid modes (not fed back)
    shuffle: np.ndarray  # (m,) bool: the two coordinates of the lowest oscillatory mode
    eigenvalues_s: np.ndarray  # (m,) complex s of each coordinate's mode (1/s)
    discarded_s: np.ndarray  # the modes left out, s


def continuous_rates(lam: np.ndarray, period_s: float) -> np.ndarray:
    """s = ln(lambda) / T; -inf for lambda = 0 (a mode the step removes at once)."""
    lam = np.asarray(lam, dtype=complex)
    out = np.full(lam.shape, -np.inf + 0j)
    nonzero = np.abs(lam) > 0.0
    out[nonzero] = np.log(lam[nonzero]) / period_s
    return out


def reduce_plant(plant: LinearPlant, measured_rows: np.ndarray, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 names=()) -> ReducedPlant:
    """Modal truncation of ``plant`` to the modes below ``cutoff_hz``; DesignError if the rigid
    mode (the car's speed) is unobservable from the measurements (``measured_rows`` over the six
    speeds, named ``names``): a stable mode they do not see is only predicted (detectable), the
    car's speed would drift."""
    lam, vec = np.linalg.eig(plant.a)
    left = np.linalg.inv(vec)
    s = continuous_rates(lam, plant.period_s)
    c_meas = measured_rows @ plant.c_speeds
    cols, rows, kinds, s_of = [], [], [], []
    discarded = []
    d_torque = d_torque_resistance = 0.0
    d_speeds, d_speeds_resistance = np.zeros(6), np.zeros(6)
    done = set()
    for k in np.argsort(np.abs(s)):
        if k in done:
            continue
        pair = None
        if abs(lam[k].imag) > 1e-12 * abs(lam[k]):
            if s[k].imag < 0.0:
                continue  # taken with its conjugate
            pair = int(np.argmin(np.abs(lam - np.conj(lam[k])) + (np.arange(lam.size) == k)))
            done.add(pair)
        done.add(k)
        v, w = vec[:, k], left[k, :]
        norm = np.linalg.norm(plant.c_speeds @ v) or 1.0  # per unit of its speeds
        seen = np.abs(c_meas @ v) / norm
        if not np.isfinite(s[k]) or abs(s[k]) / (2.0 * math.pi) >= cutoff_hz:
            discarded.append(s[k])
            twice = 2.0 if pair is not None else 1.0  # a pair: the mode and its conjugate
            for inp, speeds in ((plant.b, d_speeds), (plant.b_resistance, d_speeds_resistance)):
                held = (w @ inp) / (1.0 - lam[k])
                gain = float((twice * (plant.c_torque @ v) * held).real)
                speeds += (twice * (plant.c_speeds @ v) * held).real
                if inp is plant.b:
                    d_torque += gain
                else:
                    d_torque_resistance += gain
            continue
        rigid = abs(s[k]) / (2.0 * math.pi) < RIGID_HZ
        if rigid and seen.max() < OBSERVABLE_RATIO:  # a stable mode unseen is only predicted (detectable)
            raise DesignError(f"the measurements ({', '.join(names)}) cannot see the car's rolling (s = {s[k].real:.3g} "
                              "1/s): no observer can estimate the state; add an absolute speed (engine, wheels)")
        if pair is None:
            cols.append(v.real)
            rows.append(w.real)
            kinds.append("rigid" if rigid else "real")
            s_of.append(s[k])
        else:  # x = 2 Re(v c) = vr xi1 + vi xi2 with xi1 = 2 Re c, xi2 = -2 Im c, c = w x
            cols += [v.real, v.imag]
            rows += [2.0 * w.real, -2.0 * w.imag]
            kinds += ["rigid" if rigid else "pair"] * 2
            s_of += [s[k], s[k]]
    basis = np.array(cols).T
    project = np.array(rows)
    a = project @ plant.a @ basis
    kinds = np.array(kinds)
    is_pair = kinds == "pair"
    shuffle = np.zeros(kinds.size, dtype=bool)
    if not is_pair.any():
        raise DesignError(f"no oscillatory driveline mode below {cutoff_hz} Hz: nothing to damp")
    first = int(np.nonzero(is_pair)[0][0])
    shuffle[first:first + 2] = True
    return ReducedPlant(a, project @ plant.b, project @ plant.b_resistance, plant.c_speeds @ basis,
                        plant.c_torque @ basis, d_torque, d_torque_resistance, d_speeds, d_speeds_resistance,
                        kinds == "rigid", shuffle, np.array(s_of), np.array(discarded))


# ---------------------------------------------------------------------------------------------
def augmented_model(reduced: ReducedPlant) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the observer's model: the kept modes and the road resistance's deviation w
    from the operating point's, held (w+ = w): xi+ = A xi + b u + b_w w.  Estimating w makes the
    loop offset-free against what the linear model gets wrong about the car's load."""
    m = reduced.a.shape[0]
    a = np.zeros((m + 1, m + 1))
    a[:m, :m] = reduced.a
    a[:m, m] = reduced.b_resistance
    a[m, m] = 1.0
    b = np.append(reduced.b, 0.0)
    return a, b


def observer_model(design: GearDesign) -> tuple[np.ndarray, np.ndarray]:
    """`augmented_model` of a schedule's design (what its observer predicts with)."""
    arrays = design.arrays()
    return augmented_model(_AsReduced(arrays["a"], arrays["b"], arrays["b_resistance"]))


class _AsReduced:
    """What `augmented_model` reads of a reduced plant."""

    def __init__(self, a, b, b_resistance):
        self.a, self.b, self.b_resistance = a, b, b_resistance
