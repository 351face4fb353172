"""Reading .rrd files back: `rerun rrd verify`, and Rerun's dataframe API for the values."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np


def rerun_cli() -> str:
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def verify(path: Path) -> str:
    done = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout + done.stderr


def table(path: Path):
    """Every column of the recording, indexed by sim_time (a pyarrow Table)."""
    import rerun as rr

    with rr.server.Server(datasets={"run": [str(path)]}) as server:
        client = server.client()  # must outlive the query
        dataset = client.get_dataset("run")
        return dataset.reader(index="sim_time").to_arrow_table()


def entities(t) -> set[str]:
    return {name.split(":", 1)[0] for name in t.column_names if name.startswith("/")}


def series(t, column: str, k: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], scalar k) of the rows where ``column`` has a value."""
    times = t.column("sim_time").to_numpy().astype("timedelta64[ns]").astype(np.int64) * 1e-9
    values = t.column(column).to_pylist()
    keep = [i for i, v in enumerate(values) if v]
    return times[keep], np.array([values[i][k] for i in keep])
