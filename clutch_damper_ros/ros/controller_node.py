"""The driveline controller node: closes the loop around damper_node (doc/closed-loop.md).

Wiring only; the control law is `control.controllers.DrivelineController`, the same object the
in-process loop runs.  It answers each ``powertrain/joint_states`` whose stamp falls on its
period (every ``period_ticks`` plant ticks), once per stamp, with one command for the next
period: a stamped ``powertrain_cmd`` (sensor_msgs/JointState: engine_torque_cmd, gear_cmd; the
header stamp is the state answered), or ``engine_torque_cmd`` (+ ``gear_cmd`` on a change).

  in   powertrain/joint_states (sensor_msgs/JointState), driver_demand (std_msgs/Float64, N*m,
       when demand.source is topic)
  out  powertrain_cmd (sensor_msgs/JointState) | engine_torque_cmd (Float64), gear_cmd (Int32)
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int32

from ..control.settings import CONTROLLER_NODE_NAME, CONTROLLER_SCHEMA, DEFAULT_CONTROLLER_CONFIG, load_controller_settings
from ..model.parameters import ParameterError
from ..recording import cdr
from .descriptors import descriptors
from .node import COMMAND_QOS, OUTPUT_QOS, _executor

COMBINED = ["engine_torque_cmd", "gear_cmd"]


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(CONTROLLER_NODE_NAME, **kwargs)
        defaults = load_controller_settings()
        described = descriptors(CONTROLLER_SCHEMA, DEFAULT_CONTROLLER_CONFIG)
        for key in CONTROLLER_SCHEMA:
            try:
                self.declare_parameter(key, defaults[key], described[key])
            except InvalidParameterValueException as exc:  # outside the schema's range, at start
                raise ParameterError(f"ROS parameters of {self.get_fully_qualified_name()}: {key} "
                                     f"{CONTROLLER_SCHEMA[key].requirement} ({exc})") from None
        self.settings = defaults.with_overrides({k: self.get_parameter(k).value for k in CONTROLLER_SCHEMA},
                                                f"ROS parameters of {self.get_fully_qualified_name()}")
        plant = self.settings.plant()
        self.controller = self.settings.build(plant)
        self.tick_ns = int(round(1e9 / plant["publish_rate_hz"]))
        self.period_ns = self.settings["period_ticks"] * self.tick_ns
        self.last_answered: int | None = None
        self.last_gear: int | None = None
        self.pending: list[tuple[object, bytes]] = []  # answers held until the plant's subscription is matched
        combined = self.settings["command"] == "combined"
        self.pub_combined = self.create_publisher(JointState, "powertrain_cmd", COMMAND_QOS) if combined else None
        self.pub_engine = None if combined else self.create_publisher(Float64, "engine_torque_cmd", COMMAND_QOS)
        self.pub_gear = None if combined else self.create_publisher(Int32, "gear_cmd", COMMAND_QOS)
        self.create_subscription(JointState, "powertrain/joint_states", self._on_state, OUTPUT_QOS, raw=True)
        if self.settings["demand.source"] == "topic":
            self.create_subscription(Float64, "driver_demand", self._on_demand, COMMAND_QOS)
        self.create_timer(0.01, self._flush_pending)
        gains = self.controller.gains(self.controller.profile.steps[0].gear)
        self.get_logger().info(f"{self.settings['controller']} every {self.settings['period_ticks']} tick(s); gains in "
                               f"gear {self.controller.profile.steps[0].gear}: " +
                               ", ".join(f"{k} {v:.4g}" for k, v in gains.items() if isinstance(v, float)))

    def _on_demand(self, msg: Float64) -> None:
        self.controller.external_demand_nm = msg.data

    def _on_state(self, data: bytes) -> None:
        stamp, _, _, _, speeds, efforts = cdr.decode_joint_state(data)
        if stamp % self.period_ns != 0 or stamp == self.last_answered:
            return  # not on this task's period, or a state offered again that was answered already
        if self.last_answered is not None and stamp < self.last_answered:
            self.controller.reset()  # the plant was reset
            self.last_gear = None
        self.last_answered = stamp
        command = self.controller.step(stamp, speeds[:6], float(efforts[0]))  # effort 0: the engine torque applied
        if self.pub_combined is not None:
            self._send(self.pub_combined, cdr.encode_joint_state(stamp, COMBINED, [command.engine_torque_nm,
                                                                                     float(command.gear)]))
        else:
            if command.gear != self.last_gear:  # before the torque that releases the period
                self._send(self.pub_gear, cdr.encode_int32(command.gear))
            self._send(self.pub_engine, cdr.encode_float64(command.engine_torque_nm))
        self.last_gear = command.gear

    def _send(self, publisher, data: bytes) -> None:
        # a message published before the plant's subscription matched would be lost, and lockstep
        # would wait for it for ever: hold it until then
        if self.pending or publisher.get_subscription_count() == 0:
            self.pending.append((publisher, data))
        else:
            publisher.publish(data)

    def _flush_pending(self) -> None:
        while self.pending and self.pending[0][0].get_subscription_count() > 0:
            publisher, data = self.pending.pop(0)
            publisher.publish(data)


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = ControllerNode()
        except (ParameterError, ValueError) as exc:
            rclpy.logging.get_logger(CONTROLLER_NODE_NAME).error(str(exc))
            return 2
        executor = _executor()
        executor.add_node(node)
        while rclpy.ok():  # not executor.spin(): the EventsExecutor's spin() never runs timers here
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
