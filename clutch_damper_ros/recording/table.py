"""A run's outputs as a Parquet table, written chunk by chunk as the run computes them.

One row per recorded instant; one column per quantity, named with its unit (the same names
as `model.simulation.Result`, elements numbered from 1, inertias by name).  The table is a
folder of Parquet files, one per chunk (``pyarrow.parquet.read_table(folder)``, pandas and
DuckDB read it as one table); each chunk is written and let go, so memory stays flat however
long the run.  The table's
metadata holds the parameter set (ROS YAML), the scenario, the step and the element count,
so that :func:`read_table` gives back a `Result`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from ..model.layout import LEDGER_NAMES
from ..model.parameters import parse_parameters
from ..model.simulation import CLUTCH_HEAT, Result, body_names

ELEMENT_FIELDS = (("element_displacement_m", "displacement_m"), ("element_velocity_m_per_s", "velocity_m_per_s"),
                  ("element_bristle_m", "bristle_m"), ("element_normal_force_n", "normal_force_n"),
                  ("element_friction_force_n", "friction_force_n"))
SCALAR_FIELDS = ("damper_torque_pump_side_nm", "damper_torque_turbine_side_nm", "engine_torque_nm", "overall_ratio")
# the clutch (model/clutch.py; tables before it have none: read back as locked, the crank the pump)
CLUTCH_FIELDS = ("crank_angle_rad", "crank_speed_rad_per_s", "clutch_slip_rad_per_s", "clutch_torque_nm",
                 "clutch_locked")
LEDGER_COLUMNS = LEDGER_NAMES + (CLUTCH_HEAT,)


class TableError(OSError):
    """The table could not be written (the message says where and why); what was written stays readable."""


def column_names(elements: int, bodies: tuple[str, ...]) -> list[str]:
    """``bodies``: simulation.body_names of the run's stage list (the default's six for the default)."""
    names = ["time_s"]
    names += [f"{body}_angle_rad" for body in bodies] + [f"{body}_speed_rad_per_s" for body in bodies]
    for _, suffix in ELEMENT_FIELDS:
        names += [f"element_{i}_{suffix}" for i in range(1, elements + 1)]
    return names + list(SCALAR_FIELDS) + list(CLUTCH_FIELDS) + list(LEDGER_COLUMNS)


def _columns(result: Result) -> list[np.ndarray]:
    cols = [result.time_s]
    bodies = result.angles_rad.shape[1]
    cols += [result.angles_rad[:, k] for k in range(bodies)] + [result.speeds_rad_per_s[:, k] for k in range(bodies)]
    for field, _ in ELEMENT_FIELDS:
        values = getattr(result, field)
        cols += [values[:, i] for i in range(values.shape[1])]
    cols += [getattr(result, name) for name in SCALAR_FIELDS + CLUTCH_FIELDS]
    return cols + [result.ledger[name] for name in LEDGER_COLUMNS]


class TableWriter:
    """Append chunks of one run to the folder ``path`` (a Parquet dataset, a new folder): each
    chunk one file ``part-NNNNNN.parquet``, written beside and renamed into place, so that a
    crash or a full disk keeps every part before it readable."""

    def __init__(self, path: Path, result_like: Result, scenario: str, replace: bool = False):
        """``replace``: an earlier table at ``path`` (a folder of parts and nothing else) is
        deleted first, as a rerun overwrites its figures; anything else there is refused."""
        self.path = Path(path)
        self.names = column_names(result_like.elements, body_names(result_like.params.driveline))
        meta = {"clutch_damper_ros.parameters": result_like.params.as_ros_yaml(),
                "clutch_damper_ros.source": result_like.params.source,
                "clutch_damper_ros.run": json.dumps({"scenario": scenario, "time_step_s": result_like.time_step_s,
                                                     "elements": result_like.elements})}
        self.schema = pa.schema([pa.field(n, pa.float64()) for n in self.names], metadata=meta)
        self.rows = 0
        self.parts = 0
        if self.path.exists():
            ours = self.path.is_dir() and all(p.name.startswith("part-") and p.name.endswith((".parquet", ".partial"))
                                              for p in self.path.iterdir())
            if not (replace and ours):
                raise TableError(f"{self.path}: already exists" + (" and is not a table of parts" if replace else "")
                                 + "; choose another --out")
            for part in self.path.iterdir():
                part.unlink()
            self.path.rmdir()
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise TableError(f"{self.path}: cannot create the table's folder: {exc.strerror}") from None

    def write(self, chunk: Result) -> None:
        if chunk.time_s.size == 0:
            return
        table = pa.Table.from_arrays([pa.array(c) for c in _columns(chunk)], schema=self.schema)
        final = self.path / f"part-{self.parts:06d}.parquet"
        partial = final.with_suffix(".parquet.partial")
        try:
            # zstd without dictionaries: dictionaries cost 4x the time on floats and save nothing
            pq.write_table(table, str(partial), compression="zstd", compression_level=1, use_dictionary=False)
            partial.rename(final)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            raise TableError(f"{self.path}: writing stopped after {self.rows} rows in {self.parts} parts, which "
                             f"stay readable: {exc.strerror or exc}") from None
        self.rows += chunk.time_s.size
        self.parts += 1

    def close(self) -> None:
        """Nothing is held open between chunks; kept for symmetry with the other writers."""


def read_table(path: Path) -> Result:
    """A table written by :class:`TableWriter` back as a `Result` (statistics not included)."""
    parts = sorted(Path(path).glob("part-*.parquet"))
    if not parts:
        raise TableError(f"{path}: no table parts (part-*.parquet) in it")
    table = pa.concat_tables([pq.read_table(str(part)) for part in parts])
    meta = table.schema.metadata
    params = parse_parameters(yaml.safe_load(meta[b"clutch_damper_ros.parameters"].decode()),
                              meta[b"clutch_damper_ros.source"].decode())
    run = json.loads(meta[b"clutch_damper_ros.run"])
    J = run["elements"]
    bodies = body_names(params.driveline)
    col = {name: table.column(name).to_numpy() for name in table.column_names}
    element = {field: np.column_stack([col[f"element_{i}_{suffix}"] for i in range(1, J + 1)]) if J else
               np.zeros((table.num_rows, 0)) for field, suffix in ELEMENT_FIELDS}
    n = table.num_rows
    locked = {"crank_angle_rad": col["engine_angle_rad"], "crank_speed_rad_per_s": col["engine_speed_rad_per_s"],
              "clutch_slip_rad_per_s": np.zeros(n), "clutch_torque_nm": col["damper_torque_pump_side_nm"],
              "clutch_locked": np.ones(n), CLUTCH_HEAT: np.zeros(n),  # a table from before the clutch
              "plate_heat_j": np.zeros(n)}  # ... or before the control plate
    return Result(
        params=params, scenario=run["scenario"], time_step_s=run["time_step_s"], time_s=col["time_s"],
        angles_rad=np.column_stack([col[f"{b}_angle_rad"] for b in bodies]),
        speeds_rad_per_s=np.column_stack([col[f"{b}_speed_rad_per_s"] for b in bodies]),
        **element, **{name: col[name] for name in SCALAR_FIELDS},
        **{name: col.get(name, locked[name]) for name in CLUTCH_FIELDS},
        ledger={name: col.get(name, locked.get(name)) for name in LEDGER_COLUMNS},
    )
