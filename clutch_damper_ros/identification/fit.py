"""Fitting the damper to measured loops, with confidence intervals that say what the data cannot.

Each measured loop is re-run on the model's test bench (doc/model.md s5, experiment 2) at its held
speed, driven by its own measured wind-up (loops.py).  The residual is the model's pump-side
damper torque minus the measured one over every cycle after the first (the first carries the
start from rest): averaged in ``PHASE_BINS`` bins of the cycle (``binned``, the cycle-averaged
loop) or sample by sample (``samples``).  With a flat Stribeck curve both end at the noise
(doc/identification.md); with mu_k < mu_s neither does: the model's response to its input is
itself erratic there (Radau at two tolerances differs by newtons sample by sample).

``scipy.optimize.least_squares`` (trust region, bounds) moves the logarithms of the chosen
parameters relative to their start values (positive by construction, well scaled); the model
runs for every residual evaluation.  At the optimum, with J the Jacobian in those
coordinates, s^2 = RSS / (m - p) and C = s^2 (J^T J)^-1: 95 % intervals value * exp(+-1.96
sqrt(C_ii)) and the correlation matrix.  A direction the data do not fix (a singular value
of J below 1e-6 of the largest, or |correlation| > 0.99) is named, and its parameters get no
interval.  No ROS import.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.parameters import SCHEMA, ParameterError, Parameters, group_of, load_parameters, schema_for
from ..runs.runner import run_scenario
from .loops import MeasuredLoop, loop_scenario

# mu_k is not fitted apart by default: with mu_k < mu_s the bench torque is so sensitive to its
# input (stick-slip) that 1e-9 rad of stroke moves it by 1-2 N*m, as a tenfold change of Radau's
# tolerance does (the model's own sensitivity); a flat Stribeck curve (the default,
# mu_k = mu_s) stays flat: mu_k follows mu_s
DEFAULT_FIT = ("friction.static_coefficient", "arc_spring.rate_n_per_m", "arc_spring.mass_kg",
               "friction.stiffness_per_m", "arc_spring.damping_ns_per_m")
CONVENTIONAL_FIT = ("conventional.stiffness_nm_per_rad", "conventional.damping_nms_per_rad")
MIN_FRICTION_PASSES = 4  # fewer leave the passes' tolerance decisions as noise in the residual
UPPER = {"friction.static_coefficient": 1.0, "friction.kinetic_coefficient": 1.0}
SINGULAR_RATIO = 1e-6
# the Jacobian's forward-difference step in the log coordinates (1 % of each parameter): wide
# enough to step over the response's small discontinuities (stick/slip).  Absolute, not scipy's
# diff_step: that one is relative to the coordinate, which is 0 at the start, where scipy falls
# back to 1.5e-8
DIFF_STEP = 1e-2
CORRELATION_LIMIT = 0.99
Z_95 = 1.96  # the standard normal quantile at 0.975, to the digits the intervals were published with
PHASE_BINS = 100


class FitError(ValueError):
    """A fit that cannot be set up (an unknown or non-numeric key, too few samples)."""


FIT_STEP_S = 2.5e-4  # the fit's runs: fixed steps of this
FIT_FRICTION_TOLERANCE = 1e-6  # and a friction pass wherever the line misses by this x mu_s |N|


def fit_parameters(params: Parameters) -> Parameters:
    """``params`` stepped as the fit runs them: fixed steps of FIT_STEP_S.  Least squares needs
    a residual smooth in the parameters; the error control's choice of substeps is not (at
    1e-4 relative tolerance the fit missed K_s by 2 of its intervals).  With the fit's 4
    friction passes this step keeps the 6000 rpm loop within 0.2 % (doc/integrator.md).  The
    passes are decided at 1e-6 (the default's 1e-3 would put steps of 1e-3 mu_s |N| into the
    residual where a pass starts or stops)."""
    return params.with_overrides({"integrator.error_control": False, "integrator.time_step_s": FIT_STEP_S,
                                  "integrator.friction_tolerance": FIT_FRICTION_TOLERANCE}, origin="fit")


def bounds_for(key: str) -> tuple[float, float]:
    """From the schema's requirement: > 0 or >= 0 keys are bounded below by 0; friction
    coefficients above by 1; the rest unbounded."""
    spec = SCHEMA.get(key) or schema_for(load_parameters().values).get(key)  # a default stage's key too
    if spec is None:
        raise FitError(f"--fit {key}: unknown parameter")
    if group_of(key) != "plant":
        raise FitError(f"--fit {key}: a key of the {group_of(key)} group, not a property of the damper; "
                       f"fit plant keys")
    if spec.kind != "float":
        raise FitError(f"--fit {key}: not a real-valued parameter ({spec.kind})")
    low = 0.0 if spec.requirement in ("must be > 0", "must be >= 0") else -math.inf
    return low, UPPER.get(key, math.inf)


def _after_first_cycle(loop: MeasuredLoop) -> np.ndarray:
    """The samples after the first cycle (all, if there is one only): the first carries the
    start from rest."""
    return loop.time_s >= (1.0 / loop.frequency_hz if loop.cycles >= 2.0 else 0.0) - 1e-12


def _binned(loop: MeasuredLoop, difference: np.ndarray) -> np.ndarray:
    """``difference`` averaged per phase bin over the cycles after the first (all, if one)."""
    keep = _after_first_cycle(loop)
    phase = np.minimum((((loop.time_s[keep] * loop.frequency_hz) % 1.0) * PHASE_BINS).astype(int), PHASE_BINS - 1)
    counts = np.bincount(phase, minlength=PHASE_BINS)
    return np.bincount(phase, weights=difference[keep], minlength=PHASE_BINS) / np.maximum(counts, 1)


def model_torque(params: Parameters, loop: MeasuredLoop) -> np.ndarray:
    """The model's pump-side damper torque at the loop's measured instants."""
    run = run_scenario(params, loop_scenario(loop))
    return np.interp(loop.time_s, run.time_s, run.damper_torque_pump_side_nm)


@dataclass
class FitResult:
    keys: list[str]
    start: dict[str, float]
    values: dict[str, float]
    interval_95: dict[str, float | None]  # half-width; None where the data cannot fix it
    range_95: dict[str, tuple[float, float] | None]  # (low, high)
    correlation: np.ndarray
    unidentifiable: list[list[str]]  # groups of parameters the data cannot separate
    rms_per_loop_nm: list[float]
    loops: list[str]
    evaluations: int
    wall_time_s: float
    cost_nm2: float
    singular_values: list[float] = field(default_factory=list)
    message: str = ""
    tied: dict[str, float] = field(default_factory=dict)  # moved with a fitted one (mu_k with mu_s)

    def as_dict(self) -> dict:
        return {"keys": self.keys, "start": self.start, "values": self.values, "interval_95": self.interval_95,
                "range_95": self.range_95,
                "correlation": [[float(x) for x in row] for row in self.correlation],
                "unidentifiable": self.unidentifiable, "rms_per_loop_nm": self.rms_per_loop_nm,
                "loops": self.loops, "evaluations": self.evaluations, "wall_time_s": self.wall_time_s,
                "singular_values": self.singular_values, "message": self.message, "tied": self.tied}


def _with(params: Parameters, keys: list[str], values: np.ndarray) -> Parameters:
    changes = {k: float(v) for k, v in zip(keys, values)}
    flat = params["friction.kinetic_coefficient"] == params["friction.static_coefficient"]
    if "friction.static_coefficient" in changes and "friction.kinetic_coefficient" not in changes and flat:
        changes["friction.kinetic_coefficient"] = changes["friction.static_coefficient"]  # a flat curve stays flat
    if "friction.kinetic_coefficient" in changes:  # mu_k <= mu_s, which the schema demands
        if "friction.static_coefficient" in changes:
            changes["friction.kinetic_coefficient"] = min(changes["friction.kinetic_coefficient"],
                                                          changes["friction.static_coefficient"])
        else:  # mu_s not fitted: it keeps at least mu_k (a flat Stribeck curve stays flat)
            changes["friction.static_coefficient"] = max(params["friction.static_coefficient"],
                                                         changes["friction.kinetic_coefficient"])
    return params.with_overrides(changes, origin="fit")


RESIDUALS = ("binned", "samples")


def _samples(loop: MeasuredLoop, difference: np.ndarray) -> np.ndarray:
    """``difference`` at every sample after the first cycle (all, if one), scaled so that its
    sum of squares is the binned one's for the same mismatch (the intervals keep their meaning
    per loop whatever the sample count)."""
    keep = _after_first_cycle(loop)
    return difference[keep] * math.sqrt(PHASE_BINS / max(int(keep.sum()), 1))


def residuals(params: Parameters, loops: list[MeasuredLoop], kind: str = "binned") -> np.ndarray:
    """The torque residual per loop (module docstring): cycle-averaged in PHASE_BINS bins
    (``binned``) or sample by sample (``samples``)."""
    pick = _binned if kind == "binned" else _samples
    return np.concatenate([pick(loop, model_torque(params, loop) - loop.torque_nm) for loop in loops])


def covariance(jac: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """C = s^2 (J^T J)^-1 with s^2 = RSS / (m - p), in the fit's coordinates, from the directions
    J determines only (a singular value below ``SINGULAR_RATIO`` of the largest adds nothing):
    C, J's singular values, its right singular vectors (rows) and which of them are weak."""
    m, p = jac.shape
    s2 = float(np.sum(residual ** 2)) / max(m - p, 1)
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    weak = sv < SINGULAR_RATIO * sv[0]
    inv = np.zeros_like(sv)
    inv[~weak] = 1.0 / sv[~weak] ** 2
    return s2 * (vt.T * inv) @ vt, sv, vt, weak


def range_95(value: float, sd_log: float) -> tuple[float, float]:
    """The 95 % interval of a parameter fitted as the logarithm of its value, with that
    logarithm's standard error: value * exp(-+Z_95 sd) (the normal quantile: m - p is in the
    hundreds for measured loops, where Student's t differs by under 1 %)."""
    return value * math.exp(-Z_95 * sd_log), value * math.exp(Z_95 * sd_log)


def fit(params: Parameters, loops: list[MeasuredLoop], keys: list[str] | tuple[str, ...] = DEFAULT_FIT,
        max_evaluations: int = 400, residual: str = "binned") -> FitResult:
    """Least squares from ``params``'s values as the start (module docstring); ``residual``:
    binned (the default) or samples.  With a flat curve (mu_k following mu_s) and more keys
    than mu_s, mu_s is fitted alone first and the whole fit starts from there: the DMF's fit
    from config/dmf.yaml otherwise ends in a local minimum at 2-4 times the noise with the
    midpoint friction step (doc/dmf.md, Identification)."""
    if residual not in RESIDUALS:
        raise FitError(f"--residual {residual}: one of {', '.join(RESIDUALS)}")
    keys = list(keys)
    lead = "friction.static_coefficient"
    if lead in keys and len(keys) > 1 and "friction.kinetic_coefficient" not in keys:
        first = _fit(params, loops, [lead], max_evaluations, residual)
        whole = _fit(_with(params, [lead], np.array([first.values[lead]])), loops, keys, max_evaluations, residual)
        whole.start = {k: float(params[k]) for k in keys}
        ended = _with(params, keys, np.array([whole.values[k] for k in keys]))
        whole.tied = {k: float(ended[k]) for k in ("friction.kinetic_coefficient",) if ended[k] != params[k]}
        whole.evaluations += first.evaluations
        whole.wall_time_s += first.wall_time_s
        return whole
    return _fit(params, loops, keys, max_evaluations, residual)


def _fit(params: Parameters, loops: list[MeasuredLoop], keys: list[str], max_evaluations: int,
         residual: str) -> FitResult:
    from scipy.optimize import least_squares

    if params["integrator.friction_passes"] < MIN_FRICTION_PASSES:
        params = params.with_overrides({"integrator.friction_passes": MIN_FRICTION_PASSES}, origin="fit")
    params = fit_parameters(params)
    for key in keys:
        bounds_for(key)
    start = np.array([float(params[k]) for k in keys])
    for key, value in zip(keys, start):
        if not value > 0.0:
            raise FitError(f"--fit {key}: its start value {value:g} is not > 0; the fit moves its logarithm "
                           f"(--set a positive start)")
    upper = np.array([math.log(bounds_for(k)[1] / v) if math.isfinite(bounds_for(k)[1]) else math.inf
                      for k, v in zip(keys, start)])
    m = sum(PHASE_BINS if residual == "binned" else int(_after_first_cycle(l).sum()) for l in loops)
    if m <= len(keys):
        raise FitError(f"{m} residuals for {len(keys)} parameters")
    count = {"n": 0}

    def f(y: np.ndarray) -> np.ndarray:
        count["n"] += 1
        try:
            return residuals(_with(params, keys, start * np.exp(y)), loops, residual)
        except ParameterError:
            return np.full(m, 1e6)

    last: dict = {}

    def f_kept(y: np.ndarray) -> np.ndarray:  # the solver asks for the Jacobian where it has just evaluated
        key = y.tobytes()
        if last.get("y") != key:
            last["y"], last["r"] = key, f(y)
        return last["r"]

    def jacobian(y: np.ndarray) -> np.ndarray:
        r0 = f_kept(y)
        jac = np.empty((r0.size, y.size))
        for j in range(y.size):
            step = DIFF_STEP if y[j] + DIFF_STEP <= upper[j] else -DIFF_STEP  # backwards at the bound
            moved = y.copy()
            moved[j] += step
            jac[:, j] = (f(moved) - r0) / step
        return jac

    started = time.perf_counter()
    solution = least_squares(f_kept, np.zeros(len(keys)), jac=jacobian,
                             bounds=(np.full(len(keys), -math.inf), upper), xtol=1e-10, ftol=1e-12,
                             max_nfev=max_evaluations)
    wall = time.perf_counter() - started
    rss = float(np.sum(solution.fun ** 2))
    cov, sv, vt, weak = covariance(solution.jac, solution.fun)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    groups: list[list[str]] = []
    for direction in vt[weak]:
        members = [keys[i] for i in np.flatnonzero(np.abs(direction) > 0.1)]
        if members and members not in groups:
            groups.append(members)
    for i in range(len(keys)):
        for j in range(i + 1, len(keys)):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATION_LIMIT:
                pair = [keys[i], keys[j]]
                if not any(set(pair) <= set(g) for g in groups):
                    groups.append(pair)
    vague = {k for g in groups for k in g}
    x = start * np.exp(solution.x)
    values = _with(params, keys, x)
    final = {k: float(values[k]) for k in keys}
    tied = {k: float(values[k]) for k in ("friction.kinetic_coefficient",) if k not in keys and values[k] != params[k]}
    ranges = {k: (None if k in vague else range_95(float(x[i]), float(sd[i]))) for i, k in enumerate(keys)}
    interval = {k: (None if r is None else 0.5 * (r[1] - r[0])) for k, r in ranges.items()}
    rms = [float(np.sqrt(np.mean((model_torque(values, loop) - loop.torque_nm) ** 2))) for loop in loops]
    return FitResult(keys=keys, start={k: float(params[k]) for k in keys}, values=final, interval_95=interval,
                     range_95=ranges, correlation=np.nan_to_num(corr, nan=0.0), unidentifiable=groups,
                     rms_per_loop_nm=rms, loops=[l.path for l in loops], evaluations=count["n"], wall_time_s=wall,
                     cost_nm2=rss, singular_values=[float(v) for v in sv], message=str(solution.message), tied=tied)


def overlay_yaml(result: FitResult) -> str:
    """A partial parameter file with the fitted values (ROS parameter YAML; --overlay, or a
    second --params-file for the node)."""
    import yaml

    from ..model.parameters import NODE_NAME

    tree: dict = {}
    for key, value in {**result.values, **result.tied}.items():
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = float(f"{value:.6g}")
    header = "# fitted by clutch-damper identify: " + ", ".join(
        f"{k} = {v:.6g}" + (f" +- {result.interval_95[k]:.2g}" if result.interval_95[k] is not None else " (not fixed by the data)")
        for k, v in result.values.items()) + "\n"
    return header + yaml.safe_dump({NODE_NAME: {"ros__parameters": tree}}, sort_keys=False)
