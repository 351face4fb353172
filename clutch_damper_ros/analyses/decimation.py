"""What the figures of a long run are drawn from: a min/max envelope that keeps every peak.

The run's rows are cut into ``columns`` bins of equal length (about a pixel column each); every
bin gives two rows, the elementwise minimum and maximum of each quantity over the bin, at the
bin's first and last instants.  Drawn as a line they fill each pixel column from the lowest to
the highest value the run reached there, so a figure costs the same for a minute or an hour
and loses no peak.  Runs of at most ``2 * columns`` rows are kept whole.

Snapshots of single instants (the element profile at the peak torque, at the lowest torque, at
the end) are kept whole too: the "along the spring" panel needs real rows, not envelopes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.simulation import Result, _ROW_FIELDS

DEFAULT_COLUMNS = 2000


@dataclass
class Snapshot:
    label: str
    time_s: float
    windup_rad: float
    element_displacement_m: np.ndarray
    damper_torque_pump_side_nm: float


def _slice(result: Result, rows: slice) -> Result:
    arrays = {name: getattr(result, name)[rows] for name in _ROW_FIELDS}
    return Result(params=result.params, scenario=result.scenario, time_step_s=result.time_step_s,
                  ledger={k: v[rows] for k, v in result.ledger.items()}, stats=result.stats,
                  wall_time_s=result.wall_time_s, **arrays)


class Decimator:
    """Fed a run's chunks in order; :meth:`result` is the envelope (or the whole run if short)."""

    def __init__(self, expected_rows: int, columns: int = DEFAULT_COLUMNS):
        self.whole = expected_rows <= 2 * columns
        self.bin_rows = max(1, -(-expected_rows // columns))  # ceil
        self.parts: list[Result] = []
        self._pending: Result | None = None  # rows not yet making a full bin
        self.peak: Snapshot | None = None
        self.lowest: Snapshot | None = None
        self.last: Snapshot | None = None

    @staticmethod
    def _snapshot(chunk: Result, i: int, label: str) -> Snapshot:
        return Snapshot(label, float(chunk.time_s[i]), float(chunk.windup_rad[i]),
                        chunk.element_displacement_m[i].copy(), float(chunk.damper_torque_pump_side_nm[i]))

    def add(self, chunk: Result) -> None:
        if chunk.time_s.size == 0:
            return
        torque = chunk.damper_torque_pump_side_nm
        hi, lo = int(np.argmax(torque)), int(np.argmin(torque))
        if self.peak is None or torque[hi] > self.peak.damper_torque_pump_side_nm:
            self.peak = self._snapshot(chunk, hi, "at the peak torque")
        if self.lowest is None or torque[lo] < self.lowest.damper_torque_pump_side_nm:
            self.lowest = self._snapshot(chunk, lo, "at the lowest torque")
        self.last = self._snapshot(chunk, -1, "end of run")
        if self.whole:
            self.parts.append(chunk)
            return
        if self._pending is not None:
            chunk = Result.concatenate([self._pending, chunk])
        full = (chunk.time_s.size // self.bin_rows) * self.bin_rows
        if full:
            self.parts.append(self._envelope(_slice(chunk, slice(0, full))))
        self._pending = _slice(chunk, slice(full, None)) if full < chunk.time_s.size else None

    def _envelope(self, rows: Result) -> Result:
        b = self.bin_rows
        bins = rows.time_s.size // b

        def pairs(values: np.ndarray) -> np.ndarray:
            shaped = values.reshape((bins, b) + values.shape[1:])
            out = np.empty((2 * bins,) + values.shape[1:])
            out[0::2], out[1::2] = shaped.min(axis=1), shaped.max(axis=1)
            return out

        arrays = {name: pairs(getattr(rows, name)) for name in _ROW_FIELDS if name != "time_s"}
        times = rows.time_s.reshape(bins, b)
        arrays["time_s"] = np.column_stack((times[:, 0], times[:, -1])).ravel()
        return Result(params=rows.params, scenario=rows.scenario, time_step_s=rows.time_step_s,
                      ledger={k: pairs(v) for k, v in rows.ledger.items()}, stats=rows.stats,
                      wall_time_s=rows.wall_time_s, **arrays)

    def result(self) -> Result:
        parts = self.parts + ([self._pending] if self._pending is not None else [])  # less than a bin: as is
        return Result.concatenate(parts)

    def snapshots(self) -> list[Snapshot]:
        return [s for s in (self.peak, self.lowest, self.last) if s is not None]
