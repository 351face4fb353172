"""Controllers designed from the plant itself (no ROS import): the kernel's own step, linearised
at each gear's operating point, reduced to the driveline's slow modes, with an LQR state
feedback on them and a Kalman observer on the speeds an ECU measures, at the controller's period.
Steps 1-3 are `control.plant`; the designed loop's own checks (its linear tip-in, its margins)
are `control.loop_checks`.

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
from .plant import (DEFAULT_CUTOFF_HZ, DEFAULT_MEASUREMENTS, DesignError, ReducedPlant, continuous_rates, augmented_model,
                    gear_ratio, linear_plant, measurement_rows, reduce_plant)

DEFAULT_ENGINE_TORQUE_WEIGHT = 0.02  # r: 1 N*m of damper-torque error is worth 7 N*m of engine torque (sqrt r = 0.14)
DEFAULT_REFERENCE_TIME_CONSTANT_S = 0.02  # the demand reaches the loop through a first-order filter of this
PROCESS_NOISE_NM = 5.0  # observer: torque disturbance, N*m (1 sigma per period) ...
RESISTANCE_NOISE_NM = 2.0  # ... the road resistance's random walk, N*m at the wheels per period ...
SPEED_NOISE_RAD_PER_S = 0.05  # ... and speed-sensor noise, rad/s (1 sigma)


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
    s = continuous_rates(np.linalg.eigvals(a), period_s)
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
