"""Controllers designed from the plant itself (no ROS import): the kernel's own step, linearised
at each gear's operating point, reduced to the driveline's slow modes, with an LQR state
feedback on them and a Kalman observer on the speeds an ECU measures, at the controller's period.

1. **Linearise** (`linear_plant`): X = (q, v, z) goes one kernel step h to Phi(X, T_e);
   A_h = dPhi/dX and b_h = dPhi/dT_e by central differences of the kernel itself
   (`analyses.linear`, fixed steps), the measured speeds and the damper torque T_1 (pump side,
   doc/model.md Eq. 8) as rows over X.
2. **Period**: T_e is held over a controller period T = N h, so A = A_h^N and
   b = (A_h^(N-1) + ... + 1) b_h: exact for the linearised step.
3. **Reduce** (`reduce_plant`): the eigenvalues lambda of A, s = ln(lambda) / T.  Kept, in real
   modal coordinates xi: the modes below ``cutoff_hz``.  Among them the *rigid* one (|s| below
   RIGID_HZ: the car rolling) is estimated but not fed back, the others (the shuffle and the
   next driveline modes) are.  What the faster modes contribute to T_1 and to the speeds in
   steady state is kept as a feedthrough.  The angles are taken relative to the vehicle's: a
   common turn of every body is no state (`linear_plant`).
4. **Feedback** u = u_ff - K (xi - xi*): discrete LQR (python-control ``dlqr``) on the
   driveline modes, cost (T_1 - T_1*)^2 + r (T_e - T_e*)^2; xi* is the modes' steady response to
   the held torque u_ff, so the feedback acts on the oscillation only.
5. **Feedforward** u_ff: the torque under which the reduced model's damper carries the demand
   in steady acceleration.  The demand reaches it through a first-order reference filter
   (``reference_time_constant_s``): a step in xi* would kick the modes.
6. **Observer**: the steady-state Kalman filter (``dlqe``) of the reduced model and the road
   resistance (held, estimated: offset-free), the engine torque and the resistance as process
   noise, from the measured speeds (deviations from the operating point, with the discarded
   modes' steady share: under the road's 665 N*m off the operating point's resistance it is
   0.0065 rad/s at the wheels, and left out it cost 0.6 % of the demand).

Refused with a clear message (DesignError): a gear without a ratio (neutral, unknown), an
unknown measurement, measurements that cannot see the car's speed (the twist speed alone), a
period that is not a whole number of kernel steps.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..model.parameters import Parameters

# the measured speeds an ECU may use, as weights on (engine, turbine, gearbox, wheel_left,
# wheel_right, vehicle) speeds; "twist" = w_e / G - (w_l + w_r) / 2 (needs the gear's G)
MEASUREMENTS = ("engine", "turbine", "gearbox", "wheels", "vehicle", "twist")
DEFAULT_MEASUREMENTS = ("engine", "wheels")
RIGID_HZ = 0.2  # |s| / 2 pi below this: the car rolling, estimated but not fed back
DEFAULT_CUTOFF_HZ = 30.0  # modes kept: the shuffle (~5 Hz) and the gearbox mode (~17 Hz at 100 N*m)
DEFAULT_ENGINE_TORQUE_WEIGHT = 0.02  # r: 1 N*m of damper-torque error is worth 7 N*m of engine torque (sqrt r = 0.14)
DEFAULT_REFERENCE_TIME_CONSTANT_S = 0.02  # the demand reaches the loop through a first-order filter of this
OBSERVABLE_RATIO = 1e-6  # a mode is unobservable if |C v| / |v| (per unit speed) is below this
PROCESS_NOISE_NM = 5.0  # observer: torque disturbance, N*m (1 sigma per period) ...
RESISTANCE_NOISE_NM = 2.0  # ... the road resistance's random walk, N*m at the wheels per period ...
SPEED_NOISE_RAD_PER_S = 0.05  # ... and speed-sensor noise, rad/s (1 sigma)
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
    J = sim.elements
    n = J + 6
    body = [0, J + 1, J + 2, J + 3, J + 4, J + 5]
    c_speeds = np.zeros((6, a.shape[0]))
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
    vehicle = J + 5
    rigid = np.zeros(base.size)
    rigid[[0, J + 1, J + 2]] = ratio
    rigid[[J + 3, J + 4, J + 5]] = 1.0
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


def _continuous(lam: np.ndarray, period_s: float) -> np.ndarray:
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
    s = _continuous(lam, plant.period_s)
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
def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float) -> np.ndarray:
    """The discrete LQR gain K (u = -K x) minimising sum x'Qx + r u^2 (python-control dlqr)."""
    import control

    k, _, _ = control.dlqr(a, b.reshape(-1, 1), q, np.array([[r]]))
    return np.asarray(k).ravel()


def design_feedback(reduced: ReducedPlant, engine_torque_weight: float) -> np.ndarray:
    """K over all kept coordinates (0 on the rigid ones): the LQR on the driveline modes with the
    cost sum (T_1 - T_1*)^2 + r (T_e - T_e*)^2, in N*m, r = ``engine_torque_weight`` (Bryson:
    sqrt(r) is the damper-torque error worth one N*m of extra engine torque)."""
    fed = ~reduced.rigid
    c = reduced.c_torque[fed]
    k = lqr_gain(reduced.a[np.ix_(fed, fed)], reduced.b[fed], np.outer(c, c), engine_torque_weight)
    full = np.zeros(reduced.a.shape[0])
    full[fed] = k
    return full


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


def observer_gain(reduced: ReducedPlant, c_meas: np.ndarray, d_meas_resistance: np.ndarray) -> np.ndarray:
    """The steady-state Kalman gain M of the current estimate of (xi, w) (x+ = x- + M (y - C x-)),
    the engine torque and the resistance as process noise; C = (c_meas, d_meas_resistance).
    python-control's dlqe answers the predictor's A M and the prior covariance P;
    M = P C' (C P C' + R)^-1."""
    import control

    a, b = augmented_model(reduced)
    m = c_meas.shape[0]
    c = np.hstack([c_meas, np.asarray(d_meas_resistance).reshape(-1, 1)])
    noise_in = np.zeros((a.shape[0], 2))
    noise_in[:, 0] = b
    noise_in[-1, 1] = 1.0
    qn = np.diag([PROCESS_NOISE_NM ** 2, RESISTANCE_NOISE_NM ** 2])
    rn = np.eye(m) * SPEED_NOISE_RAD_PER_S ** 2
    try:
        _, prior, _ = control.dlqe(a, noise_in, c, qn, rn)
    except Exception as exc:  # noqa: BLE001 - python-control raises several kinds for an undetectable pair
        raise DesignError(f"no observer from these measurements: {exc}") from None
    prior = np.asarray(prior)
    return prior @ c.T @ np.linalg.inv(c @ prior @ c.T + rn)


# ---------------------------------------------------------------------------------------------
@dataclass
class GearDesign:
    """One gear's controller: reduced model, gains and operating point (what the schedule holds)."""

    gear: int
    overall_ratio: float
    period_s: float
    measurements: list[str]
    a: list  # (m, m) the reduced model, deviations from the operating point:
    b: list  # (m,) xi+ = a xi + b (T_e - engine_torque_nm) + b_resistance (resistance - resistance_nm)
    b_resistance: list  # (m,)
    c_measured: list  # (p, m)
    c_torque: list  # (m,)
    d_torque: float  # the discarded modes' steady T_1 per N*m of T_e held ...
    d_torque_resistance: float  # ... and per N*m of resistance
    d_measured: list  # (p,) their steady share of each measurement per N*m of T_e held ...
    d_measured_resistance: list  # (p,) ... and per N*m of resistance (its column in the observer's C)
    rigid: list  # (m,) bool
    feedback_gain: list  # K (m,): u = u_ff - K (xi - xi*)
    observer_gain: list  # M (m + 1, p): the current estimate's Kalman gain over (xi, w) (augmented_model)
    steady_response: list  # xi* per N*m of T_e held: (I - A)^-1 b on the driveline modes, 0 on the rigid
    steady_response_resistance: list  # ... and per N*m of resistance
    torque_per_nm: float  # steady T_1 per N*m of T_e (the discarded modes' share in it) ...
    torque_per_resistance: float  # ... and per N*m of resistance
    engine_torque_nm: float  # operating point: T_e, and the extra resistance that balanced it there
    resistance_nm: float
    measured_nm: list  # the measurements' values at it
    damper_torque_nm: float
    vehicle_speed_m_per_s: float
    limit: str
    engine_torque_weight: float  # r of the LQR
    reference_time_constant_s: float
    open_loop_poles_hz: list = field(default_factory=list)  # [(f damped, zeta)] of the kept modes
    closed_loop_poles_hz: list = field(default_factory=list)
    discarded_hz: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(getattr(self, name), dtype=float) for name in
                ("a", "b", "b_resistance", "c_measured", "c_torque", "feedback_gain", "observer_gain",
                 "steady_response", "steady_response_resistance", "measured_nm", "d_measured",
                 "d_measured_resistance")}

    def observer_output(self) -> np.ndarray:
        """C of the observer over (xi, w): the kept modes' speeds and, for w, the discarded modes'
        steady share (the road is hundreds of N*m off the operating point's resistance)."""
        arrays = self.arrays()
        return np.hstack([arrays["c_measured"], arrays["d_measured_resistance"].reshape(-1, 1)])

    def feedforward_nm(self, demand_nm: float, resistance_nm: float = 0.0) -> float:
        """u_ff: the engine torque under which the reduced model's damper carries ``demand_nm`` in
        steady acceleration, with ``resistance_nm`` of extra road resistance (0 on the road)."""
        dw = resistance_nm - self.resistance_nm
        return self.engine_torque_nm + (demand_nm - self.damper_torque_nm - self.torque_per_resistance * dw) \
            / self.torque_per_nm


def _poles(a: np.ndarray, period_s: float) -> list[list[float]]:
    s = _continuous(np.linalg.eigvals(a), period_s)
    s = s[s.imag >= -1e-9]
    return [[float(abs(x.imag) / (2.0 * math.pi)), float(-x.real / abs(x)) if abs(x) > 0 else 1.0]
            for x in sorted(s, key=abs)]


def paper_engine_speed_rpm(params: Parameters) -> float:
    """The engine speed the paper run starts at (paper_step.*: 40 km/h in 3rd, 2353 rpm)."""
    w_wheels = params["paper_step.initial_vehicle_speed_m_per_s"] / params["vehicle.tyre_radius_m"]
    return w_wheels * params.overall_ratio(params["paper_step.gear"]) * 30.0 / math.pi


def design_gear(params: Parameters, gear: int, period_s: float, measurements=DEFAULT_MEASUREMENTS,
                vehicle_speed_m_per_s: float | None = None, engine_torque_nm: float | None = None,
                engine_torque_weight: float = DEFAULT_ENGINE_TORQUE_WEIGHT,
                reference_time_constant_s: float = DEFAULT_REFERENCE_TIME_CONSTANT_S, limit: str = "sliding",
                cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> GearDesign:
    """The controller of one gear (module docstring), at rolling ``vehicle_speed_m_per_s``
    (default: the paper run's engine speed, `paper_engine_speed_rpm`, in every gear) under
    ``engine_torque_nm`` (default: the paper step's, paper_step.engine_torque_after_nm)."""
    from ..analyses.linear import vehicle_speed_for

    if not engine_torque_weight > 0.0:
        raise DesignError(f"the engine torque's weight must be > 0, got {engine_torque_weight}")
    if not reference_time_constant_s >= 0.0:
        raise DesignError(f"the reference filter's time constant must be >= 0 s, got {reference_time_constant_s}")
    if not cutoff_hz > 0.0:
        raise DesignError(f"the cut-off must be > 0 Hz, got {cutoff_hz}")
    measurements = list(measurements)
    ratio = gear_ratio(params, gear)
    rows = measurement_rows(measurements, ratio)
    if engine_torque_nm is None:
        engine_torque_nm = params["paper_step.engine_torque_after_nm"]
    if vehicle_speed_m_per_s is None:
        vehicle_speed_m_per_s = vehicle_speed_for(params, gear, paper_engine_speed_rpm(params))
    plant = linear_plant(params, gear, period_s, vehicle_speed_m_per_s, engine_torque_nm, limit)
    reduced = reduce_plant(plant, rows, cutoff_hz, measurements)
    c_meas = rows @ reduced.c_speeds
    k = design_feedback(reduced, engine_torque_weight)
    gain = observer_gain(reduced, c_meas, rows @ reduced.d_speeds_resistance)
    fed = ~reduced.rigid
    m = reduced.a.shape[0]
    steady = np.zeros(m)
    steady_w = np.zeros(m)
    relax = np.eye(int(fed.sum())) - reduced.a[np.ix_(fed, fed)]
    steady[fed] = np.linalg.solve(relax, reduced.b[fed])
    steady_w[fed] = np.linalg.solve(relax, reduced.b_resistance[fed])
    torque_per_nm = float(reduced.c_torque @ steady + reduced.d_torque)
    torque_per_resistance = float(reduced.c_torque @ steady_w + reduced.d_torque_resistance)
    if not torque_per_nm > 0.0:
        raise DesignError(f"gear {gear}: the damper carries {torque_per_nm:.3g} N*m per N*m of engine torque "
                          "in steady acceleration: no feedforward")
    closed = reduced.a - np.outer(reduced.b, k)
    return GearDesign(
        gear=gear, overall_ratio=ratio, period_s=plant.period_s, measurements=measurements,
        a=reduced.a.tolist(), b=reduced.b.tolist(), b_resistance=reduced.b_resistance.tolist(),
        c_measured=c_meas.tolist(), c_torque=reduced.c_torque.tolist(), d_torque=reduced.d_torque,
        d_torque_resistance=reduced.d_torque_resistance, d_measured=(rows @ reduced.d_speeds).tolist(),
        d_measured_resistance=(rows @ reduced.d_speeds_resistance).tolist(), rigid=reduced.rigid.tolist(),
        feedback_gain=k.tolist(), observer_gain=gain.tolist(), steady_response=steady.tolist(),
        steady_response_resistance=steady_w.tolist(), torque_per_nm=torque_per_nm,
        torque_per_resistance=torque_per_resistance, engine_torque_nm=engine_torque_nm,
        resistance_nm=plant.resistance_nm, measured_nm=(rows @ plant.speeds_rad_per_s).tolist(),
        damper_torque_nm=plant.damper_torque_nm, vehicle_speed_m_per_s=vehicle_speed_m_per_s, limit=limit,
        engine_torque_weight=engine_torque_weight, reference_time_constant_s=reference_time_constant_s,
        open_loop_poles_hz=_poles(reduced.a, plant.period_s), closed_loop_poles_hz=_poles(closed, plant.period_s),
        discarded_hz=sorted(float(abs(x) / (2.0 * math.pi)) for x in reduced.discarded_s if x.imag >= 0.0))


# ---------------------------------------------------------------------------------------------
SCHEDULE_FORMAT = "clutch_damper_ros gain schedule 1"


@dataclass
class GainSchedule:
    """One design per gear, as written by ``clutch-damper design-controller`` (schedule.json)."""

    gears: dict[int, GearDesign]
    plant_source: str = ""

    @property
    def period_s(self) -> float:
        return next(iter(self.gears.values())).period_s

    def to_json(self) -> str:
        return json.dumps({"format": SCHEDULE_FORMAT, "plant": self.plant_source,
                           "gears": {str(g): asdict(d) for g, d in sorted(self.gears.items())}}, indent=1)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.to_json() + "\n", encoding="utf-8")
        return path


def load_schedule(path: str | Path) -> GainSchedule:
    """A schedule.json (DesignError with the file's name if it is not one)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DesignError(f"{path}: not a readable gain schedule: {exc}") from None
    return schedule_from_json(text, str(path))


def schedule_from_json(text: str, path: str) -> GainSchedule:
    """A schedule from its JSON text (``path`` names it in errors)."""
    try:
        document = json.loads(text)
    except ValueError as exc:
        raise DesignError(f"{path}: not a readable gain schedule: {exc}") from None
    if not isinstance(document, dict) or document.get("format") != SCHEDULE_FORMAT:
        raise DesignError(f"{path}: not a gain schedule (format {SCHEDULE_FORMAT!r} expected)")
    gears = {}
    try:
        for key, entry in document["gears"].items():
            gears[int(key)] = GearDesign(**entry)
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignError(f"{path}: a gear's design is incomplete: {exc}") from None
    if not gears:
        raise DesignError(f"{path}: no gear in the schedule")
    periods = {d.period_s for d in gears.values()}
    if len(periods) != 1:
        raise DesignError(f"{path}: the gears were designed for different periods {sorted(periods)}")
    for d in gears.values():
        arrays = d.arrays()
        m = len(d.b)
        if arrays["a"].shape != (m, m) or arrays["feedback_gain"].shape != (m,) or \
                arrays["observer_gain"].shape != (m + 1, len(d.measurements)) or \
                arrays["d_measured"].shape != (len(d.measurements),) or not all(
                    np.isfinite(x).all() for x in arrays.values()):
            raise DesignError(f"{path}: gear {d.gear}'s matrices do not fit together or are not finite")
    return GainSchedule(gears, str(document.get("plant", "")))


def design_schedule(params: Parameters, gears, period_s: float, **options) -> GainSchedule:
    return GainSchedule({g: design_gear(params, g, period_s, **options) for g in gears}, params.source)


# ---------------------------------------------------------------------------------------------
@dataclass
class LinearResponse:
    """A loop on the design's reduced model (the linear prediction), per period."""

    time_s: np.ndarray
    damper_torque_nm: np.ndarray
    engine_torque_nm: np.ndarray


def linear_tip_in(design: GearDesign, demand_before_nm: float, demand_after_nm: float, step_time_s: float,
                  duration_s: float, closed: bool = True, limit_nm: float = math.inf) -> LinearResponse:
    """The tip-in on the reduced model: the loop closed by the designed law (its observer fed the
    model's own measurements), or the demand passed straight (``closed=False``).  Starts at the
    modes' steady state under ``demand_before_nm``, rolling at the operating point's speed, with
    no extra road resistance (as on the road)."""
    from .controllers import DesignedLaw

    arrays = design.arrays()
    a, b, b_w, c_t = arrays["a"], arrays["b"], arrays["b_resistance"], arrays["c_torque"]
    law = DesignedLaw(design)
    dw = -design.resistance_nm
    before = design.feedforward_nm(demand_before_nm) if closed else demand_before_nm
    xi = arrays["steady_response"] * (before - design.engine_torque_nm) + arrays["steady_response_resistance"] * dw
    n = int(round(duration_s / design.period_s)) + 1
    t = np.arange(n) * design.period_s
    torque, engine = np.empty(n), np.empty(n)
    applied = before
    for k in range(n):
        torque[k] = (design.damper_torque_nm + c_t @ xi + design.d_torque * (applied - design.engine_torque_nm)
                     + design.d_torque_resistance * dw)
        demand = demand_after_nm if t[k] >= step_time_s - 1e-12 else demand_before_nm
        if closed:
            measured = (arrays["c_measured"] @ xi + arrays["measured_nm"] + arrays["d_measured_resistance"] * dw
                        + arrays["d_measured"] * (applied - design.engine_torque_nm))
            speeds = np.linalg.lstsq(law.rows, measured, rcond=None)[0]  # any speeds the rows read as these
            applied = max(-limit_nm, min(limit_nm, law.command(demand, speeds)))
            law.sent(applied)
        else:
            applied = demand
        engine[k] = applied
        xi = a @ xi + b * (applied - design.engine_torque_nm) + b_w * dw
    return LinearResponse(t, torque, engine)


MARGIN_UNSTABLE = 1.0 + 1e-6  # spectral radius of the loop beyond this: unstable (the car's own speed mode sits at 1)


def composite_loop(design: GearDesign, input_gain: float = 1.0, delay_periods: int = 0) -> np.ndarray:
    """The linear closed loop's state matrix: reduced model, observer and feedback (DesignedLaw at
    a fixed demand), the plant's input scaled by ``input_gain`` and delayed by ``delay_periods``
    (the observer predicts with the torque it sent).  States: xi, the prior (xi, w), the delay line."""
    arrays = design.arrays()
    law_a, law_b = observer_model(design)
    c_meas = arrays["c_measured"]
    c_aug = design.observer_output()  # the torque's feedthrough (1e-6 rad/s per N*m) is left out here
    gain = arrays["observer_gain"]
    g_w = design.torque_per_resistance / design.torque_per_nm
    k = arrays["feedback_gain"]
    f = np.append(k, g_w - k @ (arrays["steady_response_resistance"] - arrays["steady_response"] * g_w))  # u = -f x_hat
    n, m, d = len(arrays["b"]), law_a.shape[0], delay_periods
    du_dxi = -f @ gain @ c_meas
    du_dprior = -f @ (np.eye(m) - gain @ c_aug)
    out = np.zeros((n + m + d, n + m + d))
    plant_b = input_gain * arrays["b"]
    out[:n, :n] = arrays["a"]
    if d == 0:
        out[:n, :n] += np.outer(plant_b, du_dxi)
        out[:n, n:n + m] = np.outer(plant_b, du_dprior)
    else:
        out[:n, n + m + d - 1] = plant_b  # the plant gets the oldest command
        out[n + m, :n], out[n + m, n:n + m] = du_dxi, du_dprior  # the newest enters the line
        for i in range(1, d):
            out[n + m + i, n + m + i - 1] = 1.0
    x_hat_of_xi, x_hat_of_prior = gain @ c_meas, np.eye(m) - gain @ c_aug
    out[n:n + m, :n] = law_a @ x_hat_of_xi + np.outer(law_b, du_dxi)
    out[n:n + m, n:n + m] = law_a @ x_hat_of_prior + np.outer(law_b, du_dprior)
    return out


def _stable(matrix: np.ndarray) -> bool:
    return float(np.abs(np.linalg.eigvals(matrix)).max()) < MARGIN_UNSTABLE


def loop_margins(design: GearDesign, most_gain: float = 100.0, most_delay_periods: int = 100) -> dict[str, float]:
    """Margins of the designed loop at the plant's input (the engine torque), on its reduced model:
    the gain factors down to and up to which it stays stable (bisection of the loop's spectral
    radius; "inf" beyond ``most_gain``) and the delay, in periods, it takes unstable.  Computed
    from the loop's eigenvalues, not a Nyquist plot: the car's speed mode and the observer's
    resistance estimate put poles at z = 1 that a frequency response cannot cross cleanly."""
    if not _stable(composite_loop(design)):
        return {"stable": False, "gain_margin_up": 0.0, "gain_margin_down": 0.0, "delay_margin_periods": 0}

    def edge(inside: float, outside: float) -> float:
        for _ in range(40):
            mid = math.sqrt(inside * outside)
            if _stable(composite_loop(design, mid)):
                inside = mid
            else:
                outside = mid
        return inside

    up = math.inf if _stable(composite_loop(design, most_gain)) else edge(1.0, most_gain)
    down = 0.0 if _stable(composite_loop(design, 1.0 / most_gain)) else edge(1.0, 1.0 / most_gain)
    delay = next((d for d in range(1, most_delay_periods + 1) if not _stable(composite_loop(design, 1.0, d))), math.inf)
    return {"stable": True, "gain_margin_up": up, "gain_margin_down": down,
            "gain_margin_up_db": 20.0 * math.log10(up) if math.isfinite(up) else math.inf,
            "delay_margin_periods": delay, "delay_margin_s": delay * design.period_s}


def observer_model(design: GearDesign) -> tuple[np.ndarray, np.ndarray]:
    """`augmented_model` of a schedule's design (what its observer predicts with)."""
    arrays = design.arrays()
    return augmented_model(_AsReduced(arrays["a"], arrays["b"], arrays["b_resistance"]))


class _AsReduced:
    """What `augmented_model` reads of a reduced plant."""

    def __init__(self, a, b, b_resistance):
        self.a, self.b, self.b_resistance = a, b, b_resistance
