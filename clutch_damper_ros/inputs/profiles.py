"""Input profiles: a scenario from a file (engine torque, gear and extra resistance over time).

A profile is a CSV file, or a YAML file with the same content::

    # a title or any free text (a comment line that is not ``# key: value``)
    # initial_vehicle_speed_m_per_s: 11.1111111
    # initial_gear: 3
    # duration_s: 0.6
    # interpolation.engine_torque_nm: held
    time_s,engine_torque_nm,gear,extra_resistance_nm
    0.0,0.0,3,0.0
    0.05,100.0,3,0.0

    profile:                      # the YAML form
      initial_vehicle_speed_m_per_s: 11.1111111
      initial_gear: 3
      interpolation: {engine_torque_nm: held}
      columns: [time_s, engine_torque_nm, gear]
      rows:
        - [0.0, 0.0, 3]
        - [0.05, 100.0, 3]

Columns: ``time_s`` and ``engine_torque_nm`` (T_e, doc/model.md s5) or ``pedal`` are required;
``gear`` (held), ``extra_resistance_nm`` (a torque against the vehicle, at the wheels, like the
node's resistance command), ``clutch`` (the engagement, 0 open ... 1 closed, doc/model.md s8)
and ``pedal`` (0 ... 1 of the engine's full load at its speed: the engine gives its own torque,
s7) are optional; ``clutch`` and ``pedal`` are linear between rows and go with no ``repeat``.
``initial_engine_speed_rpm`` sets the engine's speed at the start when it differs from what
the vehicle speed and gear make it (a launch: the engine idling, the car at rest, the clutch
open).  Interpolation: ``linear`` (between rows; the kernel gets the
value at each step's midpoint, exact for the step's mean) or ``held`` (a row's value from its
time on, changes at the nearest integrator step).  Defaults: torque linear, resistance held,
gear held (the only choice).  Before the first row the first row's values hold, after the last
the last row's.  ``initial_vehicle_speed_m_per_s`` is required, ``initial_gear`` defaults to the
first row's gear, ``duration_s`` to the last row's time.  ``repeat: true`` makes the profile a
cycle of period ``duration_s`` that a longer run (``--duration``) goes through again and again.

Every refusal names the file, the line and the column.  No ROS import.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..model.parameters import Parameters

COLUMNS = ("time_s", "engine_torque_nm", "gear", "extra_resistance_nm", "clutch", "pedal")
REQUIRED_COLUMNS = ("time_s",)
FRACTION_COLUMNS = ("clutch", "pedal")  # in [0, 1]
INTERPOLATIONS = {"engine_torque_nm": ("linear", "held"), "extra_resistance_nm": ("linear", "held"), "gear": ("held",)}
DEFAULT_INTERPOLATION = {"engine_torque_nm": "linear", "extra_resistance_nm": "held", "gear": "held"}
METADATA = ("initial_vehicle_speed_m_per_s", "initial_gear", "initial_engine_speed_rpm", "duration_s", "repeat",
            "description",
            *(f"interpolation.{c}" for c in INTERPOLATIONS))
_META_LINE = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_.]*)\s*:\s*(.*?)\s*$")


def packaged_profiles_dir() -> Path:
    """config/profiles beside the default parameter file (source tree or installed share/)."""
    from ..model.parameters import DEFAULT_CONFIG

    return DEFAULT_CONFIG.parent / "profiles"


class ProfileError(ValueError):
    """A profile that cannot be used; the message names the file, the line and the column."""


@dataclass(frozen=True)
class Profile:
    """A validated profile; arrays are the rows in file order (times strictly increasing)."""

    path: str
    time_s: np.ndarray
    engine_torque_nm: np.ndarray
    gear: np.ndarray  # int
    extra_resistance_nm: np.ndarray
    torque_interpolation: str
    resistance_interpolation: str
    initial_vehicle_speed_m_per_s: float
    initial_gear: int
    duration_s: float
    description: str = ""
    repeat: bool = False  # a cycle: after duration_s it starts again from its first row
    clutch: np.ndarray | None = None  # engagement per row (None: no column)
    pedal: np.ndarray | None = None
    initial_engine_speed_rpm: float | None = None

    def _local(self, time_s: np.ndarray) -> np.ndarray:
        return np.mod(time_s, self.duration_s) if self.repeat else time_s

    @property
    def name(self) -> str:
        return Path(self.path).stem

    # --- evaluation ----------------------------------------------------------------------------
    def _column(self, values: np.ndarray, how: str, start_s: np.ndarray, width_s: float) -> np.ndarray:
        """The column's value over [start, start + width]: its mean when linear (= the midpoint
        value inside a segment), the value in force at the start when held."""
        if how == "linear":
            return np.interp(self._local(start_s + 0.5 * width_s), self.time_s, values)
        rows = np.searchsorted(self.time_s, self._local(start_s + 1e-9), side="right") - 1
        return values[np.clip(rows, 0, values.size - 1)]

    def per_step(self, first_step: int, n_steps: int, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Engine torque and extra resistance for steps first_step .. first_step + n_steps (the
        last entry, past the end, only labels the end row)."""
        starts = (first_step + np.arange(n_steps + 1)) * h
        return (self._column(self.engine_torque_nm, self.torque_interpolation, starts, h),
                self._column(self.extra_resistance_nm, self.resistance_interpolation, starts, h))

    def over(self, start_s: float, width_s: float) -> tuple[float, float]:
        """Engine torque and extra resistance held over [start, start + width] (a node's tick)."""
        start = np.array([start_s])
        return (float(self._column(self.engine_torque_nm, self.torque_interpolation, start, width_s)[0]),
                float(self._column(self.extra_resistance_nm, self.resistance_interpolation, start, width_s)[0]))

    def gear_at(self, time_s: float) -> int:
        row = int(np.searchsorted(self.time_s, float(self._local(np.array(time_s + 1e-9))), side="right")) - 1
        return int(self.gear[max(row, 0)])

    def gear_changes(self, until_s: float | None = None) -> list[tuple[float, int]]:
        """(time, gear) where the gear differs from the one before (the initial gear first), up
        to ``until_s`` (default duration_s; a repeated profile's changes in every period)."""
        until = self.duration_s if until_s is None else until_s
        changes, current, offset = [], self.initial_gear, 0.0
        while offset < until:
            for t, g in zip(self.time_s, self.gear):
                if offset + t < until and int(g) != current:
                    changes.append((offset + float(t), int(g)))
                    current = int(g)
            if not self.repeat:
                break
            offset += self.duration_s
        return changes


# --- reading -------------------------------------------------------------------------------------
def resolve_profile_path(text: str | Path) -> Path:
    """A path as given, else a profile shipped in config/profiles (by name, with or without .csv)."""
    path = Path(text)
    if path.is_file():
        return path
    shipped = packaged_profiles_dir()
    for candidate in (shipped / path.name, shipped / f"{path.name}.csv", shipped / f"{path.name}.yaml"):
        if candidate.is_file() and path.parent == Path("."):
            return candidate
    raise ProfileError(f"{text}: no such profile file (shipped profiles: {', '.join(shipped_profile_names()) or 'none'})")


def shipped_profile_names() -> list[str]:
    """The profiles in config/profiles, by the names ``--profile`` takes."""
    shipped = packaged_profiles_dir()
    return sorted(p.stem for p in shipped.glob("*.csv")) + sorted(p.stem for p in shipped.glob("*.yaml"))


def load_profile(path: str | Path, params: Parameters) -> Profile:
    """Read and validate a profile (CSV, or YAML by its .yaml/.yml suffix) against ``params``'s gears."""
    path = resolve_profile_path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{path}: cannot read the profile: {exc}") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        meta, header_line, columns, rows = _read_yaml(text, str(path))
    else:
        meta, header_line, columns, rows = _read_csv(text, str(path))
    return _validate(str(path), meta, header_line, columns, rows, params)


def _read_csv(text: str, source: str):
    meta: dict[str, tuple[int, str]] = {}
    lines = text.splitlines()
    header_line = 0
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            match = _META_LINE.match(stripped)
            if match:
                meta[match.group(1)] = (number, match.group(2))
            continue
        header_line = number
        break
    if header_line == 0:
        raise ProfileError(f"{source}: no header line (expected columns {', '.join(COLUMNS)})")
    columns = [c.strip() for c in next(csv.reader([lines[header_line - 1]]))]
    rows = []
    for number in range(header_line + 1, len(lines) + 1):
        line = lines[number - 1].strip()
        if line.startswith("#") and _META_LINE.match(line):  # a setting below the header counts too
            match = _META_LINE.match(line)
            meta[match.group(1)] = (number, match.group(2))
        if not line or line.startswith("#"):
            continue
        rows.append((number, [c.strip() for c in next(csv.reader(io.StringIO(line)))]))
    return meta, header_line, columns, rows


def _read_yaml(text: str, source: str):
    try:
        root = yaml.compose(text)
    except yaml.YAMLError as exc:
        raise ProfileError(f"{source}: not valid YAML: {exc}") from None
    if not isinstance(root, yaml.MappingNode) or len(root.value) != 1 or root.value[0][0].value != "profile":
        raise ProfileError(f"{source}, line 1: expected one mapping 'profile:' at the top")
    body = root.value[0][1]
    if not isinstance(body, yaml.MappingNode):
        raise ProfileError(f"{source}, line {body.start_mark.line + 1}: 'profile:' must be a mapping")
    meta: dict[str, tuple[int, str]] = {}
    columns, rows, header_line = None, None, body.start_mark.line + 1
    for key_node, value_node in body.value:
        key, line = key_node.value, key_node.start_mark.line + 1
        if key == "columns":
            if not isinstance(value_node, yaml.SequenceNode):
                raise ProfileError(f"{source}, line {line}: 'columns' must be a list of column names")
            columns, header_line = [str(v.value) for v in value_node.value], line
        elif key == "rows":
            if not isinstance(value_node, yaml.SequenceNode):
                raise ProfileError(f"{source}, line {line}: 'rows' must be a list of rows")
            rows = []
            for row in value_node.value:
                if not isinstance(row, yaml.SequenceNode):
                    raise ProfileError(f"{source}, line {row.start_mark.line + 1}: a row must be a list [time_s, ...]")
                rows.append((row.start_mark.line + 1, [str(cell.value) for cell in row.value]))
        elif key == "interpolation" and isinstance(value_node, yaml.MappingNode):
            for k, v in value_node.value:
                meta[f"interpolation.{k.value}"] = (k.start_mark.line + 1, str(v.value))
        elif isinstance(value_node, yaml.ScalarNode):
            meta[key] = (line, str(value_node.value))
        else:
            raise ProfileError(f"{source}, line {line}: '{key}' must be a single value")
    if columns is None or rows is None:
        raise ProfileError(f"{source}: 'profile:' needs 'columns:' and 'rows:'")
    return meta, header_line, columns, rows


def _number(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ProfileError(f"{where}, column '{column}': {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ProfileError(f"{where}, column '{column}': {text!r} is not a finite number")
    return value


def _integer(text: str, where: str, column: str) -> int:
    value = _number(text, where, column)
    if value != int(value):
        raise ProfileError(f"{where}, column '{column}': {text!r} is not a whole number")
    return int(value)


def _boolean(text: str, where: str, column: str) -> bool:
    if text.strip().lower() in ("true", "yes", "1"):
        return True
    if text.strip().lower() in ("false", "no", "0"):
        return False
    raise ProfileError(f"{where}, column '{column}': {text!r} is not true or false")


def _check_gear(gear: int, where: str, column: str, params: Parameters) -> None:
    try:
        params.overall_ratio(gear)
    except ValueError as exc:
        raise ProfileError(f"{where}, column '{column}': {exc}") from None


def _validate(source: str, meta: dict, header_line: int, columns: list[str], rows: list, params: Parameters) -> Profile:
    for key, (line, _) in meta.items():
        if key not in METADATA:
            close = difflib.get_close_matches(key, METADATA, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ProfileError(f"{source}, line {line}: unknown setting '{key}'{hint}; known: {', '.join(METADATA)}")
    header = f"{source}, line {header_line} (header)"
    for name in columns:
        if name not in COLUMNS:
            close = difflib.get_close_matches(name, COLUMNS, n=1)
            raise ProfileError(f"{header}: unknown column '{name}'" + (f" (did you mean '{close[0]}'?)" if close else "")
                               + f"; known: {', '.join(COLUMNS)}")
    repeated = [c for c in set(columns) if columns.count(c) > 1]
    if repeated:
        raise ProfileError(f"{header}: column '{repeated[0]}' appears twice")
    for name in REQUIRED_COLUMNS:
        if name not in columns:
            raise ProfileError(f"{header}: missing column '{name}'")
    if "engine_torque_nm" not in columns and "pedal" not in columns:
        raise ProfileError(f"{header}: missing column 'engine_torque_nm' (or 'pedal')")
    if not rows:
        raise ProfileError(f"{source}: no data rows after the header (line {header_line})")
    interpolation = dict(DEFAULT_INTERPOLATION)
    for column, choices in INTERPOLATIONS.items():
        if f"interpolation.{column}" in meta:
            line, value = meta[f"interpolation.{column}"]
            if value not in choices:
                raise ProfileError(f"{source}, line {line}, column '{column}': interpolation {value!r} is not one of "
                                   f"{' | '.join(choices)}")
            interpolation[column] = value

    values: dict[str, list] = {c: [] for c in COLUMNS}
    previous: tuple[int, float] | None = None
    for line, cells in rows:
        where = f"{source}, line {line}"
        if len(cells) != len(columns):
            raise ProfileError(f"{where}: {len(cells)} values for {len(columns)} columns ({', '.join(columns)})")
        for name, text in zip(columns, cells):
            if name == "gear":
                gear = _integer(text, where, name)
                _check_gear(gear, where, name, params)
                values[name].append(gear)
            else:
                values[name].append(_number(text, where, name))
                if name in FRACTION_COLUMNS and not 0.0 <= values[name][-1] <= 1.0:
                    raise ProfileError(f"{where}, column '{name}': {values[name][-1]:g} is not in [0, 1]")
        t = values["time_s"][-1]
        if t < 0.0:
            raise ProfileError(f"{where}, column 'time_s': {t:g} is before 0")
        if previous is not None and t <= previous[1]:
            what = "repeats" if t == previous[1] else "is before"
            raise ProfileError(f"{where}, column 'time_s': {t:g} {what} the time {previous[1]:g} of line {previous[0]}; "
                               f"times must increase")
        previous = (line, t)

    def meta_value(key: str, convert, default):
        if key not in meta:
            return default
        line, text = meta[key]
        return convert(text, f"{source}, line {line}", key)

    n = len(rows)
    if "initial_vehicle_speed_m_per_s" not in meta:
        raise ProfileError(f"{source}: missing setting 'initial_vehicle_speed_m_per_s' "
                           f"(a line '# initial_vehicle_speed_m_per_s: 11.11' before the header)")
    speed = meta_value("initial_vehicle_speed_m_per_s", _number, 0.0)
    gears = values["gear"]
    initial_gear = meta_value("initial_gear", _integer, gears[0] if gears else None)
    if initial_gear is None:
        raise ProfileError(f"{source}: no gear: give a 'gear' column or the setting 'initial_gear'")
    _check_gear(initial_gear, f"{source}, line {meta['initial_gear'][0]}" if "initial_gear" in meta else source,
                "initial_gear", params)
    time_s = np.array(values["time_s"])
    duration = meta_value("duration_s", _number, float(time_s[-1]))
    repeat = meta_value("repeat", _boolean, False)
    if repeat and duration < time_s[-1]:
        line = meta["duration_s"][0] if "duration_s" in meta else meta["repeat"][0]
        raise ProfileError(f"{source}, line {line}, column 'duration_s': a repeated profile's period ({duration:g} s) "
                           f"must not end before its last row ({time_s[-1]:g} s)")
    if repeat and (values["clutch"] or values["pedal"]):
        raise ProfileError(f"{source}, line {meta['repeat'][0]}, column 'repeat': a profile with a 'clutch' or "
                           f"'pedal' column cannot repeat")
    engine_rpm = meta_value("initial_engine_speed_rpm", _number, None)
    if engine_rpm is not None and engine_rpm < 0.0:
        raise ProfileError(f"{source}, line {meta['initial_engine_speed_rpm'][0]}, column 'initial_engine_speed_rpm': "
                           f"{engine_rpm:g} is below 0")
    if duration <= 0.0:
        where = f"{source}, line {meta['duration_s'][0]}" if "duration_s" in meta else f"{source}, line {rows[-1][0]}"
        raise ProfileError(f"{where}, column 'duration_s': the run must last more than 0 s (got {duration:g})")
    return Profile(
        path=source, time_s=time_s, engine_torque_nm=np.array(values["engine_torque_nm"] or [0.0] * n),
        gear=np.array(gears if gears else [initial_gear] * n, dtype=int),
        extra_resistance_nm=np.array(values["extra_resistance_nm"] or [0.0] * n),
        torque_interpolation=interpolation["engine_torque_nm"],
        resistance_interpolation=interpolation["extra_resistance_nm"],
        initial_vehicle_speed_m_per_s=speed, initial_gear=int(initial_gear), duration_s=float(duration),
        description=meta.get("description", (0, ""))[1], repeat=bool(repeat),
        clutch=np.array(values["clutch"]) if values["clutch"] else None,
        pedal=np.array(values["pedal"]) if values["pedal"] else None, initial_engine_speed_rpm=engine_rpm,
    )
