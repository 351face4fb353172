"""The simulation object: state, inputs and the compiled kernel behind a small Python API."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import kernel
from .nested_springs import nested_rest_displacements
from .layout import (
    B_AMPLITUDE, B_ANGULAR_FREQ, B_HARMONICS, B_MEAN, B_ON, B_SERIES, B_SPEED, B_TURBINE_OFFSET, B_WINDUP_RATE,
    BENCH_HARMONICS_MAX, IN_DIFF_OFFSET, IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_OVERALL_RATIO, L_SHIFT_RELEASE,
    LEDGER_NAMES,
    N_BENCH, N_INPUTS, N_LEDGER, N_STATS, P_BLOCK_LINKS, P_BLOCK_SIZE, P_NESTED_COUNT, P_NESTED_ELEMENTS, S_AT_FLOOR, S_LIFTED_FIRST_END, S_LIFTED_LAST_END,
    S_MAX_ERROR, S_MAX_ITERATIONS, S_MAX_SUBSTEPS_PER_STEP, S_MIN_STEP, S_MIN_TIME, S_MIN_TORQUE, S_PEAK_TIME,
    S_AT_KINK, S_DOUBLED, S_HISTORY, S_PEAK_TORQUE, S_REFUSED, S_SECOND_PASSES, S_SOLVES, S_STEPS, S_SUBSTEPS, pack_parameters, state_size,
)
from .kernel.driveline import link_torques
from .kernel.workspace import VC_LINK
from .parameters import Parameters
from .stages import INERTIA_NAMES, body_names, published_bodies  # noqa: F401  (re-exported: a Result's bodies)



class DivergenceError(RuntimeError):
    """The integrator produced a non-finite state; the state was left at the last finite step."""


@dataclass
class Result:
    """Outputs at every recorded instant (SI units; see doc/recording.md for each quantity's meaning)."""

    params: Parameters
    scenario: str
    time_step_s: float
    time_s: np.ndarray
    angles_rad: np.ndarray  # (n, 1 + N) in body_names order (INERTIA_NAMES for the default driveline)
    speeds_rad_per_s: np.ndarray  # (n, 1 + N)
    element_displacement_m: np.ndarray  # (n, J) x_i
    element_velocity_m_per_s: np.ndarray  # (n, J) x_i'
    element_bristle_m: np.ndarray  # (n, J) z_i
    element_normal_force_n: np.ndarray  # (n, J) N_i, > 0 outer guide
    element_friction_force_n: np.ndarray  # (n, J) f_i
    damper_torque_pump_side_nm: np.ndarray
    damper_torque_turbine_side_nm: np.ndarray
    engine_torque_nm: np.ndarray  # the engine's net torque on the crank (firing harmonics included)
    ledger: dict[str, np.ndarray]
    overall_ratio: np.ndarray  # G of the gear engaged at each row (0: neutral, also while a shift synchronises)
    # the clutch (model/clutch.py): crank angle and speed (the pump's while locked), slip speed
    # w_e - w_p, the torque it transmits (locked: what keeps it locked), 1 locked / 0 slipping
    crank_angle_rad: np.ndarray = None
    crank_speed_rad_per_s: np.ndarray = None
    clutch_slip_rad_per_s: np.ndarray = None
    clutch_torque_nm: np.ndarray = None
    clutch_locked: np.ndarray = None
    stats: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0

    @property
    def elements(self) -> int:
        return self.element_displacement_m.shape[1]

    @classmethod
    def concatenate(cls, parts: "list[Result]") -> "Result":
        """One result from consecutive chunks of one run (the last chunk's statistics)."""
        last = parts[-1]
        arrays = {name: np.concatenate([getattr(r, name) for r in parts]) for name in _ROW_FIELDS}
        ledger = {name: np.concatenate([r.ledger[name] for r in parts]) for name in last.ledger}
        return cls(params=last.params, scenario=last.scenario, time_step_s=last.time_step_s, ledger=ledger,
                   stats=dict(last.stats), wall_time_s=last.wall_time_s, **arrays)

    @property
    def windup_rad(self) -> np.ndarray:
        """theta_p - theta_t."""
        return self.angles_rad[:, 0] - self.angles_rad[:, 1]

    @property
    def element_contact_side(self) -> np.ndarray:
        """+1 on the outer (upper) guide, -1 on the inner (lower) one (doc/model.md s1)."""
        return np.where(self.element_normal_force_n >= 0.0, 1, -1)

    @property
    def friction_dissipation_j(self) -> np.ndarray:
        """Friction work less the bristle energy stored: heat, as the ledger books it."""
        return self.ledger["friction_work_j"] - (self.ledger["bristle_energy_j"] - self.ledger["bristle_energy_j"][0])

    def energy_residual_j(self, start: "dict[str, float] | None" = None) -> np.ndarray:
        """Input work - road work - (change of kinetic + spring + bristle) - dissipation, since
        ``start`` (the ledger at the run's first row; default this result's first row)."""
        lg = self.ledger
        first = start if start is not None else {name: values[0] for name, values in lg.items()}
        stored = (lg["kinetic_energy_j"] - first["kinetic_energy_j"]) + (lg["spring_energy_j"] - first["spring_energy_j"])
        stored = stored + (lg["bristle_energy_j"] - first["bristle_energy_j"])
        heat = lg["friction_work_j"] - (lg["bristle_energy_j"] - first["bristle_energy_j"])
        dissipated = heat + lg["viscous_dissipation_j"] + lg["redirection_work_j"]
        dissipated = dissipated + lg["shift_release_j"] + lg.get("clutch_heat_j", 0.0) + lg.get("plate_heat_j", 0.0)
        return lg["input_work_j"] - lg["road_work_j"] - stored - dissipated

    @property
    def real_time_factor(self) -> float:
        simulated = self.time_s[-1] - self.time_s[0] if self.time_s.size else 0.0
        return simulated / self.wall_time_s if self.wall_time_s > 0 else math.inf


_ROW_FIELDS = ("time_s", "angles_rad", "speeds_rad_per_s", "element_displacement_m", "element_velocity_m_per_s",
               "element_bristle_m", "element_normal_force_n", "element_friction_force_n", "damper_torque_pump_side_nm",
               "damper_torque_turbine_side_nm", "engine_torque_nm", "overall_ratio", "crank_angle_rad",
               "crank_speed_rad_per_s", "clutch_slip_rad_per_s", "clutch_torque_nm", "clutch_locked")
CLUTCH_HEAT = "clutch_heat_j"  # a ledger entry kept beside the kernel's (model/clutch.py)
_COMPILED: set[tuple[int, int]] = set()  # the driveline blocks' (bodies, links) compiled for
_NO_SCHEDULE = np.zeros(0)  # inputs held over the call


def compile_kernel(packed: np.ndarray | None = None) -> float:
    """Compile (or load from numba's cache) the kernel for the driveline block of the parameter
    vector ``packed`` (default: the default parameter set's); returns the seconds it took.

    The kernel is compiled once per block size (kernel/workspace.py, its ``shape``): a
    Simulation calls this for its own, so that real-time factors never include compilation.
    """
    start = time.perf_counter()
    if packed is None:
        from .parameters import load_parameters

        packed = pack_parameters(load_parameters())
    shape = (int(packed[P_BLOCK_SIZE]), int(packed[P_BLOCK_LINKS]))
    if shape not in _COMPILED:
        J = 1
        bodies = shape[0]
        buf = RecordBuffers.allocate(1, J, bodies)
        p = packed.copy()
        p[P_NESTED_COUNT] = p[P_NESTED_ELEMENTS] = 0.0  # the same types; nested chains run through the same code
        n = J + 1 + bodies
        kernel.advance(np.zeros(n), np.zeros(n), np.zeros(J), 0, 0, 1e-4, p, np.zeros(N_INPUTS),
                       np.zeros(N_BENCH), 1, False, buf.t, buf.q, buf.v, buf.z, buf.normal, buf.friction,
                       buf.torque, buf.ledger, 0, kernel.new_ledger(), np.zeros(N_STATS), _NO_SCHEDULE, _NO_SCHEDULE,
                       *kernel.new_workspace(J, p))
        kernel.row_is_finite(buf.q, buf.v, buf.normal, buf.torque, 0)  # LiveRun's check of every tick
        buf.rows = 1
        buf.fill_locked_clutch(0, p)
        _COMPILED.add(shape)
    return time.perf_counter() - start


class Simulation:
    """State + inputs + kernel.  Inputs are held between calls to :meth:`advance`."""

    def __init__(self, params: Parameters):
        self.params = params
        self.time_step_s = float(params["integrator.time_step_s"])
        self.packed = pack_parameters(params)
        compile_kernel(self.packed)
        self.elements = params.state_elements  # the outer spring's coils, then the nested springs' (layout.py)
        self.driveline = params.driveline
        self.bodies = len(self.driveline.bodies)  # the dense block's (layout.py)
        self._geared_links = [i for i, link in enumerate(self.driveline.links) if link.geared]
        n = state_size(self.elements, self.packed)
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.z = np.zeros(self.elements)
        self.time_s = 0.0
        self.step_count = 0
        self.ledger = kernel.new_ledger()
        self.workspace = kernel.new_workspace(self.elements, self.packed)  # the kernel's scratch, once per simulation
        self._link_scratch = np.zeros_like(self.workspace[3])  # link_torques' from outside the kernel
        self.stats = np.zeros(N_STATS)
        self.stats[S_PEAK_TORQUE] = -np.inf
        self.stats[S_MIN_TORQUE] = np.inf
        self.inputs = np.zeros(N_INPUTS)
        self.bench = np.zeros(N_BENCH)
        self.gear = 0
        self.last_steps = 0  # grid steps the last advance took (fewer where a locked clutch could not hold)
        self.clutch_cannot_hold = False  # the last advance stopped there (model/clutch.py lets it slip)
        # the clutch's (model/clutch.py), recorded with every row: the crank's lead on the pump, rad,
        # and the heat so far, J
        self.crank_lead_rad = 0.0
        self.clutch_heat_j = 0.0

    # --- inputs --------------------------------------------------------------------------------
    @property
    def engine_torque_nm(self) -> float:
        return float(self.inputs[IN_ENGINE_TORQUE])

    @engine_torque_nm.setter
    def engine_torque_nm(self, value: float) -> None:
        self.inputs[IN_ENGINE_TORQUE] = value

    @property
    def extra_resistance_nm(self) -> float:
        return float(self.inputs[IN_EXTRA_RESISTANCE])

    @extra_resistance_nm.setter
    def extra_resistance_nm(self, value: float) -> None:
        self.inputs[IN_EXTRA_RESISTANCE] = value

    def index(self, body: int) -> int:
        """The state index of the dense block's body ``body`` (0: the turbine; layout.py)."""
        return self.elements + 1 + body

    @property
    def body_indices(self) -> list[int]:
        """The state indices of the pump and the dense block's bodies (a Result's angles)."""
        return [0] + [self.index(b) for b in range(self.bodies)]

    @property
    def engine_side_indices(self) -> list[int]:
        """The pump and the bodies up to the gearbox: what turns at the engine's speed when rolling."""
        return [0] + [self.index(b) for b in range(self.driveline.gearbox + 1)]

    @property
    def gearbox_index(self) -> int:
        return self.index(self.driveline.gearbox)

    @property
    def wheel_indices(self) -> list[int]:
        return [self.index(b) for b in self.driveline.wheels]

    @property
    def vehicle_index(self) -> int:
        return self.index(self.driveline.vehicle)

    def record_buffers(self, rows: int) -> "RecordBuffers":
        return RecordBuffers.allocate(rows, self.elements, self.bodies)

    def _links_now(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
        """link_torques' values, the torques a view of a scratch row the next call overwrites."""
        scratch = self._link_scratch
        energy, heat = link_torques(self.q if q is None else q, self.v if v is None else v, self.elements + 1,
                                    self.inputs[IN_OVERALL_RATIO], self.inputs[IN_DIFF_OFFSET], self.packed, scratch,
                                    self.workspace[-1])
        return scratch[VC_LINK, :len(self.driveline.links)], energy, heat

    def link_torques(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
        """(each link's torque in the stage list's order, N*m; the links' spring energy, J; their
        heat rate, W) at the state (default: now; kernel/driveline.py)."""
        torques, energy, heat = self._links_now(q, v)
        return torques.copy(), energy, heat

    def drive_shaft_torque(self) -> float:
        """The geared links' torques summed (the drive shafts' at the differential), N*m."""
        torques = self._links_now()[0]
        return float(sum(torques[i] for i in self._geared_links))

    def wheels_mean(self, x: np.ndarray | None = None) -> float:
        """The driven wheels' mean of ``x`` (default: their speed, rad/s)."""
        return float(np.mean((self.v if x is None else x)[self.wheel_indices]))

    def body_efforts(self, out: np.ndarray) -> None:
        """Into out[2:]: the torque driving each of the block's bodies after the turbine from the
        engine side, N*m: its upstream links' torques (the default: T_ts, T_lds, T_rds, T_tl + T_tr)."""
        torques = self._links_now()[0]
        out[2:] = 0.0
        for i, link in enumerate(self.driveline.links):
            out[1 + link.downstream] += torques[i]

    def link_torque(self, stage: str) -> np.ndarray:
        """The torques of a shaft stage's links now (one per side after the differential)."""
        return self.link_torques()[0][list(self.driveline.link_named(stage))]

    def set_gear(self, gear: int) -> None:
        """Engage ``gear`` (ValueError if unknown) keeping the drive-shaft wind-up continuous.

        Neutral unloads the drive shafts: their spring energy is booked as ``shift_release_j``.
        """
        ratio = self.params.overall_ratio(gear)
        energy_before = self.link_torques()[1]
        theta_g = self.q[self.gearbox_index]
        old_ratio = self.inputs[IN_OVERALL_RATIO]
        if old_ratio != 0.0:
            diff_angle = theta_g / old_ratio + self.inputs[IN_DIFF_OFFSET]
        else:
            diff_angle = self.wheels_mean(self.q)  # free differential: engage unwound
        self.inputs[IN_OVERALL_RATIO] = ratio
        self.inputs[IN_DIFF_OFFSET] = diff_angle - theta_g / ratio if ratio != 0.0 else 0.0
        self.gear = gear
        self.ledger[L_SHIFT_RELEASE] += energy_before - self.link_torques()[1]

    def set_rolling(self, vehicle_speed_m_per_s: float, gear: int) -> None:
        """Steady rolling: every inertia at its matching speed, springs unwound, z = 0."""
        ratio = self.params.overall_ratio(gear)
        w_c = vehicle_speed_m_per_s / self.params["vehicle.tyre_radius_m"]
        self.q[:] = 0.0
        self.v[:] = 0.0
        self.z[:] = 0.0
        self.v[self.gearbox_index + 1:] = w_c  # after the differential
        self.v[self.engine_side_indices] = ratio * w_c
        self.inputs[IN_OVERALL_RATIO] = 0.0
        self.set_gear(gear)
        self.ledger[:] = 0.0

    def set_bench(self, speed_rad_per_s: float, amplitude_rad: float, mean_windup_rad: float, frequency_hz: float,
                  harmonics: np.ndarray | None = None) -> None:
        """Both damper sides prescribed (see scenarios.Bench); the driveline is not used.
        ``harmonics``: (K, 2) cos / sin coefficients of k f added to the wind-up (a measured stroke)."""
        series = np.zeros((0, 2)) if harmonics is None else np.asarray(harmonics, dtype=float).reshape(-1, 2)
        if series.shape[0] > BENCH_HARMONICS_MAX:
            raise ValueError(f"{series.shape[0]} bench harmonics: at most {BENCH_HARMONICS_MAX}")
        self.forget_history()
        self.bench[:] = 0.0  # turbine offset and wind-up rate 0: the motion starts here at t = 0
        self.bench[B_ON], self.bench[B_SPEED], self.bench[B_MEAN] = 1.0, speed_rad_per_s, mean_windup_rad
        self.bench[B_AMPLITUDE], self.bench[B_ANGULAR_FREQ] = amplitude_rad, 2.0 * math.pi * frequency_hz
        self.bench[B_HARMONICS] = series.shape[0]
        self.bench[B_SERIES:B_SERIES + series.size] = series.ravel()
        J = self.elements
        self.q[:] = 0.0
        self.v[:] = 0.0
        self.z[:] = 0.0
        self.q[0] = mean_windup_rad - amplitude_rad + float(series[:, 0].sum())
        rate0 = float(sum((k + 1) * 2.0 * math.pi * frequency_hz * b for k, (_, b) in enumerate(series)))
        # coils at their frictionless static equilibrium for that wind-up: equal segment forces,
        # the spring's ends where the flanges hold them (doc/model.md s1; s6.1 in both directions)
        x_wind = self.params["arc_spring.radius_m"] * self.q[0]
        if self.params.consistent:
            x_first, x_last = max(x_wind, 0.0), min(x_wind, 0.0)
        else:
            x_first, x_last = x_wind, 0.0
        Jo = self.params.elements  # the outer spring's; the nested springs' coils after them
        along = np.arange(1, Jo + 1) / (Jo + 1)
        self.q[1:Jo + 1] = x_first + (x_last - x_first) * along
        self.q[Jo + 1:J + 1] = nested_rest_displacements(self.params.nested_springs, self.params["arc_spring.radius_m"],
                                                         self.q[0])
        self.v[0] = self.v[J + 1] = speed_rad_per_s
        self.v[0] += rate0
        self.ledger[:] = 0.0

    def start(self, scenario) -> None:
        """The scenario's initial state (scenarios.Scenario): on its bench, with the bench's
        stroke harmonics, or rolling at its initial speed in its initial gear (in neutral, the
        engine side at the scenario's engine speed; its firing pulses on if it asks).  The one set-up
        of the offline run (runner) and the live one (live)."""
        if scenario.bench is not None:
            b = scenario.bench
            self.set_bench(b.speed_rad_per_s, b.amplitude_rad, b.mean_windup_rad, b.frequency_hz,
                           np.array(b.harmonics) if b.harmonics else None)
        else:
            self.set_rolling(scenario.initial_vehicle_speed_m_per_s, scenario.initial_gear)
            if scenario.pulsation and not self.params["engine.pulsation"]:  # idle's firing pulses
                self.packed[:] = pack_parameters(self.params.with_overrides({"engine.pulsation": True}))
            w_engine = scenario.initial_engine_speed_rad_per_s
            if w_engine is not None and scenario.initial_gear == 0:  # in neutral: engine, damper and input shaft
                self.v[self.engine_side_indices] = w_engine

    def hold_flange_speeds(self, pump_speed_rad_per_s: float, turbine_speed_rad_per_s: float) -> None:
        """Both flanges prescribed from here on at these speeds, continuing from the present
        angles (the bench mode, doc/model.md s5; the damper-only FMU's inputs held over a step)."""
        J = self.elements
        t0 = self.step_count * self.time_step_s
        windup = self.q[0] - self.q[J + 1]
        rate = pump_speed_rad_per_s - turbine_speed_rad_per_s
        self.forget_history()
        self.bench[:] = 0.0
        self.bench[B_ON] = 1.0
        self.bench[B_SPEED] = turbine_speed_rad_per_s
        self.bench[B_TURBINE_OFFSET] = self.q[J + 1] - turbine_speed_rad_per_s * t0
        self.bench[B_MEAN] = windup - rate * t0
        self.bench[B_WINDUP_RATE] = rate

    def forget_history(self) -> None:
        """The error estimate's history (kernel/control.py) no longer leads here: the prescribed
        motion changed.  The kernel notices a state set from outside or a changed input itself."""
        self.stats[S_HISTORY] = 0.0

    # --- stepping ------------------------------------------------------------------------------
    def advance(self, n_steps: int, buffers: "RecordBuffers | None" = None, record_every: int = 1, record_last: bool = False,
                torque_per_step: np.ndarray | None = None, resistance_per_step: np.ndarray | None = None) -> int:
        """Integrate ``n_steps`` steps with the inputs held; returns the rows recorded.

        A row at the start of every ``record_every``-th step (0: none), and the end state if
        ``record_last``.  ``torque_per_step`` / ``resistance_per_step`` (n_steps + 1 values, the
        last for the end row) replace the held engine torque / extra resistance step by step; the
        held inputs are then left at their last values."""
        if buffers is None:  # the state only
            buf, record_every, record_last = RecordBuffers.empty(self.elements, self.bodies), 0, False
        else:
            buf = buffers
        # the kernel drops rows past the buffer's end: refuse loudly instead
        first = self.step_count
        due = ((first + n_steps - 1) // record_every - (first - 1) // record_every) if record_every > 0 and n_steps else 0
        needed = due + (1 if record_last else 0)
        if buf.rows + needed > buf.t.shape[0]:
            raise ValueError(f"record buffer of {buf.t.shape[0]} rows too small for {needed} more after {buf.rows}")
        torque = _NO_SCHEDULE if torque_per_step is None else np.ascontiguousarray(torque_per_step, dtype=np.float64)
        resistance = (_NO_SCHEDULE if resistance_per_step is None
                      else np.ascontiguousarray(resistance_per_step, dtype=np.float64))
        r0 = buf.rows
        rows, status, steps = kernel.advance(
            self.q, self.v, self.z, self.step_count, n_steps, self.time_step_s, self.packed,
            self.inputs, self.bench, record_every, record_last,
            buf.t, buf.q, buf.v, buf.z, buf.normal, buf.friction, buf.torque, buf.ledger, buf.rows,
            self.ledger, self.stats, torque, resistance, *self.workspace,
        )
        if torque.size:
            self.inputs[IN_ENGINE_TORQUE] = torque[-1]
        if resistance.size:
            self.inputs[IN_EXTRA_RESISTANCE] = resistance[-1]
        buf.ratio[buf.rows:buf.rows + rows] = self.inputs[IN_OVERALL_RATIO]  # held over the call
        buf.rows += rows
        self._fill_locked_clutch(buf, r0)
        if status == kernel.STATUS_DIVERGED:
            raise DivergenceError(f"integrator diverged near t = {self.time_s:.6f} s")
        self.last_steps = steps
        self.clutch_cannot_hold = status == kernel.STATUS_CLUTCH_SLIPS
        self.step_count += steps
        self.time_s = self.step_count * self.time_step_s
        if status == kernel.STATUS_CLUTCH_SLIPS and steps == n_steps and record_last:
            rows += self.advance(0, buf, record_last=True)  # the end row, which the kernel left unrecorded
            self.last_steps = steps
        return rows

    def advance_part(self, h: float, buf: "RecordBuffers", record: bool, record_last: bool, t_start: float) -> None:
        """One step of h (a part of a grid step, model/clutch.py) from ``t_start``, the held
        inputs; the start row if ``record``, the end row if ``record_last``; the step count is the
        caller's to advance.  The error estimate's history does not lead across it."""
        self.forget_history()
        r0 = buf.rows
        extremes = self.stats[S_PEAK_TORQUE], self.stats[S_MIN_TORQUE]
        rows, status, _ = kernel.advance(
            self.q, self.v, self.z, 0, 1, h, self.packed, self.inputs, self.bench, 1 if record else 0, record_last,
            buf.t, buf.q, buf.v, buf.z, buf.normal, buf.friction, buf.torque, buf.ledger, buf.rows,
            self.ledger, self.stats, _NO_SCHEDULE, _NO_SCHEDULE, *self.workspace)
        times = ([t_start] if record else []) + ([t_start + h] if record_last else [])
        buf.t[r0:r0 + rows] = times[:rows]
        buf.ratio[r0:r0 + rows] = self.inputs[IN_OVERALL_RATIO]
        buf.rows += rows
        self._fill_locked_clutch(buf, r0)
        # the kernel timed the part from 0: a new extreme's time from the part's start
        if self.stats[S_PEAK_TORQUE] != extremes[0]:
            self.stats[S_PEAK_TIME] += t_start
        if self.stats[S_MIN_TORQUE] != extremes[1]:
            self.stats[S_MIN_TIME] += t_start
        self.forget_history()
        if status == kernel.STATUS_DIVERGED:
            raise DivergenceError(f"integrator diverged near t = {t_start:.6f} s")

    def _fill_locked_clutch(self, buf: "RecordBuffers", r0: int) -> None:
        """The clutch columns of the rows from ``r0`` as if locked (a slipping clutch writes its
        own over them)."""
        buf.fill_locked_clutch(r0, self.packed, self.crank_lead_rad, self.clutch_heat_j)

    def snapshot(self, buf: "RecordBuffers") -> dict:
        """The state, ledger, statistics and kernel scratch, to take a step again (model/clutch.py)."""
        return {"arrays": [a.copy() for a in (self.q, self.v, self.z, self.ledger, self.stats, self.inputs,
                                              self.packed, *self.workspace[:-1])], "rows": buf.rows,
                "clutch": (self.crank_lead_rad, self.clutch_heat_j)}

    def restore(self, snap: dict, buf: "RecordBuffers") -> None:
        for target, saved in zip((self.q, self.v, self.z, self.ledger, self.stats, self.inputs, self.packed,
                                  *self.workspace[:-1]), snap["arrays"]):
            target[...] = saved
        buf.rows = snap["rows"]
        self.crank_lead_rad, self.clutch_heat_j = snap["clutch"]

    @property
    def error_controlled(self) -> bool:
        return bool(self.params["integrator.error_control"])

    @property
    def substeps(self) -> int:
        """Substeps taken so far (every grid step is one when the error control is off)."""
        return int(self.stats[S_SUBSTEPS])

    def statistics(self) -> dict[str, float]:
        steps = max(self.stats[S_STEPS], 1.0)
        controlled = self.error_controlled
        return {
            "steps": float(self.stats[S_STEPS]),
            # error control (kernel/control.py): what the tolerance cost and what it allowed
            "error_control": controlled,
            "relative_tolerance": float(self.params["integrator.relative_tolerance"]) if controlled else math.nan,
            "absolute_tolerance_nm": float(self.params["integrator.absolute_tolerance_nm"]) if controlled else math.nan,
            "relative_to": str(self.params["integrator.relative_to"]) if controlled else "fixed step",
            "error_estimate": str(self.params["integrator.error_estimate"]) if controlled else "fixed step",
            "substeps": float(self.stats[S_SUBSTEPS]),
            "substeps_by_step_doubling": float(self.stats[S_DOUBLED]),
            "substeps_refused": float(self.stats[S_REFUSED]),
            "substeps_at_finest_level_over_tolerance": float(self.stats[S_AT_FLOOR]),
            "substeps_kept_at_zero_windup_over_tolerance": float(self.stats[S_AT_KINK]),
            "smallest_step_s": float(self.stats[S_MIN_STEP]) if self.stats[S_SUBSTEPS] else math.nan,
            "largest_error_estimate": float(self.stats[S_MAX_ERROR]) if controlled else math.nan,
            "most_substeps_per_grid_step": float(self.stats[S_MAX_SUBSTEPS_PER_STEP]),
            "mean_solves_per_step": float(self.stats[S_SOLVES] / steps),
            "max_solves_per_step": float(self.stats[S_MAX_ITERATIONS]),
            "steps_with_second_pass": float(self.stats[S_SECOND_PASSES]),
            "peak_damper_torque_nm": float(self.stats[S_PEAK_TORQUE]),
            "peak_time_s": float(self.stats[S_PEAK_TIME]),
            "lowest_damper_torque_nm": float(self.stats[S_MIN_TORQUE]),
            "lowest_time_s": float(self.stats[S_MIN_TIME]),
            # consistent formulation only (the paper's ends never leave their plates)
            "element_1_end_lifted_s": float(self.stats[S_LIFTED_FIRST_END]),
            "element_J_end_lifted_s": float(self.stats[S_LIFTED_LAST_END]),
        }


@dataclass
class RecordBuffers:
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    z: np.ndarray
    normal: np.ndarray
    friction: np.ndarray
    torque: np.ndarray
    ledger: np.ndarray
    ratio: np.ndarray
    clutch: np.ndarray  # (rows, 6): crank angle, crank speed, slip, clutch torque, locked, clutch heat
    rows: int = 0

    @classmethod
    def allocate(cls, rows: int, elements: int, bodies: int) -> "RecordBuffers":
        n = elements + 1 + bodies
        return cls(np.zeros(rows), np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, elements)),
                   np.zeros((rows, elements)), np.zeros((rows, elements)), np.zeros((rows, 3)),
                   np.zeros((rows, N_LEDGER)), np.zeros(rows), np.zeros((rows, 6)))

    def fill_locked_clutch(self, start: int, packed: np.ndarray, slip_angle: float = 0.0, heat_j: float = 0.0) -> None:
        """The clutch columns of the rows from ``start``, locked: the crank is the pump (ahead of
        it by ``slip_angle``), the torque what keeps it locked (kernel.fill_locked_clutch)."""
        if self.rows > start:
            kernel.fill_locked_clutch(self.q, self.v, self.torque, self.clutch, start, self.rows, packed,
                                      slip_angle, heat_j)

    @classmethod
    def empty(cls, elements: int, bodies: int) -> "RecordBuffers":
        return cls.allocate(0, elements, bodies)

    def to_result(self, sim: Simulation, scenario: str, wall: float) -> Result:
        r = self.rows
        J = sim.elements
        body = sim.body_indices
        return Result(
            params=sim.params, scenario=scenario, time_step_s=sim.time_step_s,
            time_s=self.t[:r].copy(),
            angles_rad=self.q[:r][:, body].copy(), speeds_rad_per_s=self.v[:r][:, body].copy(),
            element_displacement_m=self.q[:r, 1:J + 1].copy(), element_velocity_m_per_s=self.v[:r, 1:J + 1].copy(),
            element_bristle_m=self.z[:r].copy(), element_normal_force_n=self.normal[:r].copy(),
            element_friction_force_n=self.friction[:r].copy(),
            damper_torque_pump_side_nm=self.torque[:r, 0].copy(),
            damper_torque_turbine_side_nm=self.torque[:r, 1].copy(),
            engine_torque_nm=self.torque[:r, 2].copy(),
            ledger={**{name: self.ledger[:r, i].copy() for i, name in enumerate(LEDGER_NAMES)},
                    CLUTCH_HEAT: self.clutch[:r, 5].copy()},
            overall_ratio=self.ratio[:r].copy(),
            crank_angle_rad=self.clutch[:r, 0].copy(), crank_speed_rad_per_s=self.clutch[:r, 1].copy(),
            clutch_slip_rad_per_s=self.clutch[:r, 2].copy(), clutch_torque_nm=self.clutch[:r, 3].copy(),
            clutch_locked=self.clutch[:r, 4].copy(),
            stats=sim.statistics(), wall_time_s=wall,
        )
