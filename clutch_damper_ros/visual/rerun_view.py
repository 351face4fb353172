"""The Rerun view of a run: the paper's figures, live or from a recording (issue 5; no ROS import).

One layout for every source (the node live, `simulate`, `hysteresis`, `replay BAG`): the
source hands over columns (:class:`Frames`, :class:`StatusFrames`) and :class:`RerunView`
sends them in batches with ``send_columns``.  Series names, units and colours are logged once,
static; the blueprint is sent by the project.

Entities (under ``root``, "" for a single run):
  torque            3 Scalars: pump side, turbine side, engine torque applied [N*m]  (Fig. 7)
  speeds            6 Scalars: engine, turbine, gearbox, wheel_left, wheel_right, vehicle [rpm]; the
                    last three times G, referred to the engine side (Fig. 6)
  vehicle/speed                                                   Scalars [km/h]
  elements/displacement                                           J Scalars [mm]      (Fig. 8)
  elements/normal_force                                           J Scalars [N]
  spring/displacement     Points2D (element i, x_i [mm]) now (live: every 10th tick)   (Fig. 8)
  spring/normal_force     Points2D (element i, N_i [N]) now, red = outer guide, blue = inner
  spring/<name>/...       the same of each nested spring (arc_spring.springs), its coils where
                          they sit inside the outer ones (model/nested_springs.CoilLayout)
  hysteresis/loop         Points2D (wind-up x k_td [N*m], damper torque [N*m]), a trail  (Figs. 9-10)
  status/gear, status/command_age, status/rejected_inputs, status/real_time_factor    Scalars
Timelines: ``sim_time`` always; ``wall_time`` where the node runs live.
"""

from __future__ import annotations

import math
import os
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.nested_springs import CoilLayout
from ..model.stages import published_bodies
from ..units import RPM_PER_RAD_PER_S, m_per_s_to_kmh

MODES = ("off", "spawn", "save", "serve", "save+spawn", "save+serve")
BODY_NAMES = ("engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle")
RPM_PER_RAD_S = RPM_PER_RAD_PER_S
_SPEED_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75))
OUTER, INNER = (214, 39, 40), (31, 119, 180)


class RerunError(RuntimeError):
    """A Rerun mode that cannot work here (no display for spawn, an unknown mode)."""


@dataclass(frozen=True)
class ViewScales:
    """What the display needs of the parameter set: km/h from the vehicle's speed, and the
    wind-up in N*m (times the springs' small-angle rate k_td), so that the hysteresis loop
    has both axes in N*m and fills its panel (in degrees it is a thin vertical streak)."""

    tyre_radius_m: float
    torsional_rate_nm_per_rad: float

    @classmethod
    def of(cls, params) -> "ViewScales":
        return cls(params["vehicle.tyre_radius_m"], params.torsional_rate_nm_per_rad)


def initial_overall_ratio(params) -> float:
    """G at the start of a run: the paper scenario's gear when rolling, 0 on the test bench."""
    return 0.0 if params["scenario"] == "hysteresis" else params.overall_ratio(params["paper_step.gear"])


@dataclass
class Frames:
    """The per-tick columns of a run, n rows (SI units; converted for display here)."""

    sim_time_s: np.ndarray
    torque_pump_nm: np.ndarray
    torque_turbine_nm: np.ndarray
    engine_torque_nm: np.ndarray
    speeds_rad_per_s: np.ndarray  # (n, 6) BODY_NAMES order
    element_x_m: np.ndarray  # (n, J)
    element_normal_n: np.ndarray  # (n, J)
    windup_rad: np.ndarray
    overall_ratio: np.ndarray  # G engaged (0 in neutral or on the bench): wheels are shown times G
    scales: ViewScales
    wall_time_ns: np.ndarray | None = None
    clutch: np.ndarray | None = None  # (n, 2): slip speed crank - disc [rad/s], clutch torque [N*m]; None: no clutch

    def __len__(self) -> int:
        return int(self.sim_time_s.size)

    def every(self, k: int) -> "Frames":
        """Every ``k``-th row (the live stream's lower rate)."""
        if k <= 1:
            return self
        s = slice(None, None, k)
        return Frames(self.sim_time_s[s], self.torque_pump_nm[s], self.torque_turbine_nm[s], self.engine_torque_nm[s],
                      self.speeds_rad_per_s[s], self.element_x_m[s], self.element_normal_n[s], self.windup_rad[s],
                      self.overall_ratio[s], self.scales, None if self.wall_time_ns is None else self.wall_time_ns[s],
                      None if self.clutch is None else self.clutch[s])

    @classmethod
    def from_result(cls, result, every: int = 1) -> "Frames":
        """From a `model.simulation.Result` (every ``every``-th row)."""
        s = slice(None, None, every)
        p = result.params
        ratio = np.zeros(result.time_s[s].size) if result.scenario == "bench_hysteresis" else result.overall_ratio[s]
        speeds = result.speeds_rad_per_s[s][:, list(published_bodies(p.driveline)[1][:len(BODY_NAMES)])]
        clutch = None
        if p.driveline.clutch is not None and result.scenario != "bench_hysteresis":  # the engine is the crank, as the node shows it
            speeds = speeds.copy()
            speeds[:, 0] = result.crank_speed_rad_per_s[s]
            clutch = np.column_stack([result.clutch_slip_rad_per_s[s], result.clutch_torque_nm[s]])
        return cls(result.time_s[s], result.damper_torque_pump_side_nm[s], result.damper_torque_turbine_side_nm[s],
                   result.engine_torque_nm[s], speeds, result.element_displacement_m[s],
                   result.element_normal_force_n[s], result.windup_rad[s], ratio,
                   ViewScales.of(p), clutch=clutch)


@dataclass
class StatusFrames:
    sim_time_s: np.ndarray
    gear: np.ndarray
    command_age_s: np.ndarray  # the older of the two torque commands; NaN: none received
    rejected_inputs: np.ndarray  # cumulative count
    real_time_factor: np.ndarray
    wall_time_ns: np.ndarray | None = None


class FrameBuffer:
    """Preallocated rows filled one tick at a time by a live source, handed over in batches."""

    def __init__(self, elements: int, scales: ViewScales, rows: int = 100):
        self.rows = rows
        self.n = 0
        self.scales = scales
        self.t = np.zeros(rows)
        self.wall = np.zeros(rows, dtype=np.int64)
        self.scalars = np.zeros((rows, 5))  # pump, turbine, engine, windup, overall ratio
        self.speeds = np.zeros((rows, 6))
        self.x = np.zeros((rows, elements))
        self.normal = np.zeros((rows, elements))
        self.clutch = np.zeros((rows, 2))
        self.has_clutch = False

    def add(self, sim_time_s, wall_ns, torque_pump, torque_turbine, engine_torque, windup, overall_ratio, speeds, x,
            normal, clutch=None) -> bool:
        """Returns True when full.  ``clutch``: (slip speed, clutch torque), if there is one."""
        i = self.n
        self.t[i] = sim_time_s
        self.wall[i] = wall_ns
        row = self.scalars[i]
        row[0], row[1], row[2], row[3], row[4] = torque_pump, torque_turbine, engine_torque, windup, overall_ratio
        self.speeds[i] = speeds[:6]  # the default's six (LiveRun.body_states puts them first)
        self.x[i] = x
        self.normal[i] = normal
        if clutch is not None:
            self.has_clutch = True
            self.clutch[i, 0], self.clutch[i, 1] = clutch
        self.n = i + 1
        return self.n == self.rows

    def take(self) -> Frames | None:
        n = self.n
        if n == 0:
            return None
        self.n = 0
        return Frames(self.t[:n].copy(), self.scalars[:n, 0].copy(), self.scalars[:n, 1].copy(),
                      self.scalars[:n, 2].copy(), self.speeds[:n].copy(), self.x[:n].copy(), self.normal[:n].copy(),
                      self.scalars[:n, 3].copy(), self.scalars[:n, 4].copy(), self.scales, self.wall[:n].copy(),
                      self.clutch[:n].copy() if self.has_clutch else None)


def engine_side_rpm(speeds_rad_per_s: np.ndarray, overall_ratio: np.ndarray) -> np.ndarray:
    """The six speeds in rpm, the wheels and the vehicle times G (as the paper's Fig. 6 and the
    offline figure show them), so that their oscillation against the engine shows; in neutral
    or on the bench (G = 0) as they are."""
    scale = np.where(overall_ratio == 0.0, 1.0, overall_ratio)
    rpm = speeds_rad_per_s * RPM_PER_RAD_S
    rpm[:, 3:] *= scale[:, None]
    return rpm


def parse_mode(mode: str | bool) -> str:
    if mode is False:  # YAML 1.1 and ROS read a bare `off` as false
        return "off"
    if mode not in MODES:
        raise RerunError(f"rerun mode {mode!r}: expected one of {', '.join(MODES)}")
    return mode


def _path(root: str, name: str) -> str:
    return f"/{root}/{name}" if root else f"/{name}"


def blueprint(roots: list[str], live: bool = False, comparisons: tuple[tuple[str, str], ...] = (),
              nested: dict[str, tuple[str, ...]] | None = None):
    """The project's layout: one grid per run (tabs when there are several); ``comparisons``
    (entity, title) add a first tab of runs compared on the same axes; ``nested``: per root the
    nested springs' names, drawn with the outer spring in its along-the-spring panels."""
    import rerun.blueprint as rrb

    timeline = "sim_time"
    trail = rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())
    recent = rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-2.0),
                                  end=rrb.TimeRangeBoundary.cursor_relative()) if live else None

    def grid(root: str):
        p = lambda name: _path(root, name)  # noqa: E731
        inside = (nested or {}).get(root, ())

        def along(what: str, title: str):  # the outer spring's coils, and the nested springs' over them
            if not inside:
                return rrb.Spatial2DView(origin=p(f"spring/{what}"), name=title)
            return rrb.Spatial2DView(origin=p("spring"), name=title + "; nested coils small, where they sit",
                                     contents=[f"+ {p(f'spring/{what}')}"] + [f"+ {p(f'spring/{n}/{what}')}" for n in inside])
        # legends in the corner the curves leave free (after a tip-in they settle high), or none
        # where a colour ramp says it (element 1 blue ... element J red)
        low = rrb.PlotLegend(corner=rrb.Corner2D.RightBottom)
        hidden = rrb.PlotLegend(visible=False)
        return rrb.Grid(
            rrb.TimeSeriesView(origin=p("torque"), name="Damper torque [N·m] (Fig. 7)", time_ranges=recent,
                               plot_legend=low),
            rrb.TimeSeriesView(origin=p("speeds"), name="Angular speeds [rpm], wheels and vehicle x G (Fig. 6)",
                               time_ranges=recent, plot_legend=low),
            rrb.TimeSeriesView(origin=p("vehicle"), name="Vehicle speed [km/h]", time_ranges=recent, plot_legend=hidden),
            rrb.TimeSeriesView(origin=p("elements/displacement"),
                               name="Element displacements x_i [mm], element 1 blue ... J red (Fig. 8)",
                               time_ranges=recent, plot_legend=hidden),
            along("displacement", "Along the spring now: x_i [mm] vs element (y grows downward)"),
            rrb.TimeSeriesView(origin=p("elements/normal_force"), name="Normal forces N_i [N], element 1 blue ... J red",
                               time_ranges=recent, plot_legend=hidden),
            along("normal_force", "Contact now: N_i [N] vs element, red outer, blue inner guide (y grows downward)"),
            rrb.Spatial2DView(origin=p("hysteresis"),
                              name="Hysteresis: damper torque [N·m] vs wind-up x k_td [N·m], y grows downward (Figs. 9-10)",
                              time_ranges=trail),
            rrb.TimeSeriesView(origin=p("status"), contents=[p("status/gear"), p("status/command_age"),
                                                             p("status/rejected_inputs")],
                               name="Gear, command age [s], rejected inputs", time_ranges=recent,
                               plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop)),
            rrb.TimeSeriesView(origin=p("status/real_time_factor"), name="Real-time factor achieved",
                               time_ranges=recent, plot_legend=hidden),
            rrb.TimeSeriesView(origin=p("clutch"), name="Clutch: slip [rpm] and torque [N·m] (empty without one)",
                               time_ranges=recent, plot_legend=low),
            rrb.TextLogView(origin=p("events"), name="Events: resets, rejected inputs, recording"),
            name=root or "clutch damper",
        )

    grids = [grid(r) for r in roots]
    if comparisons:
        grids.insert(0, rrb.Vertical(*(rrb.TimeSeriesView(origin=f"/{entity}", name=title,
                                                          plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightBottom))
                                       for entity, title in comparisons), name="compared"))
    layout = grids[0] if len(grids) == 1 else rrb.Tabs(*grids)
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=timeline), collapse_panels=False)


class RerunView:
    """The project's blueprint on one or two Rerun recording streams; ``log`` sends a batch of frames.

    ``save`` and ``spawn`` get every row.  ``serve`` gets every ``serve_every``-th row (a lower live
    rate, so a viewer on a slow machine keeps up), on its own stream when it comes with ``save``;
    its gRPC server keeps at most ``server_memory_limit`` for viewers that connect late and
    drops the oldest data beyond that."""

    def __init__(self, mode: str, elements: "int | CoilLayout | dict[str, int | CoilLayout]", rrd_path: Path | None = None,
                 grpc_port: int = 9876,
                 recording_name: str = "clutch damper", roots: list[str] | None = None, live: bool = False,
                 server_memory_limit: str = "1GiB", serve_every: int = 1,
                 comparisons: tuple[tuple[str, str], ...] = ()):
        """``elements``: J (one spring), the coils' layout (``CoilLayout.of(params)``: nested
        springs too), or either per root (the conventional model has none)."""
        import rerun as rr

        self.rr = rr
        self.mode = parse_mode(mode)
        self.roots = roots or [""]
        per_root = elements if isinstance(elements, dict) else {root: elements for root in self.roots}
        self.layouts = {root: CoilLayout.single(e) if isinstance(e, int) else e for root, e in per_root.items()}
        self.elements = {root: layout.total for root, layout in self.layouts.items()}
        self.rrd_path = rrd_path
        self.snapshot_every = 10 if live else 1  # live: the along-the-spring snapshots at 1/10 of the tick rate
        self.url: str | None = None
        self.streams: list[tuple[object, int]] = []  # (recording stream, every how many rows it gets)
        if self.mode == "off":
            return
        if "spawn" in self.mode and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise RerunError("rerun 'spawn' needs a display (none here): use 'save' or 'serve' and open the "
                             "viewer elsewhere")
        full = []
        if "save" in self.mode:
            if rrd_path is None:
                raise RerunError("rerun 'save' needs a file path")
            rrd_path.parent.mkdir(parents=True, exist_ok=True)
            full.append(rr.FileSink(str(rrd_path)))
        if "spawn" in self.mode:
            rr.spawn(port=grpc_port, connect=False)
            full.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{grpc_port}/proxy"))
        served = []
        if "serve" in self.mode:
            served.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=grpc_port, server_memory_limit=server_memory_limit))
            self.url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        if full and served and serve_every > 1:  # the server at its own rate, the file with every row
            groups = [(full, 1), (served, serve_every)]
        else:
            groups = [(full + served, serve_every if served and not full else 1)]
        for sinks, k in groups:
            rec = rr.RecordingStream("clutch_damper_ros", recording_id=str(uuid.uuid4()))
            rec.set_sinks(*sinks)
            rec.send_recording_name(recording_name if k == 1 else f"{recording_name} (every {k}th tick)")
            rec.send_blueprint(blueprint(self.roots, live, comparisons,
                                         {root: layout.chains[1:] for root, layout in self.layouts.items()}))
            self.streams.append((rec, k))
            for root in self.roots:
                self._static(rec, root)

    @property
    def rec(self):
        """The first stream (None when off)."""
        return self.streams[0][0] if self.streams else None

    @property
    def enabled(self) -> bool:
        return bool(self.streams)

    def _static(self, rec, root: str) -> None:
        rr, J = self.rr, self.elements[root]
        p = lambda name: _path(root, name)  # noqa: E731
        rec.log(p("torque"), rr.SeriesLines(
            names=["damper torque, pump side [N·m]", "damper torque, turbine side [N·m]", "engine torque applied [N·m]"],
            colors=[(214, 39, 40), (31, 119, 180), (127, 127, 127)]), static=True)
        rec.log(p("speeds"), rr.SeriesLines(names=[f"{name}{' x G' if k >= 3 else ''} [rpm]"
                                                    for k, name in enumerate(BODY_NAMES)], colors=_SPEED_COLOURS),
                static=True)
        series = {
            "vehicle/speed": ("vehicle speed [km/h]", (44, 160, 44)),
            "status/gear": ("gear [-]", (148, 103, 189)),
            "status/command_age": ("command age [s]", (255, 127, 14)),
            "status/rejected_inputs": ("rejected inputs [count]", (214, 39, 40)),
            "status/real_time_factor": ("real-time factor achieved [-]", (44, 160, 44)),
        }
        for entity, (label, colour) in series.items():
            rec.log(p(entity), rr.SeriesLines(names=[label], colors=[colour]), static=True)
        rec.log(p("clutch"), rr.SeriesLines(names=["clutch slip, crank - disc [rpm]", "clutch torque [N·m]"],
                                            colors=[(148, 103, 189), (140, 86, 75)]), static=True)
        if J == 0:
            return
        shades = [tuple(int(c) for c in (40 + 200 * i / max(J - 1, 1), 80, 240 - 200 * i / max(J - 1, 1)))
                  for i in range(J)]
        names = self.layouts[root].names
        rec.log(p("elements/displacement"), rr.SeriesLines(names=[f"{name} x [mm]" for name in names],
                                                         colors=shades), static=True)
        rec.log(p("elements/normal_force"), rr.SeriesLines(names=[f"{name} N [N]" for name in names],
                                                         colors=shades), static=True)

    def _indexes(self, sim_time_s: np.ndarray, wall_time_ns: np.ndarray | None):
        rr = self.rr
        idx = [rr.TimeColumn("sim_time", duration=sim_time_s)]
        if wall_time_ns is not None:
            idx.append(rr.TimeColumn("wall_time", timestamp=wall_time_ns.astype("datetime64[ns]")))
        return idx

    def log(self, frames: Frames, root: str = "") -> None:
        for rec, every in self.streams:
            self._send(rec, frames.every(every), root)

    def _send(self, rec, frames: Frames, root: str) -> None:
        if len(frames) == 0:
            return
        rr, J = self.rr, frames.element_x_m.shape[1]
        p = lambda name: _path(root, name)  # noqa: E731
        n = len(frames)
        idx = self._indexes(frames.sim_time_s, frames.wall_time_ns)
        # one entity per plot, its series side by side: fewer, larger batches
        torques = np.column_stack([frames.torque_pump_nm, frames.torque_turbine_nm, frames.engine_torque_nm])
        rec.send_columns(p("torque"), indexes=idx, columns=rr.Scalars.columns(scalars=torques))
        rec.send_columns(p("speeds"), indexes=idx,
                         columns=rr.Scalars.columns(scalars=engine_side_rpm(frames.speeds_rad_per_s, frames.overall_ratio)))
        rec.send_columns(p("vehicle/speed"), indexes=idx, columns=rr.Scalars.columns(
            scalars=m_per_s_to_kmh(frames.speeds_rad_per_s[:, 5] * frames.scales.tyre_radius_m)))
        if frames.clutch is not None:
            rec.send_columns(p("clutch"), indexes=idx, columns=rr.Scalars.columns(
                scalars=np.column_stack([frames.clutch[:, 0] * RPM_PER_RAD_S, frames.clutch[:, 1]])))
        rec.send_columns(p("hysteresis/loop"), indexes=idx, columns=rr.Points2D.columns(
            positions=np.column_stack([frames.windup_rad * frames.scales.torsional_rate_nm_per_rad,
                                       frames.torque_pump_nm]), radii=np.full(n, 0.5)))
        if J == 0:  # the conventional model has no coil elements
            return
        x_mm = frames.element_x_m * 1e3
        rec.send_columns(p("elements/displacement"), indexes=idx, columns=rr.Scalars.columns(scalars=x_mm))
        rec.send_columns(p("elements/normal_force"), indexes=idx,
                         columns=rr.Scalars.columns(scalars=frames.element_normal_n))
        # the "now" views: a snapshot every `snapshot_every` rows is plenty for a display
        rows = slice(None, None, self.snapshot_every)
        m = len(frames.sim_time_s[rows])
        idx = self._indexes(frames.sim_time_s[rows], None if frames.wall_time_ns is None else frames.wall_time_ns[rows])
        layout = self.layouts.get(root)
        if layout is None or layout.total != J:
            layout = CoilLayout.single(J)
        start = 0
        for k, (chain, count) in enumerate(zip(layout.chains, layout.counts)):
            cols = slice(start, start + count)
            start += count
            along = np.tile(np.array(layout.places[cols]), m)
            lengths = [count] * m
            entity = "spring" if k == 0 else f"spring/{chain}"
            rec.send_columns(p(f"{entity}/displacement"), indexes=idx, columns=rr.Points2D.columns(
                positions=np.column_stack([along, x_mm[rows, cols].ravel()]),
                radii=np.full(along.size, 0.6 if k == 0 else 0.35)).partition(lengths))
            normal = frames.element_normal_n[rows, cols].ravel()
            colours = np.where((normal >= 0.0)[:, None], np.array(OUTER), np.array(INNER)).astype(np.uint8)
            rec.send_columns(p(f"{entity}/normal_force"), indexes=idx, columns=rr.Points2D.columns(
                positions=np.column_stack([along, normal]), colors=colours).partition(lengths))

    def log_compared(self, entity: str, sim_time_s: np.ndarray, series: dict[str, np.ndarray]) -> None:
        """Several runs' values of one quantity on the same axes (``series``: label -> values at
        ``sim_time_s``), under one of the ``comparisons`` entities given at construction."""
        rr = self.rr
        colours = [(127, 127, 127), (214, 39, 40), (31, 119, 180), (44, 160, 44)]
        for rec, _ in self.streams:
            rec.log(f"/{entity}", rr.SeriesLines(names=list(series), colors=colours[:len(series)]), static=True)
            rec.send_columns(f"/{entity}", indexes=self._indexes(sim_time_s, None),
                             columns=rr.Scalars.columns(scalars=np.column_stack(list(series.values()))))

    def log_status(self, status: StatusFrames, root: str = "") -> None:
        if status.sim_time_s.size == 0:
            return
        rr = self.rr
        idx = self._indexes(status.sim_time_s, status.wall_time_ns)
        for rec, _ in self.streams:
            for entity, values in (("status/gear", status.gear), ("status/command_age", status.command_age_s),
                                   ("status/rejected_inputs", status.rejected_inputs),
                                   ("status/real_time_factor", status.real_time_factor)):
                rec.send_columns(_path(root, entity), indexes=idx,
                                 columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))

    def event(self, sim_time_s: float, text: str, level: str = "WARN", root: str = "") -> None:
        """A reset, a rejected input, a recording error: a line in the text log."""
        for rec, _ in self.streams:
            rec.set_time("sim_time", duration=sim_time_s)
            rec.log(_path(root, "events"), self.rr.TextLog(text, level=level))

    def close(self) -> None:
        for rec, _ in self.streams:
            rec.flush()
            rec.disconnect()
        self.streams = []


# --- the same view from a diagnostics message or a recorded bag ------------------------------
def status_from_diagnostics(values: dict[str, str]) -> tuple[float, float, float, float, float]:
    """(simulated time [s], gear, command age [s], rejected inputs, achieved real-time factor)
    from the node's /diagnostics key-values (NaN where a value is absent)."""
    def number(text: str | None) -> float:
        try:
            return float(text) if text is not None else math.nan
        except ValueError:
            return math.nan

    gear = values.get("gear", "")
    gear_value = number(gear.rsplit(" ", 1)[-1]) if gear.startswith("shifting to") else number(gear)
    ages = [number(v) for k, v in values.items() if k.startswith("command age")]
    ages = [a for a in ages if not math.isnan(a)]
    rejected = sum(number(v) for k, v in values.items() if k.startswith("rejected "))
    return (number(values.get("simulated time [s]")), gear_value, max(ages) if ages else math.nan, rejected,
            number(values.get("real-time factor achieved")))


def frames_from_bag(folder) -> tuple[Frames, StatusFrames, list[tuple[float, str]], int]:
    """The view's columns from a recorded bag (a node's or an offline one): frames, status,
    events (sim time, text) and the coils' layout (0 without coils)."""
    from ..recording import cdr
    from ..recording.bag import read_bag
    from ..recording.recorder import recorded_run, topic_keys

    _, params = recorded_run(folder)
    keys = topic_keys(folder)
    torque, turbine, elements, powertrain, status, events, ratios, clutch = [], [], [], [], [], [], [], []
    ratio = initial_overall_ratio(params)  # then the gear each tick was given (a shift shows at its request)
    last_time = 0.0
    for m in read_bag(folder):
        key = keys.get(m.topic)
        if key == "torque":
            t, _, _, z = cdr.decode_wrench_stamped(m.data)
            torque.append((t * 1e-9, z[2]))
            last_time = t * 1e-9
        elif key == "torque_turbine":
            turbine.append(cdr.decode_wrench_stamped(m.data)[3][2])
        elif key == "elements":
            _, _, _, x, _, normal = cdr.decode_joint_state(m.data)
            elements.append((x, normal))
        elif key == "powertrain":
            _, _, _, q, w, effort = cdr.decode_joint_state(m.data)
            powertrain.append((q[0] - q[1], w[:6], effort[0]))  # the six inertias (a clutch joint may follow)
            if w.size > 6:
                clutch.append((w[6], effort[6]))
            ratios.append(ratio)
        elif key == "applied":
            _, _, names, values, _, _ = cdr.decode_joint_state(m.data)
            gear = dict(zip(names, values)).get("gear_cmd")
            if gear is not None:
                ratio = params.overall_ratio(int(gear))
        elif key == "diagnostics":
            _, statuses = cdr.decode_diagnostic_array(m.data)
            status += [status_from_diagnostics(dict(st.values)) for st in statuses]
        elif key == "rejected":
            st = cdr.decode_diagnostic_status(m.data)
            events.append((last_time, f"rejected {st.name}: {st.message}"))
        elif key == "events":
            events.append((last_time, cdr.decode_string(m.data).split("\n", 1)[0]))
    n = min(len(torque), len(turbine), len(elements), len(powertrain))
    J = params.state_elements
    frames = Frames(
        np.array([t for t, _ in torque[:n]]), np.array([z for _, z in torque[:n]]), np.array(turbine[:n]),
        np.array([e for _, _, e in powertrain[:n]]), np.array([w for _, w, _ in powertrain[:n]]).reshape(n, 6),
        np.array([x for x, _ in elements[:n]]).reshape(n, J), np.array([nf for _, nf in elements[:n]]).reshape(n, J),
        np.array([d for d, _, _ in powertrain[:n]]), np.array(ratios[:n]), ViewScales.of(params),
        clutch=np.array(clutch[:n]).reshape(n, 2) if len(clutch) >= n > 0 else None)
    rows = [r for r in status if not math.isnan(r[0])]
    st = StatusFrames(*(np.array([r[k] for r in rows]) for k in range(5)))
    return frames, st, events, CoilLayout.of(params) if J else 0


class ViewWorker:
    """Sends to a `RerunView` from its own thread, so that a live source (the node's simulation
    thread) only hands over a batch and goes on; ``log``, ``log_status`` and ``event`` queue."""

    def __init__(self, view: RerunView):
        import collections
        import threading

        self.view = view
        self._queue: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._loop, name="clutch_damper_rerun", daemon=True)
        self._thread.start()

    def __getattr__(self, name):  # mode, url, rrd_path, ...
        return getattr(self.view, name)

    def log(self, frames: Frames, root: str = "") -> None:
        self._queue.append((self.view.log, (frames, root)))
        self._wake.set()

    def log_status(self, status: StatusFrames, root: str = "") -> None:
        self._queue.append((self.view.log_status, (status, root)))
        self._wake.set()

    def event(self, sim_time_s: float, text: str, level: str = "WARN", root: str = "") -> None:
        self._queue.append((self.view.event, (sim_time_s, text, level, root)))
        self._wake.set()

    def _loop(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            while self._queue:
                call, args = self._queue.popleft()
                call(*args)
            if self._stop:
                return

    def close(self) -> None:
        """Send what is queued, then close the view."""
        self._stop = True
        self._wake.set()
        self._thread.join(timeout=30.0)
        self.view.close()
