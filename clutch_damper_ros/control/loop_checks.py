"""The designed loop on its own reduced model (no ROS import): the linear tip-in it predicts, the
composite loop of model, observer and feedback, and that loop's gain and delay margins."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controllers import DesignedLaw
from .design import GearDesign
from .plant import observer_model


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
