"""The parameter set: loaded once from ROS parameter YAML, validated, then read-only.

Every key carries its SI unit in its name (``radius_m``, ``rate_n_per_m``). The file's form is
the one ``--ros-args --params-file`` reads::

    clutch_damper:
      ros__parameters:
        arc_spring:
          radius_m: 0.09

Keys are addressed by their dotted path (``arc_spring.radius_m``).  One file, checked once, at
load, holds four groups of keys, each its own schema (``GROUPS``):

* ``PLANT_SCHEMA``: the physical system, what a measured damper and vehicle would give (damper,
  arc springs, friction, inertias, shafts, tyres, vehicle, gears, road, engine harmonics);
* ``INTEGRATOR_SCHEMA``: how the model is solved (``integrator.*``), not what it is;
* ``SCENARIO_SCHEMA``: the built-in experiments' inputs (``paper_step.*``, ``tip_out.*``,
  ``bench.*``);
* ``NODE_SCHEMA``: the ROS node, the recorder and the Rerun view; they never reach the model.

``Parameters.plant`` and ``Parameters.group`` give one group's values; ``group_of`` names a
key's group (studies vary plant, integrator and scenario keys only; ``identify`` fits plant
keys only).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from .parameter_history import ADDED_KEYS, NODE_NAME, with_added_keys  # noqa: F401  (re-exported)
from .nested_springs import NestedSpring, NestedSpringError, build_nested, nested_keys
from .stages import KIND_KEYS, Driveline, StageError, build_driveline, stage_keys
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _default_config() -> Path:
    """config/default.yaml in the source tree, else where colcon / pip put data_files."""
    import sys

    candidates = [Path(__file__).resolve().parents[2] / "config" / "default.yaml"]
    candidates += [Path(prefix) / "share" / "clutch_damper_ros" / "config" / "default.yaml"
                   for prefix in (sys.prefix, *Path(__file__).resolve().parents[3:6])]
    return next((c for c in candidates if c.is_file()), candidates[0])


DEFAULT_CONFIG = _default_config()


class ParameterError(ValueError):
    """A parameter file or override that cannot be used; the message names key and file."""


def _positive(v: float) -> bool:
    return v > 0.0


def _non_negative(v: float) -> bool:
    return v >= 0.0


def _any(v: float) -> bool:
    return True


_BOUND = r"(-?\d+(?:\.\d+)?(?:e-?\d+)?|-?pi/2|2 pi|pi)"
_BOUND_VALUES = {"pi": math.pi, "2 pi": 2.0 * math.pi, "pi/2": 0.5 * math.pi, "-pi/2": -0.5 * math.pi}
_INTERVAL = re.compile(r"must be (?:a port )?in [\[(]" + _BOUND + ", " + _BOUND + r"[\])]")
_BELOW_LIMIT = re.compile(r"^(?:J )?must be >=? " + _BOUND + r"(?: \(|$)")
_ABOVE_LIMIT = re.compile(r"^must be <=? " + _BOUND + r"(?: \(|$)")


def _bound(text: str) -> float:
    return _BOUND_VALUES[text] if text in _BOUND_VALUES else float(text)


@dataclass(frozen=True)
class Spec:
    kind: str  # "float", "int", "bool", "str", "floats", "strs"
    check: Callable[[Any], bool] = _any
    requirement: str = ""
    choices: tuple[str, ...] = ()

    def bounds(self) -> tuple[float, float] | None:
        """The closed range around what ``requirement`` allows (an open end is its limit: the
        check refuses the limit itself), or None where it is not one interval."""
        if self.kind not in ("float", "int") or not self.requirement:
            return None
        interval = _INTERVAL.search(self.requirement)
        if interval:
            return _bound(interval.group(1)), _bound(interval.group(2))
        below = _BELOW_LIMIT.match(self.requirement)
        if below:
            return _bound(below.group(1)), math.inf
        above = _ABOVE_LIMIT.match(self.requirement)
        if above:
            return -math.inf, _bound(above.group(1))
        return None


_POS = ("float", _positive, "must be > 0")
_NONNEG = ("float", _non_negative, "must be >= 0")

PLANT_SCHEMA: dict[str, Spec] = {
    "damper.model": Spec("str", choices=("discrete", "conventional")),
    "arc_spring.count": Spec("int", lambda v: v >= 1, "must be >= 1"),
    "arc_spring.formulation": Spec("str", choices=("consistent", "paper")),
    "arc_spring.elements": Spec("int", lambda v: v >= 1, "J must be >= 1"),
    "arc_spring.radius_m": Spec(*_POS),
    "arc_spring.arc_angle_rad": Spec("float", lambda v: 0.0 < v < 2.0 * math.pi, "must be in (0, 2 pi)"),
    "arc_spring.mass_kg": Spec(*_POS),
    "arc_spring.rate_n_per_m": Spec(*_POS),
    "arc_spring.damping_ns_per_m": Spec(*_NONNEG),
    # model/nested_springs.py: the springs from the outside in, the first the outer one (arc_spring.*);
    # each later one nested in the one before it, its values under arc_spring.<name>.
    "arc_spring.springs": Spec("strs", lambda v: len(v) >= 1, "must be a list of spring names, the outer one first"),
    "friction.static_coefficient": Spec(*_NONNEG),
    "friction.kinetic_coefficient": Spec(*_NONNEG),
    "friction.stribeck_velocity_m_per_s": Spec(*_POS),
    "friction.stiffness_per_m": Spec(*_POS),
    "friction.damping_s_per_m": Spec(*_NONNEG),
    "conventional.stiffness_nm_per_rad": Spec(*_POS),
    "conventional.damping_nms_per_rad": Spec(*_NONNEG),
    "inner_damper.enabled": Spec("bool"),
    "inner_damper.engage_angle_rad": Spec(*_POS),
    "inner_damper.stiffness_nm_per_rad": Spec(*_NONNEG),
    "inner_damper.damping_nms_per_rad": Spec(*_NONNEG),
    "end_stop.enabled": Spec("bool"),
    "end_stop.angle_rad": Spec(*_POS),
    "end_stop.stiffness_nm_per_rad": Spec(*_NONNEG),
    "control_plate.enabled": Spec("bool"),
    "control_plate.friction_torque_nm": Spec(*_POS),
    "control_plate.clearance_rad": Spec(*_NONNEG),
    "control_plate.stiffness_nm_per_rad": Spec(*_POS),
    # model/stages.py: the stages in order; each one's kind and values under driveline.<name>.
    "driveline.stages": Spec("strs", lambda v: len(v) >= 1, "must be a list of stage names"),
    "vehicle.mass_kg": Spec(*_POS),
    "vehicle.tyre_radius_m": Spec(*_POS),
    "gears.ratios": Spec("floats", lambda v: len(v) >= 1 and all(r > 0 for r in v), "must be a non-empty list of ratios > 0"),
    "gears.reverse_ratio": Spec("float", lambda v: v <= 0.0, "must be < 0 (or 0: no reverse gear)"),
    "gears.final_drive_ratio": Spec(*_POS),
    "road.rolling_resistance_coefficient": Spec(*_NONNEG),
    "road.drag_area_m2": Spec(*_NONNEG),
    "road.air_density_kg_per_m3": Spec(*_NONNEG),
    "road.grade_rad": Spec("float", lambda v: abs(v) < math.pi / 2, "must be in (-pi/2, pi/2)"),
    "road.gravity_m_per_s2": Spec(*_NONNEG),
    "engine.pulsation": Spec("bool"),
    "engine.orders": Spec("floats", lambda v: 1 <= len(v) <= 4 and all(o > 0 for o in v),
                          "must be a list of 1 to 4 engine orders > 0"),
    "engine.amplitudes_nm": Spec("floats", lambda v: all(a >= 0 for a in v), "must be a list of amplitudes >= 0"),
    "engine.phases_rad": Spec("floats"),
    # model/engine.py: the engine's own torque, per tick (combustion), or the command as it is
    "engine.model": Spec("str", choices=("torque_source", "combustion")),
    "engine.drag_nm": Spec(*_NONNEG),
    "engine.drag_nms_per_rad": Spec(*_NONNEG),
    "engine.full_load_speed_rpm": Spec("floats", lambda v: len(v) >= 2 and all(b > a for a, b in zip(v, v[1:]))
                                       and v[0] >= 0.0, "must be a list of 2 or more rising speeds >= 0"),
    "engine.full_load_torque_nm": Spec("floats", lambda v: len(v) >= 2 and all(t > 0 for t in v),
                                       "must be a list of torques > 0, one per full-load speed"),
    "engine.idle_speed_rpm": Spec(*_POS),
    "engine.governor_kp_nms_per_rad": Spec(*_NONNEG),
    "engine.governor_ki_nm_per_rad": Spec(*_NONNEG),
    "engine.governor_max_torque_nm": Spec(*_POS),
    "engine.starter_torque_nm": Spec(*_POS),
    "engine.starter_free_speed_rpm": Spec(*_POS),
    "engine.firing_speed_rpm": Spec(*_POS),
    "engine.starter_cutout_rpm": Spec(*_POS),
    "engine.stall_speed_rpm": Spec(*_POS),
    # model/clutch.py: the friction clutch's characteristic (where it sits: its stage)
    "clutch.engagement": Spec("floats", lambda v: len(v) >= 2 and v[0] == 0.0 and v[-1] == 1.0
                              and all(b > a for a, b in zip(v, v[1:])), "must rise from 0 to 1"),
    "clutch.clamp_load_n": Spec("floats", lambda v: all(f >= 0 for f in v) and all(b >= a for a, b in zip(v, v[1:])),
                                "must be loads >= 0 that never fall"),
    "clutch.slip_speed_rad_per_s": Spec("floats", lambda v: len(v) >= 1 and v[0] == 0.0
                                        and all(b > a for a, b in zip(v, v[1:])), "must rise from 0"),
    "clutch.friction_coefficient": Spec("floats", lambda v: all(0.0 < m < 2.0 for m in v), "must be in (0, 2)"),
    "clutch.static_peak": Spec("float", lambda v: v >= 1.0, "must be >= 1"),
    "clutch.effective_radius_m": Spec(*_POS),
    "clutch.faces": Spec("int", lambda v: v >= 1, "must be >= 1"),
    "clutch.lock_tolerance_rad_per_s": Spec(*_POS),
}
INTEGRATOR_SCHEMA: dict[str, Spec] = {
    "integrator.time_step_s": Spec("float", lambda v: 0.0 < v <= 1e-2, "must be in (0, 0.01]"),
    "integrator.error_control": Spec("bool"),
    "integrator.error_estimate": Spec("str", choices=("divided_differences", "step_doubling")),
    "integrator.relative_tolerance": Spec("float", lambda v: 0.0 < v < 1.0, "must be in (0, 1)"),
    "integrator.absolute_tolerance_nm": Spec(*_POS),
    "integrator.relative_to": Spec("str", choices=("damper_or_engine_torque", "damper_torque")),
    "integrator.hold_at_zero_windup": Spec("str", choices=("grid_step", "substep")),
    "integrator.bristle_estimate": Spec("str", choices=("ramp", "second_difference")),
    "integrator.friction_passes": Spec("int", lambda v: v >= 1, "must be >= 1"),
    "integrator.friction_tolerance": Spec(*_POS),
    "integrator.friction_step": Spec("str", choices=("end", "midpoint")),
    "integrator.coarsening": Spec("str", choices=("margin", "by_order")),
}
SCENARIO_SCHEMA: dict[str, Spec] = {
    "paper_step.initial_vehicle_speed_m_per_s": Spec("float"),
    "paper_step.gear": Spec("int"),
    "paper_step.step_time_s": Spec(*_NONNEG),
    "paper_step.engine_torque_before_nm": Spec("float"),
    "paper_step.engine_torque_after_nm": Spec("float"),
    "paper_step.duration_s": Spec(*_POS),
    "tip_out.time_s": Spec(*_NONNEG),
    "tip_out.engine_torque_nm": Spec("float"),
    "tip_out.duration_s": Spec(*_POS),
    "engine_start.key_on_s": Spec(*_NONNEG),
    "engine_start.duration_s": Spec(*_POS),
    "idle.duration_s": Spec(*_POS),
    "launch.gear": Spec("int"),
    "launch.start_s": Spec(*_NONNEG),
    "launch.clutch_delay_s": Spec(*_NONNEG),
    "launch.clutch_time_s": Spec(*_POS),
    "launch.pedal": Spec("float", lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]"),
    "launch.pedal_time_s": Spec(*_POS),
    "launch.duration_s": Spec(*_POS),
    "stall.clutch_time_s": Spec(*_POS),
    "stall.duration_s": Spec(*_POS),
    "bench.engine_speed_rad_per_s": Spec(*_NONNEG),
    "bench.amplitude_rad": Spec(*_POS),
    "bench.mean_windup_rad": Spec("float"),
    "bench.frequency_hz": Spec(*_POS),
    "bench.cycles": Spec("int", lambda v: v >= 1, "must be >= 1"),
}
NODE_SCHEMA: dict[str, Spec] = {
    # the ROS node's own keys (clutch_damper_ros.ros), validated here with the rest
    "publish_rate_hz": Spec("float", lambda v: 0.0 < v <= 10000.0, "must be in (0, 10000]"),
    "tick_budget_fraction": Spec("float", lambda v: 0.0 < v <= 1.0, "must be in (0, 1]"),
    "real_time_factor": Spec("float", lambda v: 0.0 <= v <= 1000.0, "must be in [0, 1000] (0: as fast as possible)"),
    "command_timeout_s": Spec(*_POS),
    "stale_command_policy": Spec("str", choices=("zero", "hold")),
    "scenario": Spec("str", choices=("none", "paper_step", "tip_in_tip_out", "hysteresis", "profile", "engine_start",
                                     "idle", "idle_in_gear", "launch", "stall")),
    "profile.path": Spec("str"),
    "max_engine_torque_nm": Spec(*_POS),
    "max_resistance_torque_nm": Spec(*_NONNEG),
    "max_command_rate_hz": Spec(*_POS),
    "shift_time_s": Spec(*_POS),
    "realtime_priority": Spec("int", lambda v: 0 <= v <= 99, "must be in [0, 99] (0: normal scheduling)"),
    "lockstep": Spec("bool"),
    "lockstep_period_ticks": Spec("int", lambda v: v >= 1, "must be >= 1"),
    "lockstep_timeout_s": Spec(*_POS),
    "stop_after_s": Spec("float", _non_negative, "must be >= 0 (0: run until stopped)"),
    # the recorder (clutch_damper_ros.recording), node and `simulate --record` alike
    "record.enabled": Spec("bool"),
    "record.path": Spec("str", lambda v: bool(v.strip()), "must be a non-empty path"),
    "record.max_bag_size_bytes": Spec("int", lambda v: v == 0 or v >= 65536, "must be 0 (no rotation) or >= 65536"),
    "record.max_bag_duration_s": Spec(*_NONNEG),
    "record.flush_interval_s": Spec("float", lambda v: 0.0 < v <= 1.0, "must be in (0, 1]"),
    "record.chunk_size_bytes": Spec("int", lambda v: 4096 <= v <= 64 * 1024 * 1024, "must be in 4096 ... 67108864"),
    # the Rerun view (clutch_damper_ros.visual.rerun_view), node only; the CLI takes --rerun MODE
    "rerun": Spec("str", choices=("off", "spawn", "save", "serve", "save+spawn", "save+serve")),
    "rerun_grpc_port": Spec("int", lambda v: 1024 <= v <= 65535, "must be a port in [1024, 65535]"),
    "rerun_live_rate_hz": Spec("float", lambda v: v > 0.0, "must be > 0 (at most publish_rate_hz is used)"),
    "rerun_server_memory_limit": Spec("str", lambda v: re.fullmatch(r"\d+(\.\d+)?\s*(B|KB|MB|GB|KiB|MiB|GiB|%)", v.strip())
                                      is not None, "must be a size such as 64MiB, 1GB or 10%"),
}
GROUPS: dict[str, dict[str, Spec]] = {"plant": PLANT_SCHEMA, "integrator": INTEGRATOR_SCHEMA,
                                      "scenarios": SCENARIO_SCHEMA, "node": NODE_SCHEMA}
SCHEMA: dict[str, Spec] = {key: spec for group in GROUPS.values() for key, spec in group.items()}


_STAGE_SPECS = {"kind": Spec("str", choices=tuple(KIND_KEYS)), "pos": Spec(*_POS), "nonneg": Spec(*_NONNEG),
                "count": Spec("int", lambda v: v >= 1, "must be >= 1")}


def schema_for(flat: Mapping[str, Any]) -> dict[str, Spec]:
    """SCHEMA and the keys of the stages ``flat`` lists (model/stages.py): ``driveline.<name>.kind``
    and the values of its kind; and those of the nested springs it lists (model/nested_springs.py)."""
    return {**SCHEMA, **{key: _STAGE_SPECS[check] for key, check in {**stage_keys(flat), **nested_keys(flat)}.items()}}


def group_of(key: str) -> str:
    """The group (``GROUPS``) a key belongs to; KeyError for an unknown key."""
    if key.startswith("driveline.") or key.startswith("arc_spring."):
        return "plant"
    for name, group in GROUPS.items():
        if key in group:
            return name
    raise KeyError(key)


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, path + "."))
        else:
            flat[path] = value
    return flat


def _coerce(key: str, spec: Spec, value: Any, source: str) -> Any:
    where = f"{source}: '{key}'"
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise ParameterError(f"{where} must be true or false, got {value!r}")
        return value
    if spec.kind == "str":
        if value is False and "off" in spec.choices:
            value = "off"  # YAML 1.1 and ROS read a bare `off` as false
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            wanted = f"one of {', '.join(spec.choices)}" if spec.choices else "a string"
            raise ParameterError(f"{where} must be {wanted}, got {value!r}")
        if not spec.check(value):
            raise ParameterError(f"{where} {spec.requirement}, got {value!r}")
        return value
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{where} must be an integer, got {value!r}")
        out: Any = value
    elif spec.kind == "float":
        if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
            value = float(value)  # YAML 1.1 reads 1e-4 (no dot) as a string; ROS reads a number
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            unit = key.rsplit(".", 1)[-1]
            raise ParameterError(
                f"{where} must be a plain number in the unit its name gives ({unit}), got {value!r}"
            )
        out = float(value)
        if not math.isfinite(out):
            raise ParameterError(f"{where} must be finite, got {value!r}")
    elif spec.kind == "strs":
        if not isinstance(value, (list, tuple)) or any(not isinstance(v, str) or not v.strip() for v in value):
            raise ParameterError(f"{where} must be a list of names, got {value!r}")
        out = tuple(value)
    else:  # floats
        if not isinstance(value, (list, tuple)) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value
        ):
            raise ParameterError(f"{where} must be a list of numbers, got {value!r}")
        out = tuple(float(v) for v in value)
    if not spec.check(out):
        raise ParameterError(f"{where} {spec.requirement}, got {value!r}")
    return out


def _parse_override(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise ParameterError(f"--set {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ParameterError(f"--set {text!r}: value is not valid YAML: {exc}") from None
    return key.strip(), value


@dataclass(frozen=True)
class Parameters:
    """A validated parameter set. ``values`` maps dotted keys to SI values."""

    values: Mapping[str, Any]
    source: str = "<defaults>"

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def group(self, name: str) -> dict[str, Any]:
        """The values of one group of keys (``GROUPS``: plant, integrator, scenarios, node); the
        stages' keys are the plant's."""
        keys = [key for key in self.values if key.startswith("driveline.") or (key.startswith("arc_spring.") and key not in SCHEMA)] if name == "plant" else []
        return {key: self.values[key] for key in (*GROUPS[name], *keys)}

    @cached_property
    def driveline(self) -> Driveline:
        """The bodies and links of ``driveline.stages`` (model/stages.py), checked at load."""
        return build_driveline(self.values)

    @cached_property
    def nested_springs(self) -> tuple[NestedSpring, ...]:
        """The springs nested in the outer one, from the outside in (model/nested_springs.py)."""
        return build_nested(self.values)

    @property
    def state_elements(self) -> int:
        """The state's coil elements: the outer spring's J, then each nested spring's (layout.py)."""
        return self.elements + sum(spring.elements for spring in self.nested_springs)

    @property
    def plant(self) -> dict[str, Any]:
        """The physical system's values alone: what two runs must share to be of the same damper."""
        return self.group("plant")

    # --- derived quantities, with the paper's symbols -----------------------------------------
    @property
    def elements(self) -> int:
        """J, coil elements per spring (0 for the conventional model)."""
        return 0 if self.values["damper.model"] == "conventional" else int(self.values["arc_spring.elements"])

    @property
    def element_mass_kg(self) -> float:
        """m = m_spring / J (doc/model.md s1)."""
        return self.values["arc_spring.mass_kg"] / self.values["arc_spring.elements"]

    @property
    def segment_stiffness_n_per_m(self) -> float:
        """k = (J + 1) k_spring: J + 1 segments in series make the spring's rate (doc/model.md s1)."""
        return (self.values["arc_spring.elements"] + 1) * self.values["arc_spring.rate_n_per_m"]

    @property
    def segment_damping_ns_per_m(self) -> float:
        """c = (J + 1) c_spring: the coil's material damping, scaled like k (doc/model-implementation.md)."""
        return (self.values["arc_spring.elements"] + 1) * self.values["arc_spring.damping_ns_per_m"]

    @property
    def consistent(self) -> bool:
        """True for doc/model.md s6 (windows, unilateral ends, chord potential), False for the paper's s1."""
        return self.values["arc_spring.formulation"] == "consistent"

    @property
    def chord_stiffness_n_per_m(self) -> float:
        """k_c = k / cos^2(beta/2): a chord segment's rate such that the small-angle torsional rate
        stays k_td = n_s R^2 k_spring (doc/model.md s6.3: the chord is cos(beta/2) of the arc, and
        the flange takes the chord force's tangential part, cos(beta/2) again)."""
        return self.segment_stiffness_n_per_m / math.cos(0.5 * self.element_arc_angle_rad) ** 2

    @property
    def chord_damping_ns_per_m(self) -> float:
        """c_c = c / cos^2(beta/2), scaled like k_c so that the small-angle damping is the paper's."""
        return self.segment_damping_ns_per_m / math.cos(0.5 * self.element_arc_angle_rad) ** 2

    @property
    def element_arc_angle_rad(self) -> float:
        """beta = spring arc angle / J (doc/model.md s1)."""
        return self.values["arc_spring.arc_angle_rad"] / self.values["arc_spring.elements"]

    @property
    def torsional_rate_nm_per_rad(self) -> float:
        """k_td = n_s R^2 k_spring, the small-angle torsional rate without friction."""
        r = self.values["arc_spring.radius_m"]
        return self.values["arc_spring.count"] * r * r * self.values["arc_spring.rate_n_per_m"]

    @property
    def vehicle_inertia_kg_m2(self) -> float:
        """I_c = M r_tyre^2, vehicle mass as an inertia at the wheels (doc/model.md s4)."""
        return self.values["vehicle.mass_kg"] * self.values["vehicle.tyre_radius_m"] ** 2

    def overall_ratio(self, gear: int) -> float:
        """G of ``gear``: gearbox ratio times final drive; 0 for neutral. ValueError if unknown."""
        ratios = self.values["gears.ratios"]
        if gear == 0:
            return 0.0
        if gear == -1 and self.values["gears.reverse_ratio"] < 0.0:
            return self.values["gears.reverse_ratio"] * self.values["gears.final_drive_ratio"]
        if 1 <= gear <= len(ratios):
            return ratios[gear - 1] * self.values["gears.final_drive_ratio"]
        raise ValueError(
            f"unknown gear {gear}: the gear table has 0 (neutral), 1..{len(ratios)}"
            + (", -1 (reverse)" if self.values["gears.reverse_ratio"] < 0.0 else "")
        )

    # --- construction --------------------------------------------------------------------------
    def with_overrides(self, overrides: Mapping[str, Any] | list[str], origin: str | None = None) -> "Parameters":
        """A new set with ``key=value`` strings or a mapping applied, validated the same way."""
        if isinstance(overrides, Mapping):
            items = list(overrides.items())
            origin = origin or "override"
        else:
            items = [_parse_override(text) for text in overrides]
            origin = origin or "--set"
        merged = validate_overrides(self.values, items, schema_for, origin)
        _check_consistency(merged, origin)
        return Parameters(merged, self.source)

    def as_ros_yaml(self) -> str:
        """The set back in ROS parameter YAML form (for recording a run's parameters)."""
        tree: dict[str, Any] = {}
        for key, value in self.values.items():
            node = tree
            *parents, leaf = key.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = list(value) if isinstance(value, tuple) else value
        return yaml.safe_dump({NODE_NAME: {"ros__parameters": tree}}, sort_keys=False)


def _suggest(key: str, schema: Mapping[str, Any] | None = None) -> str:
    import difflib

    close = difflib.get_close_matches(key, (SCHEMA if schema is None else schema).keys(), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _check_consistency(values: Mapping[str, Any], source: str) -> None:
    if values["friction.kinetic_coefficient"] > values["friction.static_coefficient"]:
        raise ParameterError(
            f"{source}: 'friction.kinetic_coefficient' ({values['friction.kinetic_coefficient']}) "
            f"must not exceed 'friction.static_coefficient' ({values['friction.static_coefficient']})"
        )
    if not len(values["engine.orders"]) == len(values["engine.amplitudes_nm"]) == len(values["engine.phases_rad"]):
        raise ParameterError(f"{source}: 'engine.orders', 'engine.amplitudes_nm' and 'engine.phases_rad' must have "
                             f"the same length ({len(values['engine.orders'])}, {len(values['engine.amplitudes_nm'])}, "
                             f"{len(values['engine.phases_rad'])})")
    for a, b in (("clutch.engagement", "clutch.clamp_load_n"),
                 ("clutch.slip_speed_rad_per_s", "clutch.friction_coefficient")):
        if len(values[a]) != len(values[b]):
            raise ParameterError(f"{source}: '{a}' and '{b}' must have the same length ({len(values[a])}, "
                                 f"{len(values[b])})")
    try:
        build_driveline(values)
    except StageError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    try:
        build_nested(values)
    except NestedSpringError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    if len(values["engine.full_load_speed_rpm"]) != len(values["engine.full_load_torque_nm"]):
        raise ParameterError(f"{source}: 'engine.full_load_speed_rpm' and 'engine.full_load_torque_nm' must have the "
                             f"same length ({len(values['engine.full_load_speed_rpm'])}, "
                             f"{len(values['engine.full_load_torque_nm'])})")
    if not (values["engine.stall_speed_rpm"] < values["engine.idle_speed_rpm"]
            and values["engine.firing_speed_rpm"] < values["engine.starter_free_speed_rpm"]):
        raise ParameterError(f"{source}: 'engine.stall_speed_rpm' must be below 'engine.idle_speed_rpm', and "
                             f"'engine.firing_speed_rpm' below 'engine.starter_free_speed_rpm' (the starter must reach it)")
    if values["control_plate.enabled"] and values["end_stop.enabled"]:
        travel = 2.0 * values["end_stop.angle_rad"]  # from one stop to the other
        if values["control_plate.clearance_rad"] >= travel:
            raise ParameterError(f"{source}: 'control_plate.clearance_rad' ({values['control_plate.clearance_rad']:g} rad) "
                                 f"must be less than the travel between the end stops, 2 x 'end_stop.angle_rad' = "
                                 f"{travel:g} rad: the plate would never be reached")
    if values["end_stop.enabled"] and values["inner_damper.enabled"]:
        if values["end_stop.angle_rad"] <= values["inner_damper.engage_angle_rad"]:
            raise ParameterError(f"{source}: 'end_stop.angle_rad' must exceed 'inner_damper.engage_angle_rad'")
    _check_node(values, source)


def _check_node(values: Mapping[str, Any], source: str) -> None:
    if values["scenario"] == "profile" and not values["profile.path"].strip():
        raise ParameterError(f"{source}: 'scenario: profile' needs 'profile.path' (a profile file, or the name of one "
                             f"in config/profiles: paper_tip_in, tip_in_tip_out, launch_1_2_3)")
    if values["lockstep"] and values["scenario"] != "none":
        raise ParameterError(f"{source}: 'lockstep' needs 'scenario: none' (a built-in scenario drives the inputs "
                             f"itself; in lockstep the commands do), got scenario {values['scenario']!r}")


def validate_section(document: Any, source: str,
                     schema: Mapping[str, "Spec"] | Callable[[Mapping[str, Any]], Mapping[str, "Spec"]],
                     node_name: str) -> dict[str, Any]:
    """The ``<node_name>: ros__parameters:`` section of a parsed YAML document, every key of
    ``schema`` present and checked; ParameterError naming the key and ``source`` otherwise."""
    if not isinstance(document, Mapping):
        raise ParameterError(f"{source}: expected a mapping '{node_name}: ros__parameters: ...'")
    node_section = document.get(node_name, document.get("/" + node_name))
    if node_section is None and len(document) == 1:
        node_section = next(iter(document.values()))  # a namespaced or renamed node
    if not isinstance(node_section, Mapping) or not isinstance(node_section.get("ros__parameters"), Mapping):
        raise ParameterError(f"{source}: expected '{node_name}: ros__parameters:' at the top")
    flat = _flatten(node_section["ros__parameters"])
    if callable(schema):
        schema = schema(flat)
    values: dict[str, Any] = {}
    for key, value in flat.items():
        if key not in schema:
            raise ParameterError(f"{source}: unknown key '{key}'{_suggest(key, schema)}")
        values[key] = _coerce(key, schema[key], value, source)
    missing = [key for key in schema if key not in values]
    if missing:
        raise ParameterError(f"{source}: missing key '{missing[0]}'" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    return values


def validate_overrides(values: Mapping[str, Any], overrides: Mapping[str, Any] | list[tuple[str, Any]],
                       schema: Mapping[str, "Spec"] | Callable[[Mapping[str, Any]], Mapping[str, "Spec"]],
                       origin: str) -> dict[str, Any]:
    """``values`` with ``overrides`` (a mapping or (key, value) pairs, the last of a key winning)
    applied, each checked against ``schema`` (or the schema a function makes of the values with
    the overrides laid over them: ``schema_for``, where a new stage list asks for new keys; the
    keys of stages no longer listed are dropped, and a key the new list asks for must be given)."""
    pairs = list(overrides.items() if isinstance(overrides, Mapping) else overrides)
    made = callable(schema)
    if made:
        schema = schema({**values, **dict(pairs)})
        values = {key: value for key, value in values.items() if key in schema}
    merged = dict(values)
    for key, value in pairs:
        if key not in schema:
            raise ParameterError(f"{origin}: unknown key '{key}'{_suggest(key, schema)}")
        merged[key] = _coerce(key, schema[key], value, origin)
    missing = [key for key in schema if key not in merged] if made else []
    if missing:
        raise ParameterError(f"{origin}: missing key '{missing[0]}' (the stage list asks for it)")
    return merged


def parse_parameters(document: Any, source: str) -> Parameters:
    """Validate a parsed YAML document; raise ParameterError naming the key and ``source``."""
    values = validate_section(document, source, schema_for, NODE_NAME)
    _check_consistency(values, source)
    return Parameters(values, source)


def read_yaml(path: Path, what: str, error: type[Exception] = ParameterError) -> Any:
    """The parsed document at ``path``; ``error`` naming the file if it cannot be read or parsed."""
    try:
        return yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {exc}") from None


def apply_overlay(params: Parameters, path: str | Path) -> Parameters:
    """``params`` with a partial parameter file laid over it (the same ``clutch_damper:
    ros__parameters:`` form, any subset of keys, each validated), as a second ``--params-file``
    is for the node.  What `clutch-damper identify` writes is such a file."""
    path = Path(path)
    document = read_yaml(path, "the overlay")
    if not isinstance(document, Mapping) or not isinstance(document.get(NODE_NAME), Mapping) or \
            not isinstance(document[NODE_NAME].get("ros__parameters"), Mapping):
        raise ParameterError(f"{path}: expected '{NODE_NAME}: ros__parameters:' at the top")
    flat = _flatten(document[NODE_NAME]["ros__parameters"])
    values = validate_overrides(params.values, flat, schema_for, str(path))
    _check_consistency(values, str(path))
    return Parameters(values, f"{params.source} + {path}")


def load_parameters(path: str | Path | None = None, overrides: list[str] | None = None) -> Parameters:
    """Load and validate a parameter file (default: the package's ``config/default.yaml``)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    document = read_yaml(path, "parameter file")
    params = parse_parameters(document, str(path))
    return params.with_overrides(overrides) if overrides else params


_KEY_LINE = re.compile(r"^(\s*)([A-Za-z0-9_]+):(.*)$")


def parameter_comments(path: str | Path | None = None) -> dict[str, str]:
    """What a parameter file says of each key: the comment after its value and the comment
    lines under it (``config/default.yaml`` gives each value's unit and source), by dotted key.
    Sections' own comments are left out."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    comments: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    last: tuple[str, int] | None = None  # the key a comment-only line continues, and its indent
    for line in path.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        indent = len(line) - len(line.lstrip())
        if stripped.startswith("#"):
            if last is not None and indent > last[1]:
                comments[last[0]] = (comments[last[0]] + " " + stripped.lstrip("#").strip()).strip()
            continue
        match = _KEY_LINE.match(line)
        if not match:
            last = None
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        value, _, comment = match.group(3).partition(" #")
        if not value.strip():  # a section
            stack.append((indent, match.group(2)))
            last = None
            continue
        names = [name for _, name in stack if name not in ("ros__parameters",)][1:] + [match.group(2)]
        key = ".".join(names)
        comments[key] = comment.strip()
        last = (key, indent)
    return comments
