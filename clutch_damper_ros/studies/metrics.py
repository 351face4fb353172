"""Per-case metrics of a study, computed from a run's chunks as they come (flat memory).

Every metric is in SI units with the unit in its name:

- ``peak_damper_torque_nm`` / ``peak_time_s``: the largest pump-side damper torque T_1 (Eq. 8)
  over every integrator step, and when; ``lowest_damper_torque_nm``: the most negative (coast);
- ``max_windup_rad``: the largest |theta_p - theta_t| at the output interval;
  ``end_stop_margin_rad``: ``end_stop.angle_rad`` less it (< 0: the spring would go solid);
- ``loop_area_j``, ``equivalent_stiffness_nm_per_rad``, ``equivalent_damping_nms_per_rad``,
  ``loop_shape_ratio``: the last cycle's hysteresis loop (analysis.loop_figures; bench
  scenarios only, NaN otherwise);
- ``settling_time_s``: after the last input change, the time until the damper torque stays
  within 2 % of the change it made (at least 1 N*m) of its final value; NaN if it never does;
- ``max_normal_force_n``: the largest |N_i| of any coil (doc/model.md s3, Eq. 6);
- ``friction_heat_j``: the heat the coils' friction made over the run; ``plate_heat_j``: the
  friction control plate's (doc/dmf.md; 0 without one);
- ``far_end_compression_ratio``: at the peak, the compression of the segment at the unloaded
  end over the one at the loaded end (1: even; the paper's "end coil partly inactive" is < 1);
  ``far_end_share``: the far-end segment's compression over the mean (analysis.compression_evenness);
- ``engine_speed_rpm_initial``, ``energy_residual_relative`` (the ledger's closure, a check);
- ``clutch_energy_j``: the clutch's heat over the run (doc/model.md s8; 0 if it never slipped);
  ``lowest_engine_speed_rpm``: the crank's lowest speed (a launch's dip; below the stall speed
  the engine stalled).
"""

from __future__ import annotations

import math

import numpy as np

from ..analyses.measures import compression_evenness, last_cycle, loop_figures
from ..model.simulation import Result
from ..units import rad_per_s_to_rpm

METRICS = (
    "peak_damper_torque_nm", "peak_time_s", "lowest_damper_torque_nm", "max_windup_rad", "end_stop_margin_rad",
    "loop_area_j", "equivalent_stiffness_nm_per_rad", "equivalent_damping_nms_per_rad", "loop_shape_ratio",
    "settling_time_s", "max_normal_force_n", "friction_heat_j", "far_end_compression_ratio", "far_end_share",
    "engine_speed_rpm_initial", "energy_residual_relative", "clutch_energy_j", "lowest_engine_speed_rpm",
    "plate_heat_j",
)
SETTLING_BAND = 0.02
SETTLING_FLOOR_NM = 1.0


class MetricsAccumulator:
    """Fed a run's chunks in order; :meth:`values` after the last."""

    def __init__(self, scenario, last_change_s: float):
        self.scenario = scenario
        self.last_change_s = last_change_s
        self.first_ledger: dict[str, float] | None = None
        self.max_windup = 0.0
        self.max_normal = 0.0
        self.residual = 0.0
        self.engine_speed0 = math.nan
        self.lowest_engine_speed = math.inf
        self.peak_torque = -math.inf
        self.peak_state: tuple[np.ndarray, float] | None = None
        self.torque_before_change = math.nan
        # settling: the last row outside the band can only be known at the end, so keep the
        # rows since the change compactly: time and torque only
        self._settle_t: list[np.ndarray] = []
        self._settle_torque: list[np.ndarray] = []
        self.bench_rows: list[Result] = []
        self.last: Result | None = None

    def add(self, chunk: Result) -> None:
        if chunk.time_s.size == 0:
            return
        if self.first_ledger is None:
            self.first_ledger = {k: float(v[0]) for k, v in chunk.ledger.items()}
            self.engine_speed0 = rad_per_s_to_rpm(float(chunk.crank_speed_rad_per_s[0]))
        self.lowest_engine_speed = min(self.lowest_engine_speed, rad_per_s_to_rpm(float(chunk.crank_speed_rad_per_s.min())))
        torque = chunk.damper_torque_pump_side_nm
        self.max_windup = max(self.max_windup, float(np.abs(chunk.windup_rad).max()))
        if chunk.element_normal_force_n.size:
            self.max_normal = max(self.max_normal, float(np.abs(chunk.element_normal_force_n).max()))
        self.residual = max(self.residual, float(np.abs(chunk.energy_residual_j(self.first_ledger)).max()))
        i = int(np.argmax(torque))
        if torque[i] > self.peak_torque:
            self.peak_torque = float(torque[i])
            self.peak_state = (chunk.element_displacement_m[i].copy(), float(chunk.windup_rad[i]))
        before = chunk.time_s < self.last_change_s - 1e-12
        if before.any():
            self.torque_before_change = float(torque[before][-1])
        after = ~before
        self._settle_t.append(chunk.time_s[after].copy())
        self._settle_torque.append(torque[after].copy())
        if self.scenario.bench is not None:
            self.bench_rows.append(chunk)
        self.last = chunk

    def _settling_time(self) -> float:
        t = np.concatenate(self._settle_t)
        torque = np.concatenate(self._settle_torque)
        if t.size < 2:
            return math.nan
        final = float(torque[-1])
        change = abs(final - self.torque_before_change) if math.isfinite(self.torque_before_change) else abs(final)
        band = max(SETTLING_BAND * change, SETTLING_FLOOR_NM)
        outside = np.flatnonzero(np.abs(torque - final) > band)
        if outside.size == 0:
            return 0.0
        if outside[-1] >= t.size - 2:  # still outside at the end: it did not settle within the run
            return math.nan
        return float(t[outside[-1] + 1] - self.last_change_s)

    def values(self, stats: dict) -> dict[str, float]:
        last = self.last
        params = last.params
        out = {name: math.nan for name in METRICS}
        out["peak_damper_torque_nm"] = stats["peak_damper_torque_nm"]
        out["peak_time_s"] = stats["peak_time_s"]
        out["lowest_damper_torque_nm"] = stats["lowest_damper_torque_nm"]
        out["max_windup_rad"] = self.max_windup
        out["end_stop_margin_rad"] = params["end_stop.angle_rad"] - self.max_windup
        out["max_normal_force_n"] = self.max_normal
        out["friction_heat_j"] = float(last.ledger["friction_heat_j"][-1]) - self.first_ledger["friction_heat_j"]
        out["engine_speed_rpm_initial"] = self.engine_speed0
        out["lowest_engine_speed_rpm"] = self.lowest_engine_speed
        out["clutch_energy_j"] = float(last.ledger["clutch_heat_j"][-1]) - self.first_ledger["clutch_heat_j"]
        out["plate_heat_j"] = float(last.ledger["plate_heat_j"][-1]) - self.first_ledger["plate_heat_j"]
        input_work = float(last.ledger["input_work_j"][-1]) - self.first_ledger["input_work_j"]
        out["energy_residual_relative"] = self.residual / abs(input_work) if input_work else 0.0
        if self.peak_state is not None and params.elements > 0 and params["damper.model"] == "discrete":
            x, w = self.peak_state
            near, far = compression_evenness(x[:params.elements], w, params["arc_spring.radius_m"], params.consistent)
            out["far_end_compression_ratio"] = far / near if near else math.nan  # NaN / NaN unloaded
            out["far_end_share"] = far
        if self.scenario.bench is not None:
            run = Result.concatenate(self.bench_rows)
            rows = last_cycle(run, self.scenario.bench.frequency_hz)
            loop = loop_figures(run.windup_rad[rows], run.damper_torque_pump_side_nm[rows], run.time_s[rows],
                                self.scenario.bench.frequency_hz)
            out["loop_area_j"] = loop.loop_area_j
            out["equivalent_stiffness_nm_per_rad"] = loop.equivalent_stiffness_nm_per_rad
            out["equivalent_damping_nms_per_rad"] = loop.equivalent_damping_nms_per_rad
            out["loop_shape_ratio"] = loop.shape_ratio
        else:
            out["settling_time_s"] = self._settling_time()
        return out
