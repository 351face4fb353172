"""The damper node: the model core live over ROS 2, for other nodes to drive (issue 3).

Wiring only: publishers, subscriptions, services and timers are made here; the simulation runs
on its own thread, paced by the steady clock (time.monotonic), never by the ROS clock this node
publishes.  Commands go through `commands.CommandGate`; messages are built in `messages`.

Topics (relative, so namespaces and remapping work):
  in   engine_torque_cmd (std_msgs/Float64, N*m), resistance_torque_cmd (Float64, N*m at the
       wheels), gear_cmd (std_msgs/Int32: 0 neutral, 1..N, -1 reverse)
  out  damper/torque (WrenchStamped, torque.z = pump side), damper/torque_turbine_side
       (WrenchStamped, torque.z = turbine side), damper/elements and powertrain/joint_states
       (JointState), /clock (when real_time_factor is 0), /diagnostics (1 Hz)
Services: ~/reset (std_srvs/Trigger), ~/pause (std_srvs/SetBool).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import Counter

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int32
from std_srvs.srv import SetBool, Trigger

from ..model.layout import pack_parameters
from ..model.parameters import NODE_NAME, SCHEMA, ParameterError, Parameters, load_parameters
from ..model.gearshift import GearShift
from ..model.scenarios import bench_hysteresis, paper_step
from ..model.simulation import DivergenceError, Simulation, RecordBuffers
from . import messages
from .commands import CommandGate

OUTPUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# keys that change the state layout or the step: refused at run time
RESTART_KEYS = {"damper.model", "arc_spring.elements", "integrator.time_step_s", "publish_rate_hz", "scenario",
                "shift_time_s"}


class DamperNode(Node):
    def __init__(self, defaults: Parameters | None = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        defaults = defaults or load_parameters()
        self.params = self._declare_and_validate(defaults)
        self.steps_per_tick = self._steps_per_tick(self.params)
        self.gate = CommandGate(self.params["max_engine_torque_nm"], self.params["max_resistance_torque_nm"],
                                self.params["command_timeout_s"], self.params["stale_command_policy"],
                                self.params.overall_ratio, self.params["max_command_rate_hz"])
        self.sim_lock = threading.Lock()
        self.paused = threading.Event()
        self.finished = threading.Event()
        self.reset_requested = threading.Event()
        self.stats = Counter()
        self._achieved = (time.monotonic(), 0.0)
        self._build_simulation()

        self.pub_torque = self.create_publisher(WrenchStamped, "damper/torque", OUTPUT_QOS)
        self.pub_torque_turbine = self.create_publisher(WrenchStamped, "damper/torque_turbine_side", OUTPUT_QOS)
        self.pub_elements = self.create_publisher(JointState, "damper/elements", OUTPUT_QOS)
        self.pub_powertrain = self.create_publisher(JointState, "powertrain/joint_states", OUTPUT_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", OUTPUT_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Float64, "engine_torque_cmd", self._on_engine_torque, COMMAND_QOS)
        self.create_subscription(Float64, "resistance_torque_cmd", self._on_resistance_torque, COMMAND_QOS)
        self.create_subscription(Int32, "gear_cmd", self._on_gear, COMMAND_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_timer(1.0, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.get_parameter("start_paused").value:
            self.paused.set()
        self.thread = threading.Thread(target=self._run, name="clutch_damper_simulation", daemon=True)

    # --- parameters --------------------------------------------------------------------------
    def _declare_and_validate(self, defaults: Parameters) -> Parameters:
        loose = ParameterDescriptor(dynamic_typing=True)
        for key in SCHEMA:
            value = defaults.values[key]
            self.declare_parameter(key, list(value) if isinstance(value, tuple) else value, loose)
        self.declare_parameter("start_paused", False)
        values = {key: self.get_parameter(key).value for key in SCHEMA}
        origin = f"ROS parameters of {self.get_fully_qualified_name()}"
        checked = defaults.with_overrides(values, origin=origin)
        return Parameters(checked.values, origin, defaults.adapter_values)

    @staticmethod
    def _steps_per_tick(params: Parameters) -> int:
        tick = 1.0 / params["publish_rate_hz"]
        steps = tick / params["integrator.time_step_s"]
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ParameterError(
                f"ROS parameters: 1 / 'publish_rate_hz' ({tick:g} s) must be a whole number of "
                f"'integrator.time_step_s' ({params['integrator.time_step_s']:g} s)")
        return int(round(steps))

    def _on_set_parameters(self, changes) -> SetParametersResult:
        try:
            updates = {c.name: c.value for c in changes if c.name in SCHEMA}
            blocked = sorted(set(updates) & RESTART_KEYS)
            if blocked:
                return SetParametersResult(successful=False, reason=f"{', '.join(blocked)}: needs a restart of the node")
            new = self.params.with_overrides(updates)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self.sim_lock:  # applied at the next step boundary
            self.params = new
            self.sim.params = new
            self.sim.packed[:] = pack_parameters(new)
            self.gate.max_engine_torque_nm = new["max_engine_torque_nm"]
            self.gate.max_resistance_torque_nm = new["max_resistance_torque_nm"]
            self.gate.timeout_s = new["command_timeout_s"]
            self.gate.stale_policy = new["stale_command_policy"]
            self.gate.max_rate_hz = new["max_command_rate_hz"]
        return SetParametersResult(successful=True)

    # --- the simulation ----------------------------------------------------------------------
    def _build_simulation(self) -> None:
        p = self.params
        self.sim = Simulation(p)
        self.scenario = None
        if p["scenario"] == "hysteresis":
            self.scenario = bench_hysteresis(p)
            b = self.scenario.bench
            self.sim.set_bench(b.speed_rad_per_s, b.amplitude_rad, b.mean_windup_rad, b.frequency_hz)
        else:
            if p["scenario"] == "paper_step":
                self.scenario = paper_step(p)
            self.sim.set_rolling(p["paper_step.initial_vehicle_speed_m_per_s"], p["paper_step.gear"])
        self.buffer = RecordBuffers.allocate(1, self.sim.elements)
        self.out = messages.OutputMessages(self.sim.elements)
        self.shift = GearShift(self.sim, 1.0 / p["publish_rate_hz"], shift_time_s=p["shift_time_s"])

    def _scenario_inputs(self, t: float) -> tuple[float, float, int | None]:
        torque = 0.0
        gear = None
        for step in self.scenario.steps:
            if t + 1e-12 >= step.time_s:
                torque, gear = step.engine_torque_nm, step.gear
        return torque, 0.0, gear

    def _tick(self) -> None:
        now = time.monotonic()
        with self.sim_lock:
            sim = self.sim
            if self.scenario is not None:
                torque, resistance, gear = self._scenario_inputs(sim.time_s)
            else:
                torque, resistance, gear = self.gate.snapshot(now)
            if gear is not None and self.scenario is None and gear != (self.shift.target if self.shift.shifting else sim.gear):
                self.shift.request(gear)  # torque cut, synchroniser, re-engagement: no jump
            sim.engine_torque_nm = self.shift.engine_torque(torque)
            sim.extra_resistance_nm = resistance
            self.buffer.rows = 0
            try:
                sim.advance(self.steps_per_tick, self.buffer, record_every=1 << 30, record_last=True)
            except DivergenceError as exc:
                self.stats["integrator divergences (reset)"] += 1
                self.get_logger().error(f"{exc}; resetting to the configured initial state")
                self._build_simulation()
                return
            buf = self.buffer
            t = sim.time_s
            J = sim.elements
            q, v, normal = buf.q[0], buf.v[0], buf.normal[0]
            torques = buf.torque[0]
            # never publish a non-finite number: one sum is non-finite if any term is
            if not math.isfinite(float(q.sum() + v.sum() + normal.sum() + torques.sum())):
                self.stats["non-finite outputs withheld (reset)"] += 1
                self._build_simulation()
                return
            self.out.update_torque(t, torques[0])
            self.pub_torque.publish(self.out.torque)
            self.out.update(t, torques[1], q[1:J + 1], v[1:J + 1], normal, q, v, J, sim.engine_torque_nm,
                            sim.driveline_torques())
            self.pub_torque_turbine.publish(self.out.torque_turbine)
            self.pub_elements.publish(self.out.elements)
            self.pub_powertrain.publish(self.out.powertrain)
            if self.params["real_time_factor"] == 0.0:
                self.pub_clock.publish(self.out.clock)
        self.stats["ticks"] += 1

    def _run(self) -> None:
        tick_sim_s = 1.0 / self.params["publish_rate_hz"]
        origin_wall, origin_sim = time.monotonic(), self.sim.time_s
        while rclpy.ok() and not self.finished.is_set():
            if self.paused.is_set():
                time.sleep(0.005)
                origin_wall, origin_sim = time.monotonic(), self.sim.time_s
                continue
            if self.reset_requested.is_set():
                with self.sim_lock:
                    self._build_simulation()
                    self.gate.reset()
                self.reset_requested.clear()
                origin_wall, origin_sim = time.monotonic(), self.sim.time_s
            self._tick()
            if self.scenario is not None and self.sim.time_s >= self.scenario.duration_s - 1e-9:
                self.finished.set()
                break
            rtf = self.params["real_time_factor"]
            if rtf > 0.0:
                target = origin_wall + (self.sim.time_s - origin_sim) / rtf
                delay = target - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                elif delay < -tick_sim_s / rtf:
                    self.stats["step overruns"] += 1
                    if delay < -0.1:  # far behind: do not burst to catch up, re-anchor instead
                        origin_wall, origin_sim = time.monotonic(), self.sim.time_s

    # --- callbacks ---------------------------------------------------------------------------
    def _report(self, note: str | None) -> None:
        if note and note != "flood":
            self.get_logger().warn(note, throttle_duration_sec=1.0)

    def _on_engine_torque(self, msg: Float64) -> None:
        self._report(self.gate.engine_torque(msg.data, time.monotonic()))

    def _on_resistance_torque(self, msg: Float64) -> None:
        self._report(self.gate.resistance_torque(msg.data, time.monotonic()))

    def _on_gear(self, msg: Int32) -> None:
        self._report(self.gate.gear_command(msg.data, time.monotonic()))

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
        response.success = True
        response.message = "paused" if request.data else "running"
        return response

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        with self.sim_lock:
            sim_time = self.sim.time_s
            solves = self.sim.statistics()["mean_solves_per_step"]
        last_wall, last_sim = self._achieved
        self._achieved = (now, sim_time)
        achieved = (sim_time - last_sim) / (now - last_wall) if now > last_wall else 0.0
        stale = self.gate.stale(now)
        values = {
            "simulated time [s]": f"{sim_time:.6f}",
            "real-time factor achieved": f"{achieved:.4f}",
            "real-time factor requested": self.params["real_time_factor"],
            "paused": self.paused.is_set(),
            "solves per step": f"{solves:.3f}",
            "gear": self.sim.gear if not self.shift.shifting else f"shifting to {self.shift.target}",
            **{k: v for k, v in self.stats.items()},
            **{f"rejected {reason}": count for reason, count in self.gate.rejected.items()},
            **{f"command age {name} [s]": ("never received" if age is None else f"{age:.3f}")
               for name, age in self.gate.ages(now).items()},
            "stale commands": ", ".join(stale) or "none",
        }
        trouble = stale or self.stats.get("integrator divergences (reset)") or self.gate.rejected
        level = DiagnosticStatus.WARN if trouble else DiagnosticStatus.OK
        message = "stale: " + ", ".join(stale) if stale else ("inputs rejected" if self.gate.rejected else "running")
        self.pub_diagnostics.publish(messages.diagnostics(self.get_clock().now().to_msg(), level, message, values))


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = DamperNode()
        except ParameterError as exc:
            rclpy.logging.get_logger(NODE_NAME).error(str(exc))
            return 2
        node.thread.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.finished.is_set():
            executor.spin_once(timeout_sec=0.05)
        if node.finished.is_set():
            node.get_logger().info(f"scenario '{node.params['scenario']}' done at t = {node.sim.time_s:.3f} s "
                                   f"of simulated time ({node.stats['ticks']} ticks published)")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.finished.set()
            if node.thread.is_alive():
                node.thread.join(timeout=2.0)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
