"""The damper node: the model core live over ROS 2, for other nodes to drive (issue 3).

Wiring only: publishers, subscriptions, services and timers are made here; the simulation runs
on its own thread, paced by the steady clock (time.monotonic), never by the ROS clock this node
publishes.  Commands go through `commands.CommandGate`; messages are built in `messages`.

Topics (relative, so namespaces and remapping work):
  in   engine_torque_cmd (std_msgs/Float64, N*m), resistance_torque_cmd (Float64, N*m at the
       wheels), gear_cmd (std_msgs/Int32: 0 neutral, 1..N, -1 reverse), clutch_cmd (Float64,
       engagement 0 open ... 1 closed), pedal_cmd (Float64, 0 ... 1 of full load, in place of
       the torque), powertrain_cmd (sensor_msgs/JointState: several of these at once, stamped
       with the state answered)
  out  damper/torque (WrenchStamped, torque.z = pump side), damper/torque_turbine_side
       (WrenchStamped, torque.z = turbine side), damper/elements and powertrain/joint_states
       (JointState), /clock (when real_time_factor is 0 or in lockstep), /diagnostics (1 Hz)
Services: ~/reset (std_srvs/Trigger), ~/pause (std_srvs/SetBool).
Lockstep (doc/closed-loop.md): after each period of lockstep_period_ticks the
simulation thread waits for one command, which releases the next period.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
from pathlib import Path
import time
from collections import Counter

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int32
from std_srvs.srv import SetBool, Trigger

from ..runs.live import LiveRun, TickInputs, steps_per_tick
from ..model.nested_springs import CoilLayout
from ..model.parameters import NODE_NAME, SCHEMA, ParameterError, Parameters, load_parameters, schema_for
from ..recording import cdr
from ..recording.bag import BagError
from ..recording.recorder import DIVERGENCE_EVENT, Recorder, RecordSettings, TickEncoder, default_bag_name
from ..units import rad_per_s_to_rpm
from ..visual.rerun_view import (FrameBuffer, RerunError, RerunView, StatusFrames, ViewScales, ViewWorker,
                                 status_from_diagnostics)
from .commands import CommandGate, LockstepQueue, Release
from .descriptors import descriptors
from .pacing import PacedLoop
from .timing import TimingHistogram

OUTPUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# keys that change the state layout, the step or the recording: refused at run time
RESTART_KEYS = {"damper.model", "arc_spring.elements", "arc_spring.springs", "driveline.stages", "integrator.time_step_s", "publish_rate_hz", "scenario", "profile.path",
                "shift_time_s", "realtime_priority", "lockstep", "lockstep_period_ticks", "rerun", "rerun_grpc_port",
                "rerun_live_rate_hz", "rerun_server_memory_limit", *(k for k in SCHEMA if k.startswith("record."))}


class DamperNode(PacedLoop, Node):
    def __init__(self, defaults: Parameters | None = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        defaults = defaults or load_parameters()
        self.params = self._declare_and_validate(defaults)
        steps_per_tick(self.params)  # ParameterError now, not in the thread
        self.gate = CommandGate(self.params["max_engine_torque_nm"], self.params["max_resistance_torque_nm"],
                                self.params["command_timeout_s"], self.params["stale_command_policy"],
                                self.params.overall_ratio, self.params["max_command_rate_hz"])
        self.sim_lock = threading.Lock()
        self.paused = threading.Event()
        self.finished = threading.Event()
        self.reset_requested = threading.Event()
        self.stats = Counter()
        self._over_budget_now = 0  # ticks over their compute budget since the last diagnostics
        self.live = LiveRun(self.params)
        self.encoder = TickEncoder(self.live.coil_names, self.live.clutch is not None, self.live.body_names)
        self.tick_ns = int(round(1e9 / self.params["publish_rate_hz"]))
        self.bag_time_ns = 0  # simulated time since start, across resets: the recording's clock
        self._pending_event: str | None = None
        self._achieved = (time.monotonic(), 0.0)
        # lockstep (doc/closed-loop.md): each accepted command releases one period of ticks
        self.lockstep = self.params["lockstep"]
        self.releases = LockstepQueue()
        self._awaited_ns = 0  # stamp of the state the node waits at
        self._waiting_since: float | None = None  # steady clock, while it waits
        self._offered_to: tuple[int, ...] = ()  # subscribers of each output topic when the awaited state was published
        self._timeout_warned = False
        self._lockstep_time = {"waiting": 0.0, "ticking": 0.0, "periods": 0}  # where a round trip goes [s]

        self.pub_torque = self.create_publisher(WrenchStamped, "damper/torque", OUTPUT_QOS)
        self.pub_torque_turbine = self.create_publisher(WrenchStamped, "damper/torque_turbine_side", OUTPUT_QOS)
        self.pub_elements = self.create_publisher(JointState, "damper/elements", OUTPUT_QOS)
        self.pub_powertrain = self.create_publisher(JointState, "powertrain/joint_states", OUTPUT_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", OUTPUT_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        subs = [self.create_subscription(Float64, "engine_torque_cmd", self._on_engine_torque, COMMAND_QOS, raw=True),
                self.create_subscription(Float64, "resistance_torque_cmd", self._on_resistance_torque, COMMAND_QOS,
                                         raw=True),
                self.create_subscription(Int32, "gear_cmd", self._on_gear, COMMAND_QOS, raw=True),
                self.create_subscription(JointState, "powertrain_cmd", self._on_powertrain_cmd, COMMAND_QOS, raw=True),
                self.create_subscription(Float64, "clutch_cmd", self._on_clutch, COMMAND_QOS, raw=True),
                self.create_subscription(Float64, "pedal_cmd", self._on_pedal, COMMAND_QOS, raw=True)]
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_timer(1.0, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.get_parameter("start_paused").value:
            self.paused.set()
        self._record_error: str | None = None
        self.recorder = self._start_recorder(subs)
        self.view, self.frames = self._start_view()
        self._events_shown = (0.0, 0)  # (second, count): at most 10 text events a second in the view
        # timing as the node sees it: engine-torque command arrival -> first damper torque published
        # with it, and how late each tick starts against the steady clock (both in s)
        self._arrival: float | None = None
        self._measured_arrival: float | None = None
        self.latencies = TimingHistogram()
        self.lateness = TimingHistogram()
        self.thread = threading.Thread(target=self._run, name="clutch_damper_simulation", daemon=True)

    # --- parameters --------------------------------------------------------------------------
    def _declare_and_validate(self, defaults: Parameters) -> Parameters:
        def declare(keys: dict) -> None:
            described = descriptors(keys, read_only=RESTART_KEYS)
            for key in keys:
                value = defaults.values.get(key)  # a stage the defaults lack: the file must give it
                try:
                    if value is None:
                        self.declare_parameter(key, descriptor=described[key])
                    else:
                        self.declare_parameter(key, list(value) if isinstance(value, tuple) else value, described[key])
                except InvalidParameterValueException as exc:  # outside the schema's range, at start
                    raise ParameterError(f"ROS parameters of {self.get_fully_qualified_name()}: {key} "
                                         f"{keys[key].requirement} ({exc})") from None

        declare(SCHEMA)
        # the stages (model/stages.py): the list gives each stage's kind key, the kind its values;
        # the nested springs (model/nested_springs.py): the list gives each one's keys
        raw = {key: self.get_parameter(key).value for key in ("driveline.stages", "arc_spring.springs")}
        kinds = {key: spec for key, spec in schema_for(raw).items() if key not in SCHEMA}
        declare(kinds)
        raw.update({key: self.get_parameter(key).value for key in kinds})
        self.schema = schema_for(raw)
        self.restart_keys = RESTART_KEYS | set(kinds)  # another kind: another layout
        declare({key: spec for key, spec in self.schema.items() if key not in SCHEMA and key not in kinds})
        self.declare_parameter("start_paused", False, ParameterDescriptor(
            description="true: the node starts paused (the pause service resumes it)", read_only=True))
        values = {key: self.get_parameter(key).value for key in self.schema}
        origin = f"ROS parameters of {self.get_fully_qualified_name()}"
        checked = defaults.with_overrides(values, origin=origin)
        return Parameters(checked.values, origin)

    def _on_set_parameters(self, changes) -> SetParametersResult:
        try:
            updates = {c.name: c.value for c in changes if c.name in self.schema}
            blocked = sorted(set(updates) & self.restart_keys)
            if blocked:
                return SetParametersResult(successful=False, reason=f"{', '.join(blocked)}: needs a restart of the node")
            new = self.params.with_overrides(updates)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self.sim_lock:  # applied at the next step boundary
            self.params = new
            self.live.apply_parameters(new)
            self._pending_event = "parameters\n" + new.as_ros_yaml()
            self.gate.max_engine_torque_nm = new["max_engine_torque_nm"]
            self.gate.max_resistance_torque_nm = new["max_resistance_torque_nm"]
            self.gate.timeout_s = new["command_timeout_s"]
            self.gate.stale_policy = new["stale_command_policy"]
            self.gate.max_rate_hz = new["max_command_rate_hz"]
        return SetParametersResult(successful=True)

    # --- recording ---------------------------------------------------------------------------
    def _start_recorder(self, subscriptions) -> Recorder | None:
        if not self.params["record.enabled"]:
            return None
        names = {"torque": self.pub_torque.topic_name, "torque_turbine": self.pub_torque_turbine.topic_name,
                 "elements": self.pub_elements.topic_name, "powertrain": self.pub_powertrain.topic_name,
                 "clock": self.pub_clock.topic_name, "diagnostics": self.pub_diagnostics.topic_name,
                 "engine_torque_cmd": subscriptions[0].topic_name,
                 "resistance_torque_cmd": subscriptions[1].topic_name, "gear_cmd": subscriptions[2].topic_name,
                 "powertrain_cmd": subscriptions[3].topic_name, "clutch_cmd": subscriptions[4].topic_name,
                 "pedal_cmd": subscriptions[5].topic_name}
        base = self.get_fully_qualified_name()
        names.update({"rejected": f"{base}/rejected_commands", "applied": f"{base}/applied_inputs",
                      "events": f"{base}/events"})
        try:
            recorder = Recorder(RecordSettings.from_parameters(self.params), self.params, source="damper_node",
                                topic_names=names, log_error=lambda m: self.get_logger().error(m))
        except BagError as exc:
            self.get_logger().error(f"recording not started: {exc}; the simulation goes on")
            self.stats["recording errors"] += 1
            self._record_error = str(exc)
            return None
        self.get_logger().info(f"recording to {recorder.folder}")
        return recorder

    # --- the Rerun view ----------------------------------------------------------------------
    def _start_view(self) -> tuple[ViewWorker | None, FrameBuffer | None]:
        mode = self.params["rerun"]
        if mode == "off":
            return None, None
        if self.recorder is not None:  # beside the bag
            rrd = self.recorder.folder.with_name(self.recorder.folder.name + ".rrd")
        else:
            rrd = Path(self.params["record.path"]) / (default_bag_name() + ".rrd")
        try:
            serve_every = max(1, round(self.params["publish_rate_hz"] / self.params["rerun_live_rate_hz"]))
            view = RerunView(mode, CoilLayout.of(self.params), rrd, self.params["rerun_grpc_port"],
                             recording_name=f"{self.get_fully_qualified_name()} live", live=True,
                             server_memory_limit=self.params["rerun_server_memory_limit"], serve_every=serve_every)
        except (RerunError, OSError) as exc:
            self.get_logger().error(f"rerun view not started: {exc}; the simulation goes on")
            return None, None
        where = [str(rrd)] if "save" in mode else []
        where += [view.url] if view.url else []
        self.get_logger().info(f"rerun view ({mode}): {', '.join(where) or 'viewer spawned'}")
        # its own thread: a batch takes ~2.6 ms to send, the simulation thread only hands it over
        # a batch every 100 rows the viewer is sent: its cost goes with the messages, not the rows
        return ViewWorker(view), FrameBuffer(self.live.sim.elements, ViewScales.of(self.params), rows=100 * serve_every)

    def _flush_view(self) -> None:
        frames = self.frames.take()
        if frames is not None:
            self.view.log(frames)

    def _view_event(self, text: str) -> None:
        second, count = self._events_shown
        now = time.monotonic()
        if now - second >= 1.0:
            second, count = now, 0
        if count < 10:
            self.view.event(self.live.sim.time_s, text)
        self._events_shown = (second, count + 1)

    # --- the simulation ----------------------------------------------------------------------
    def _tick(self, inputs: TickInputs | None = None) -> None:
        """One tick: ``inputs`` in lockstep, else the scenario's or the input gate's."""
        now = time.monotonic()
        rec = self.recorder
        with self.sim_lock:
            live = self.live
            if inputs is None and live.scenario is not None:
                inputs = live.scenario_inputs()
            elif inputs is None:
                inputs = TickInputs(*self.gate.snapshot(now))
            if rec is not None:
                if self._pending_event is not None:
                    rec.event(self.bag_time_ns, self._pending_event)
                rec.applied(self.bag_time_ns, live.time_ns, inputs)
            self._pending_event = None
            trouble = live.tick(inputs)
            self.bag_time_ns += self.tick_ns
            budget = self._tick_budget_s()
            if budget is not None and live.last_tick_compute_s > budget:
                self.stats["ticks over their compute budget"] += 1
                self._over_budget_now += 1
            if trouble is not None:
                self.stats["integrator divergences (reset)"] += 1
                self.get_logger().error(f"{trouble}; reset to the configured initial state")
                if self.view is not None:
                    self._flush_view()
                    self._view_event(f"{trouble}; reset")
                if rec is not None:
                    rec.event(self.bag_time_ns, DIVERGENCE_EVENT)
                return
            self._publish_outputs(now, record=True)
        self.stats["ticks"] += 1

    def _tick_budget_s(self) -> float | None:
        """Wall time a tick may compute for when paced (its period over the real-time factor);
        None when the node runs as fast as it can or in lockstep."""
        rtf = self.params["real_time_factor"]
        if self.lockstep or rtf <= 0.0:
            return None
        return self.params["tick_budget_fraction"] * self.tick_ns * 1e-9 / rtf

    def _publish_outputs(self, now: float, record: bool, topics: tuple[bool, ...] | None = None) -> None:
        """Publish the state after the last tick (caller holds sim_lock); record it if ``record``.
        ``topics``: only these of (torque, torque_turbine, elements, powertrain, clock), for a
        state offered again in lockstep."""
        live = self.live
        if topics is not None:
            element_states, body_states = live.element_states(), live.body_states()
            parts = self.encoder.rest(live, element_states, body_states)
            messages = (self.encoder.damper_torque(live), parts[0], parts[1], parts[2], parts[3])
            publishers = (self.pub_torque, self.pub_torque_turbine, self.pub_elements, self.pub_powertrain,
                          self.pub_clock)
            for wanted, publisher, data in zip(topics, publishers, messages):
                if wanted:
                    publisher.publish(data)
            return
        rec = self.recorder if record else None
        torque_bytes = self.encoder.damper_torque(live)
        turbine = elements = powertrain = clock = None
        with_clock = self.lockstep or self.params["real_time_factor"] == 0.0
        try:
            self.pub_torque.publish(torque_bytes)
            arrival = self._arrival
            if arrival is not None and arrival <= now and arrival != self._measured_arrival and live.scenario is None:
                self.latencies.add(time.monotonic() - arrival)
                self._measured_arrival = arrival
            element_states, body_states = live.element_states(), live.body_states()
            turbine, elements, powertrain, clock = self.encoder.rest(live, element_states, body_states)
            self.pub_powertrain.publish(powertrain)  # next: what a controller answers, so its work overlaps the rest
            self.pub_torque_turbine.publish(turbine)
            self.pub_elements.publish(elements)
            if with_clock:
                self.pub_clock.publish(clock)
        finally:
            # recorded after publishing (a controller's answer overlaps it), and also when SIGINT or
            # SIGTERM shut the context down between two publishes (the tick then ends, pacing.py):
            # a message a subscriber got is in the bag (test_node's live torque step)
            if rec is not None:
                wall = time.time_ns()
                t = self.bag_time_ns
                rec.put("torque", t, torque_bytes, wall)
                if turbine is not None:
                    rec.put("torque_turbine", t, turbine, wall)
                    rec.put("elements", t, elements, wall)
                    rec.put("powertrain", t, powertrain, wall)
                    if with_clock:
                        rec.put("clock", t, clock, wall)
        if self.frames is not None and record:
            x, _, normal = element_states
            q, w, _ = body_states
            if self.frames.add(live.time_ns * 1e-9, time.time_ns(), live.damper_torque_pump_side_nm,
                               live.damper_torque_turbine_side_nm, live.applied_engine_torque_nm, q[0] - q[1],
                               live.overall_ratio, w, x, normal, live.clutch_state()[1:] if live.clutch is not None else None):
                self._flush_view()

    # --- callbacks ---------------------------------------------------------------------------
    def _command(self, key: str, data: bytes, value, note: str | None) -> None:
        if note and note != "flood":
            self.get_logger().warn(note, throttle_duration_sec=1.0)
            if self.view is not None:
                self._view_event(note)
        rec = self.recorder
        if rec is not None:
            rec.command(key, self.bag_time_ns, time.time_ns(), data, note, value)

    def _release(self, arrival: float, answers_ns: int | None) -> str | None:
        """In lockstep: the inputs as the gate now holds them release one period."""
        torque, resistance, gear, clutch, pedal = self.gate.snapshot(arrival)
        if self.releases.put(Release(torque, resistance, gear, answers_ns, clutch, pedal)):
            return None
        self.gate.rejected["lockstep: queue full"] += 1
        return f"lockstep: {self.releases.capacity} commands already wait to release periods; dropped"

    def _on_engine_torque(self, data: bytes) -> None:
        arrival = time.monotonic()
        value = cdr.decode_float64(data)
        note = self.gate.engine_torque(value, arrival, flood_check=not self.lockstep)
        if note is None or "clamped" in note:
            self._arrival = arrival
            if self.lockstep:
                note = self._release(arrival, None) or note
        self._command("engine_torque_cmd", data, value, note)

    def _on_powertrain_cmd(self, data: bytes) -> None:
        arrival = time.monotonic()
        stamp, _, names, position, _, _ = cdr.decode_joint_state(data)
        notes = self.gate.combined(names, position, arrival, flood_check=not self.lockstep)
        if not (notes and notes[0].endswith("refused")) and "flood" not in notes:
            self._arrival = arrival
            if self.lockstep:
                notes.append(self._release(arrival, stamp))
        notes = [n for n in notes if n]
        self._command("powertrain_cmd", data, dict(zip(names, position.tolist())), "; ".join(notes) or None)

    def _on_resistance_torque(self, data: bytes) -> None:
        value = cdr.decode_float64(data)
        self._command("resistance_torque_cmd", data, value,
                      self.gate.resistance_torque(value, time.monotonic(), flood_check=not self.lockstep))

    def _on_gear(self, data: bytes) -> None:
        value = cdr.decode_int32(data)
        self._command("gear_cmd", data, value, self.gate.gear_command(value, time.monotonic()))

    def _on_clutch(self, data: bytes) -> None:
        value = cdr.decode_float64(data)
        self._command("clutch_cmd", data, value, self.gate.clutch_command(value, time.monotonic()))

    def _on_pedal(self, data: bytes) -> None:
        value = cdr.decode_float64(data)
        self._command("pedal_cmd", data, value, self.gate.pedal_command(value, time.monotonic()))

    def _on_reset(self, request, response):
        self.reset_requested.set()
        response.success = True
        response.message = "reset to the configured initial state at the next step boundary"
        return response

    def _on_pause(self, request, response):
        if request.data:
            self.paused.set()
        else:
            self.paused.clear()
        sim_time = self.live.sim.time_s  # the last tick's end; one under way now is still published
        response.success = True
        response.message = (f"paused at t = {sim_time:.6f} s (a tick under way is still published)" if request.data
                            else f"running from t = {sim_time:.6f} s")
        return response

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        with self.sim_lock:
            sim = self.live.sim
            sim_time = sim.time_s
            statistics = sim.statistics()
            solves = statistics["mean_solves_per_step"]
            substeps = (f"last {self.live.last_tick_substeps}, worst {self.live.worst_tick_substeps} "
                        f"({1e3 * self.live.worst_tick_substeps_compute_s:.3f} ms)")
            smallest = statistics["smallest_step_s"]
            over_budget, self._over_budget_now = self._over_budget_now, 0
            shift = self.live.shift
            gear = sim.gear if not shift.shifting else f"shifting to {shift.target}"
            engine = self.live.engine  # model/engine.py, when the engine gives its own torque
            clutch = self.live.clutch  # model/clutch.py
            crank = clutch.engine_speed if clutch is not None else float(sim.v[0])
            engine_values = {} if engine is None else {
                "engine state": engine.state, "engine speed [rpm]": f"{rad_per_s_to_rpm(crank):.1f}",
                "engine starts": len(engine.log.starts), "engine stalls": len(engine.log.stalls),
                "engine demand clamped by full load [ticks]": engine.log.clamped_ticks}
            if clutch is not None:
                engine_values.update({
                    "clutch": "locked" if clutch.locked else "slipping",
                    "clutch engagement": f"{clutch.engagement:.3f}",
                    "clutch slip speed [rpm]": f"{rad_per_s_to_rpm(clutch.slip_speed):.2f}",
                    "clutch torque [N*m]": f"{clutch.torque_nm:.2f}",
                    "clutch energy [kJ]": f"{1e-3 * clutch.heat_j:.4f}",
                    "clutch locks": len(clutch.log.locks), "clutch unlocks": len(clutch.log.unlocks)})
            stalled = engine is not None and engine.state == "stalled"
        last_wall, last_sim = self._achieved
        self._achieved = (now, sim_time)
        achieved = (sim_time - last_sim) / (now - last_wall) if now > last_wall else 0.0
        stale = [] if self.lockstep else self.gate.stale(now)  # lockstep holds each command for its period by design
        waiting = self._waiting_since is not None and now - self._waiting_since > self.params["lockstep_timeout_s"]
        rec = self.recorder
        record_error = rec.error if rec is not None else self._record_error
        values = {
            "simulated time [s]": f"{sim_time:.6f}",
            "real-time factor achieved": f"{achieved:.4f}",
            "real-time factor requested": self.params["real_time_factor"],
            "paused": self.paused.is_set(),
            "solves per step": f"{solves:.3f}",
            "substeps per tick": substeps,
            "smallest substep [s]": f"{smallest:.3e}",
            "ticks over budget since the last report": over_budget,
            "gear": gear,
            **engine_values,
            **{k: v for k, v in self.stats.items()},
            **{f"rejected {reason}": count for reason, count in self.gate.rejected.items()},
            **{f"command age {name} [s]": ("never received" if age is None else f"{age:.3f}")
               for name, age in self.gate.ages(now).items()},
            "stale commands": ", ".join(stale) or "none",
            **({"lockstep per period: waiting for the command [ms]":
                f"{1e3 * self._lockstep_time['waiting'] / max(1, self._lockstep_time['periods']):.4f}",
                "lockstep per period: ticks, publishing included [ms]":
                f"{1e3 * self._lockstep_time['ticking'] / max(1, self._lockstep_time['periods']):.4f}"}
               if self.lockstep else {}),
            **({"lockstep": (self._waiting_text(now) if waiting else
                             f"period {self.params['lockstep_period_ticks']} ticks, waits at t = {self._awaited_ns * 1e-9:.6f} s")}
               if self.lockstep else {}),
            **self.latencies.summary("command latency in node"),
            **self.lateness.summary("tick start lateness"),
            "recording": (f"stopped: {record_error}" if record_error else
                          f"{rec.folder} ({rec.written} messages written)" if rec is not None else "off"),
        }
        trouble = (stale or waiting or self.stats.get("integrator divergences (reset)") or self.gate.rejected
                   or over_budget or stalled)
        level = 2 if record_error else (1 if trouble else 0)
        message = ("recording stopped" if record_error else self._waiting_text(now) if waiting
                   else "stale: " + ", ".join(stale) if stale else "inputs rejected" if self.gate.rejected
                   else f"{over_budget} ticks needed more than their compute budget" if over_budget
                   else "engine stalled" if stalled else "running")
        status = cdr.Status(level, "clutch_damper: simulation", message, "clutch_damper_ros",
                            tuple((k, str(v)) for k, v in values.items()))
        data = cdr.encode_diagnostic_array(time.time_ns(), [status])
        if self.view is not None:
            t, gear_value, age, rejected, _ = status_from_diagnostics(dict(status.values))
            self.view.log_status(StatusFrames(np.array([t]), np.array([gear_value]), np.array([age]),
                                              np.array([rejected]), np.array([achieved]),
                                              np.array([time.time_ns()], dtype=np.int64)))
        self.pub_diagnostics.publish(data)
        if rec is not None:
            rec.put("diagnostics", self.bag_time_ns, data, time.time_ns())

    def close(self) -> None:
        """Stop the simulation thread and close the bag (summary, metadata.yaml)."""
        self.finished.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        if self.view is not None:
            with self.sim_lock:
                self._flush_view()
                self.view.close()
            if self.view.rrd_path is not None and "save" in self.view.mode:
                print(f"[INFO] [{NODE_NAME}]: rerun view saved: {self.view.rrd_path}", file=sys.stderr, flush=True)
        if self.recorder is not None:
            self.recorder.close()
            note = (f"bag written: {self.recorder.folder}" if self.recorder.error is None
                    else f"bag kept as far as it got: {self.recorder.folder} ({self.recorder.error})")
            if self.context.ok():
                self.get_logger().info(note)
            else:  # after SIGINT/SIGTERM the context is gone: rosout cannot take it
                print(f"[INFO] [{NODE_NAME}]: {note}", file=sys.stderr, flush=True)


def _executor():
    """rclpy's EventsExecutor where it exists (Jazzy's rclpy 7.1 has it, experimental): it costs a
    fraction of SingleThreadedExecutor's per callback, which is most of a lockstep round trip."""
    if os.environ.get("CLUTCH_DAMPER_EXECUTOR", "events") == "events":
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    return SingleThreadedExecutor()


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = executor = None
    try:
        try:
            node = DamperNode()
        except ParameterError as exc:
            rclpy.logging.get_logger(NODE_NAME).error(str(exc))
            return 2
        gc.collect()
        gc.freeze()  # what start-up made is never collected again: no long GC pauses in the 1 ms loop
        node.thread.start()
        executor = _executor()
        executor.add_node(node)
        while rclpy.ok() and not node.finished.is_set():
            executor.spin_once(timeout_sec=0.05)
        if node.finished.is_set():
            node._publish_diagnostics()  # the run's final figures, in the bag too (a short run may have none)
            what = f"scenario '{node.params['scenario']}'" if node.params["scenario"] != "none" else "run"
            node.get_logger().info(f"{what} done at t = {node.live.sim.time_s:.3f} s "
                                   f"of simulated time ({node.stats['ticks']} ticks published)")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
