"""A study file: which scenario, which parameters vary and how, and what to compute per case.

::

    study:
      name: paper_design
      description: the paper's design question
      scenario: paper_step            # paper_step | tip_in_tip_out | bench_hysteresis | engine_start | idle |
                                      # idle_in_gear | launch | stall | a profile file
      duration_s: 0.4                 # optional: the scenario's own otherwise
      set:                            # fixed overrides of the parameter set, for every case
        arc_spring.elements: 10
      tie:                            # a parameter that takes a varied one's value in every case
        friction.kinetic_coefficient: friction.static_coefficient
      axes:                           # a grid: every combination (or zip: true, side by side)
        arc_spring.rate_n_per_m: {start: 20000, stop: 36000, num: 5}
        friction.static_coefficient: [0.03, 0.07, 0.11]
      samples:                        # and/or random points, at every grid point
        method: sobol                 # sobol | latin_hypercube (uniform in bounds) | monte_carlo
        count: 64
        seed: 1
        parameters:
          arc_spring.rate_n_per_m: {low: 20000, high: 36000}          # sobol / latin_hypercube
          friction.static_coefficient: {normal: {mean: 0.07, std: 0.005}}  # monte_carlo: normal | uniform
      metrics: [peak_damper_torque_nm, max_windup_rad, ...]            # default: all
      also:                           # optional: more runs of every case, their metrics named <run>.<metric>
        launch:                       # a run's name
          scenario: launch            # another scenario, with its own duration_s and set: (over the case's)
          set: {launch.pedal: 1.0}
          metrics: [peak_damper_torque_nm, end_stop_margin_rad]
        idle:
          isolation: {gear: 3, engine_speed_rpm: 800, mean_torque_nm: 50}  # a steady response (analyses/isolation.py)
          metrics: [gearbox_speed_amplitude_rpm, gearbox_to_engine_speed_ratio]
      design:                         # optional: feasible set and Pareto front
        minimise: [arc_spring.rate_n_per_m, peak_damper_torque_nm]
        constraints: {peak_damper_torque_nm: {max: 160.0}, end_stop_margin_rad: {min: 0.0}}
        group_by: paper_step.engine_torque_after_nm   # optional: the lowest feasible per value of an axis

Parameter keys are the parameter file's dotted keys, every value validated per case as a
parameter file's is: a case the validation refuses is recorded as failed, with the reason.
No ROS import, no Dask import: this is only the study's description and its case list.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..model.nested_springs import NESTED_KEYS, is_nested_key
from ..model.parameters import SCHEMA, group_of, load_parameters, read_yaml, schema_for
from .metrics import METRICS

SCENARIOS = ("paper_step", "tip_in_tip_out", "bench_hysteresis", "engine_start", "idle", "idle_in_gear", "launch",
             "stall")
SAMPLING = ("sobol", "latin_hypercube", "monte_carlo")
_TOP = ("name", "description", "scenario", "duration_s", "config", "set", "tie", "axes", "zip", "samples", "metrics",
        "design", "closed_loop", "also")
# a steady response's metrics (``also: <run>: isolation:``), of the engine's first order in engine.orders
ISOLATION_METRICS = ("gearbox_speed_amplitude_rpm", "gearbox_to_engine_speed_ratio", "engine_speed_amplitude_rpm")
_ISOLATION_KEYS = ("gear", "engine_speed_rpm", "mean_torque_nm")


class StudyError(ValueError):
    """A study file that cannot be run; the message names the file and the key."""


@dataclass(frozen=True)
class Study:
    name: str
    source: str
    scenario: str  # a built-in name, or a profile's path
    duration_s: float | None
    config: str | None
    fixed: dict[str, Any]
    tied: dict[str, str]
    axes: dict[str, list]
    zipped: bool
    sampling: dict[str, Any] | None
    metrics: tuple[str, ...]
    design: dict[str, Any] | None
    description: str = ""
    cases: list[dict[str, Any]] = field(default_factory=list)
    closed_loop: dict[str, Any] | None = None  # studies/loops.py: controllers, profiles, period_ticks
    also: dict[str, dict[str, Any]] = field(default_factory=dict)  # more runs per case (_also), by name

    @property
    def varied(self) -> list[str]:
        """The parameter keys that change from case to case, in the file's order."""
        keys = list(self.axes)
        if self.sampling:
            keys += [k for k in self.sampling["parameters"] if k not in keys]
        return keys

    def spec(self) -> dict[str, Any]:
        """What a worker needs to run a case (plain data, pickled to the workers)."""
        return {"scenario": self.scenario, "duration_s": self.duration_s, "config": self.config,
                "fixed": self.fixed, "metrics": list(self.metrics),  # tied values are in each case's values
                "closed_loop": dict(self.closed_loop) if self.closed_loop else None, "also": dict(self.also)}


def case_id(scenario: str, duration_s: float | None, fixed: dict, values: dict) -> str:
    """A stable name of a case: the same scenario and values give the same id in every run, so
    that a rerun knows which cases are done."""
    text = json.dumps({"scenario": scenario, "duration_s": duration_s, "fixed": fixed, "values": values},
                      sort_keys=True, default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _kind(key: str) -> str:
    """A key's type (a stage's from the default stages, a nested spring's from its name; the
    case's own parameters check it)."""
    if is_nested_key(key):
        return "int" if NESTED_KEYS[key.rsplit(".", 1)[1]] == "count" else "float"
    spec = SCHEMA.get(key) or schema_for(load_parameters().values).get(key)
    return spec.kind if spec is not None else "float"


def _key(key: str, where: str) -> str:
    # a stage's or a nested spring's key: checked with the case's stages and springs
    if key not in SCHEMA and not key.startswith("driveline.") and not is_nested_key(key):
        close = difflib.get_close_matches(key, SCHEMA.keys(), n=1)
        raise StudyError(f"{where}: unknown parameter '{key}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
    if group_of(key) == "node":  # a case is an offline run: the node's, recorder's and viewer's keys never reach it
        raise StudyError(f"{where}: '{key}' is a setting of the ROS node, not of the model; a study varies "
                         f"plant, integrator and scenario keys")
    return key


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise StudyError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _axis(key: str, spec: Any, where: str) -> list:
    if isinstance(spec, list):
        if not spec:
            raise StudyError(f"{where}: an empty list of values")
        return spec
    if isinstance(spec, dict) and set(spec) == {"start", "stop", "num"}:
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise StudyError(f"{where}: 'num' must be a whole number >= 1, got {num!r}")
        values = np.linspace(_number(spec["start"], where), _number(spec["stop"], where), num)
    elif isinstance(spec, dict) and set(spec) == {"start", "stop", "step"}:
        start, stop, step = (_number(spec[k], where) for k in ("start", "stop", "step"))
        if step <= 0 or stop < start:
            raise StudyError(f"{where}: needs start <= stop and step > 0")
        values = np.arange(start, stop + 0.5 * step, step)
    else:
        raise StudyError(f"{where}: expected a list of values, {{start, stop, num}} or {{start, stop, step}}")
    kind = _kind(key)
    return [int(round(v)) for v in values] if kind == "int" else [float(v) for v in values]


def _samples(spec: Any, where: str) -> dict[str, Any]:
    if not isinstance(spec, dict):
        raise StudyError(f"{where}: expected a mapping with method, count, seed, parameters")
    unknown = set(spec) - {"method", "count", "seed", "parameters"}
    if unknown:
        raise StudyError(f"{where}: unknown key '{sorted(unknown)[0]}' (known: method, count, seed, parameters)")
    method = spec.get("method")
    if method not in SAMPLING:
        raise StudyError(f"{where}.method: {method!r} is not one of {' | '.join(SAMPLING)}")
    count, seed = spec.get("count"), spec.get("seed", 0)
    if not isinstance(count, int) or count < 1:
        raise StudyError(f"{where}.count: must be a whole number >= 1, got {count!r}")
    if not isinstance(seed, int):
        raise StudyError(f"{where}.seed: must be a whole number, got {seed!r}")
    parameters = spec.get("parameters")
    if not isinstance(parameters, dict) or not parameters:
        raise StudyError(f"{where}.parameters: a mapping of parameter -> bounds or distribution")
    checked = {}
    for key, dist in parameters.items():
        w = f"{where}.parameters.{key}"
        _key(key, w)
        if method in ("sobol", "latin_hypercube"):
            if not isinstance(dist, dict) or set(dist) != {"low", "high"}:
                raise StudyError(f"{w}: {method} needs {{low, high}}")
            low, high = _number(dist["low"], w), _number(dist["high"], w)
            if not low < high:
                raise StudyError(f"{w}: needs low < high, got {low:g} and {high:g}")
            checked[key] = {"low": low, "high": high}
        else:
            if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in ("normal", "uniform"):
                raise StudyError(f"{w}: monte_carlo needs {{normal: {{mean, std}}}} or {{uniform: {{low, high}}}}")
            kind, args = next(iter(dist.items()))
            need = {"mean", "std"} if kind == "normal" else {"low", "high"}
            if not isinstance(args, dict) or set(args) != need:
                raise StudyError(f"{w}.{kind}: needs {', '.join(sorted(need))}")
            args = {k: _number(v, f"{w}.{kind}.{k}") for k, v in args.items()}
            if kind == "normal" and args["std"] < 0:
                raise StudyError(f"{w}.normal.std: must be >= 0")
            if kind == "uniform" and not args["low"] < args["high"]:
                raise StudyError(f"{w}.uniform: needs low < high")
            checked[key] = {kind: args}
    return {"method": method, "count": count, "seed": seed, "parameters": checked}


def draw_samples(sampling: dict[str, Any]) -> list[dict[str, float]]:
    """The random points: scipy.stats.qmc for sobol / latin_hypercube, numpy for monte_carlo."""
    from scipy.stats import qmc

    keys = list(sampling["parameters"])
    n, seed = sampling["count"], sampling["seed"]
    if sampling["method"] in ("sobol", "latin_hypercube"):
        engine = (qmc.Sobol(len(keys), scramble=True, seed=seed) if sampling["method"] == "sobol"
                  else qmc.LatinHypercube(len(keys), seed=seed))
        unit = engine.random(n)
        low = np.array([sampling["parameters"][k]["low"] for k in keys])
        high = np.array([sampling["parameters"][k]["high"] for k in keys])
        points = qmc.scale(unit, low, high)
    else:
        rng = np.random.default_rng(seed)
        columns = []
        for k in keys:
            kind, args = next(iter(sampling["parameters"][k].items()))
            columns.append(rng.normal(args["mean"], args["std"], n) if kind == "normal"
                           else rng.uniform(args["low"], args["high"], n))
        points = np.column_stack(columns)
    return [{k: (int(round(v)) if _kind(k) == "int" else float(v)) for k, v in zip(keys, row)} for row in points]


def _cases(scenario: str, duration: float | None, fixed: dict, tied: dict, axes: dict, zipped: bool,
           sampling) -> list[dict]:
    keys = list(axes)
    if not keys:
        grid = [{}]
    elif zipped:
        grid = [dict(zip(keys, values)) for values in zip(*axes.values())]
    else:
        grid = [dict(zip(keys, values)) for values in itertools.product(*axes.values())]
    points = draw_samples(sampling) if sampling else [{}]
    cases = []
    for g in grid:
        for sample_index, s in enumerate(points):
            values = {**g, **s}
            values.update({key: values[source] for key, source in tied.items()})
            cases.append({"case_id": case_id(scenario, duration, fixed, values), "values": values,
                          "sample": sample_index if sampling else -1})
    return cases


def load_study(path: str | Path) -> Study:
    """Read and check a study file; StudyError naming the file and the key otherwise."""
    path = Path(path)
    source = str(path)
    document = read_yaml(path, "the study file", StudyError)
    if not isinstance(document, dict) or not isinstance(document.get("study"), dict):
        raise StudyError(f"{source}: expected a mapping 'study:' at the top")
    body = document["study"]
    for key in body:
        if key not in _TOP:
            close = difflib.get_close_matches(str(key), _TOP, n=1)
            raise StudyError(f"{source}: unknown key 'study.{key}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
    scenario = body.get("scenario", "paper_step")
    if not isinstance(scenario, str):
        raise StudyError(f"{source}: 'study.scenario' must be a name or a profile path")
    if scenario not in SCENARIOS:
        from ..inputs.profiles import ProfileError, resolve_profile_path

        candidate = Path(scenario) if Path(scenario).is_absolute() else path.parent / scenario
        try:
            scenario = str(resolve_profile_path(candidate if candidate.is_file() else scenario).resolve())
        except ProfileError:
            raise StudyError(f"{source}: 'study.scenario': {scenario!r} is neither a built-in scenario "
                             f"({', '.join(SCENARIOS)}) nor a profile file") from None
    duration = body.get("duration_s")
    if duration is not None and (_number(duration, f"{source}: 'study.duration_s'") <= 0):
        raise StudyError(f"{source}: 'study.duration_s' must be > 0")
    config = body.get("config")
    if config is not None:
        config = str((path.parent / config).resolve()) if not Path(config).is_absolute() else str(config)
    fixed = body.get("set") or {}
    if not isinstance(fixed, dict):
        raise StudyError(f"{source}: 'study.set' must be a mapping of parameter -> value")
    for key in fixed:
        _key(key, f"{source}: 'study.set'")
    tied = body.get("tie") or {}
    if not isinstance(tied, dict):
        raise StudyError(f"{source}: 'study.tie' must be a mapping of parameter -> varied parameter")
    for key in tied:
        _key(key, f"{source}: 'study.tie'")
    axes_spec = body.get("axes") or {}
    if not isinstance(axes_spec, dict):
        raise StudyError(f"{source}: 'study.axes' must be a mapping of parameter -> values")
    axes = {_key(k, f"{source}: 'study.axes'"): _axis(k, v, f"{source}: 'study.axes.{k}'") for k, v in axes_spec.items()}
    zipped = bool(body.get("zip", False))
    if zipped and len({len(v) for v in axes.values()}) > 1:
        raise StudyError(f"{source}: 'study.zip: true' needs axes of equal length")
    sampling = _samples(body["samples"], f"{source}: 'study.samples'") if body.get("samples") is not None else None
    if sampling:
        both = set(sampling["parameters"]) & set(axes)
        if both:
            raise StudyError(f"{source}: '{sorted(both)[0]}' is both an axis and a sampled parameter")
    varied = [*axes, *(sampling["parameters"] if sampling else [])]
    for key, source_key in tied.items():
        if source_key not in varied or key in varied or key in fixed:
            raise StudyError(f"{source}: 'study.tie.{key}': {source_key!r} must be a varied parameter, and "
                             f"'{key}' neither varied nor set")
    if not axes and not sampling:
        raise StudyError(f"{source}: nothing varies: give 'study.axes' and/or 'study.samples'")
    closed_loop = _closed_loop(body["closed_loop"], source) if body.get("closed_loop") is not None else None
    if closed_loop is not None:
        from .loops import LOOP_METRICS, columns

        known = sorted({m for p in closed_loop["profiles"] for m in LOOP_METRICS[p]})
        for m in body.get("metrics") or []:
            if m not in known:
                raise StudyError(f"{source}: 'study.metrics': {m!r} is no closed-loop metric; known: {', '.join(known)}")
        metrics = columns(closed_loop["controllers"], closed_loop["profiles"], body.get("metrics") or None)
        scenario = "closed_loop " + json.dumps(closed_loop, sort_keys=True)  # in the case ids
    else:
        metrics = body.get("metrics") or list(METRICS)
    for m in metrics if closed_loop is None else ():
        if m not in METRICS:
            close = difflib.get_close_matches(str(m), METRICS, n=1)
            raise StudyError(f"{source}: 'study.metrics': unknown metric '{m}'"
                             + (f" (did you mean '{close[0]}'?)" if close else f"; known: {', '.join(METRICS)}"))
    also = _also(body["also"], source, closed_loop is not None) if body.get("also") is not None else {}
    metrics = [*metrics, *(f"{run}.{m}" for run, spec in also.items() for m in spec["metrics"])]
    design = body.get("design")
    if design is not None:
        design = _design(design, f"{source}: 'study.design'", varied, metrics, axes)
    name = str(body.get("name") or path.stem)
    # the extra runs are part of what a case is: another also gives other ids
    cases = _cases(scenario + (" also " + json.dumps(also, sort_keys=True) if also else ""), duration, fixed, tied,
                   axes, zipped, sampling)
    if len({c["case_id"] for c in cases}) != len(cases):
        raise StudyError(f"{source}: two cases have the same values (a repeated axis value?)")
    return Study(name=name, source=source, scenario=scenario, duration_s=duration, config=config, fixed=dict(fixed),
                 tied=dict(tied), axes=axes, zipped=zipped, sampling=sampling, metrics=tuple(metrics), design=design,
                 description=str(body.get("description", "")), cases=cases, closed_loop=closed_loop, also=also)


def _also(spec: Any, source: str, closed_loop: bool) -> dict[str, dict[str, Any]]:
    """The ``also`` section: per run name, a scenario (with its duration_s and set) or a steady
    response (``isolation``), and its metrics; checked."""
    where = f"{source}: 'study.also'"
    if closed_loop:
        raise StudyError(f"{where}: a closed-loop study runs its profiles, not more runs")
    if not isinstance(spec, dict) or not spec:
        raise StudyError(f"{where} must be a mapping of run name -> {{scenario: ..., metrics: [...]}}")
    out: dict[str, dict[str, Any]] = {}
    for run, body in spec.items():
        at = f"{source}: 'study.also.{run}"  # closed by each message's key
        if not isinstance(run, str) or not run.isidentifier():
            raise StudyError(f"{at}': a run's name must be a plain word (its metrics are named <run>.<metric>)")
        if not isinstance(body, dict):
            raise StudyError(f"{at}' must be a mapping")
        unknown = set(body) - {"scenario", "duration_s", "set", "isolation", "metrics"}
        if unknown:
            raise StudyError(f"{at}': unknown key '{sorted(unknown)[0]}' (scenario, duration_s, set, isolation, metrics)")
        if ("scenario" in body) == ("isolation" in body):
            raise StudyError(f"{at}': give either 'scenario' (a built-in one) or 'isolation' (a steady response)")
        fixed = body.get("set") or {}
        if not isinstance(fixed, dict):
            raise StudyError(f"{at}.set' must be a mapping of parameter -> value")
        for key in fixed:
            _key(key, f"{at}.set'")
        metrics = body.get("metrics")
        if "isolation" in body:
            steady = body["isolation"]
            if not isinstance(steady, dict) or set(steady) != set(_ISOLATION_KEYS):
                raise StudyError(f"{at}.isolation' must give {', '.join(_ISOLATION_KEYS)}")
            steady = {k: _number(steady[k], f"{at}.isolation.{k}'") for k in _ISOLATION_KEYS}
            known, entry = ISOLATION_METRICS, {"isolation": steady}
        else:
            if body["scenario"] not in SCENARIOS:
                raise StudyError(f"{at}.scenario': {body['scenario']!r} is no built-in scenario ({', '.join(SCENARIOS)})")
            duration = body.get("duration_s")
            if duration is not None and _number(duration, f"{at}.duration_s'") <= 0:
                raise StudyError(f"{at}.duration_s' must be > 0")
            known, entry = METRICS, {"scenario": body["scenario"], "duration_s": duration}
        if not isinstance(metrics, list) or not metrics:
            raise StudyError(f"{at}.metrics' must be a list of metrics ({', '.join(known)})")
        for m in metrics:
            if m not in known:
                raise StudyError(f"{at}.metrics': unknown metric '{m}'; known: {', '.join(known)}")
        out[run] = {**entry, "set": dict(fixed), "metrics": list(metrics)}
    return out


def _closed_loop(spec: Any, source: str) -> dict[str, Any]:
    """The ``closed_loop`` section (studies/loops.py), checked."""
    from ..control.controllers import LAWS, PROFILES

    where = f"{source}: 'study.closed_loop'"
    if not isinstance(spec, dict):
        raise StudyError(f"{where} must be a mapping: controllers, profiles, period_ticks")
    unknown = set(spec) - {"controllers", "profiles", "period_ticks"}
    if unknown:
        raise StudyError(f"{where}: unknown key {sorted(unknown)[0]!r} (controllers, profiles, period_ticks)")
    controllers = spec.get("controllers") or ["anti_jerk", "designed"]
    profiles = spec.get("profiles") or ["tip_in"]
    for name, given, known in (("controllers", controllers, LAWS), ("profiles", profiles, PROFILES)):
        if not isinstance(given, list) or any(g not in known for g in given):
            raise StudyError(f"{where}.{name}: each one of {', '.join(known)}, got {given!r}")
    period = spec.get("period_ticks", 1)
    if not isinstance(period, int) or period < 1:
        raise StudyError(f"{where}.period_ticks must be an integer >= 1, got {period!r}")
    return {"controllers": list(controllers), "profiles": list(profiles), "period_ticks": period}


def _design(spec: Any, where: str, varied: list[str], metrics: list[str], axes: dict) -> dict[str, Any]:
    if not isinstance(spec, dict) or set(spec) - {"minimise", "constraints", "group_by"}:
        raise StudyError(f"{where}: expected 'minimise: [a, b]' and 'constraints: {{metric: {{max|min: value}}}}'")
    columns = set(varied) | set(metrics)
    minimise = spec.get("minimise") or []
    if not isinstance(minimise, list) or len(minimise) != 2 or any(m not in columns for m in minimise):
        raise StudyError(f"{where}.minimise: two of the varied parameters and metrics ({', '.join(sorted(columns))})")
    constraints = spec.get("constraints") or {}
    checked = {}
    for name, bound in constraints.items():
        if name not in columns:
            raise StudyError(f"{where}.constraints: '{name}' is neither a varied parameter nor a computed metric")
        if not isinstance(bound, dict) or not bound or set(bound) - {"max", "min"}:
            raise StudyError(f"{where}.constraints.{name}: expected {{max: value}} and/or {{min: value}}")
        checked[name] = {k: _number(v, f"{where}.constraints.{name}.{k}") for k, v in bound.items()}
    group = spec.get("group_by")
    if group is not None and group not in axes:
        raise StudyError(f"{where}.group_by: {group!r} is not one of the axes ({', '.join(axes)})")
    return {"minimise": list(minimise), "constraints": checked, "group_by": group}


def packaged_studies_dir() -> Path:
    from ..model.parameters import DEFAULT_CONFIG

    return DEFAULT_CONFIG.parent / "studies"


def resolve_study_path(text: str | Path) -> Path:
    path = Path(text)
    if path.is_file():
        return path
    for candidate in (packaged_studies_dir() / path.name, packaged_studies_dir() / f"{path.name}.yaml"):
        if candidate.is_file() and path.parent == Path("."):
            return candidate
    known = sorted(p.stem for p in packaged_studies_dir().glob("*.yaml"))
    raise StudyError(f"{text}: no such study file (shipped studies: {', '.join(known) or 'none'})")
