"""Messages from the simulation's state: thin builders, one per published topic."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ..model.simulation import INERTIA_NAMES

DAMPER_FRAME = "damper"


def stamp(sim_time_s: float) -> Time:
    sec = int(math.floor(sim_time_s))
    return Time(sec=sec, nanosec=min(int(round((sim_time_s - sec) * 1e9)), 999_999_999))


def element_names(elements: int) -> list[str]:
    return [f"element_{i + 1:02d}" for i in range(elements)]


def wrench(sim_time_s: float, torque_nm: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = stamp(sim_time_s)
    msg.header.frame_id = DAMPER_FRAME
    msg.wrench.torque.z = float(torque_nm)
    return msg


def elements_state(sim_time_s: float, names: list[str], x: np.ndarray, xdot: np.ndarray, normal: np.ndarray) -> JointState:
    """element_01..J: position x_i [m], velocity x_i' [m/s], effort N_i [N]."""
    msg = JointState()
    msg.header.stamp = stamp(sim_time_s)
    msg.header.frame_id = DAMPER_FRAME
    msg.name = names
    msg.position = x.tolist()
    msg.velocity = xdot.tolist()
    msg.effort = normal.tolist()
    return msg


def powertrain_values(q: np.ndarray, v: np.ndarray, elements: int, engine_torque_nm: float, turbine_torque_nm: float,
                      driveline: tuple[float, ...]) -> tuple[list, list, list]:
    """engine, turbine, gearbox, wheel_left, wheel_right, vehicle: angles [rad], speeds [rad/s],
    efforts = the torque driving that inertia from the engine side [N*m].

    ``driveline`` is `Simulation.driveline_torques()` at the same state.
    """
    J = elements
    t_ts, t_lds, t_rds, t_tl, t_tr = driveline[:5]
    body = (0, J + 1, J + 2, J + 3, J + 4, J + 5)
    return ([float(q[i]) for i in body], [float(v[i]) for i in body],
            [float(engine_torque_nm), float(turbine_torque_nm), t_ts, t_lds, t_rds, t_tl + t_tr])


class OutputMessages:
    """The per-tick messages, built once and updated in place (1 kHz: construction dominates)."""

    def __init__(self, elements: int):
        self.torque = wrench(0.0, 0.0)
        self.torque_turbine = wrench(0.0, 0.0)
        self.elements = elements_state(0.0, element_names(elements), np.zeros(elements), np.zeros(elements),
                                       np.zeros(elements))
        self.powertrain = JointState()
        self.powertrain.name = list(INERTIA_NAMES)
        self.clock = Clock()

    @staticmethod
    def _stamp(target: Time, sim_time_s: float) -> None:
        sec = int(math.floor(sim_time_s))
        target.sec = sec
        target.nanosec = min(int(round((sim_time_s - sec) * 1e9)), 999_999_999)

    def update_torque(self, sim_time_s: float, torque_pump: float) -> None:
        """The damper torque first: it is what a test bench waits for."""
        self._stamp(self.torque.header.stamp, sim_time_s)
        self.torque.wrench.torque.z = float(torque_pump)

    def update(self, sim_time_s: float, torque_turbine: float, x: np.ndarray, xdot: np.ndarray,
               normal: np.ndarray, q: np.ndarray, v: np.ndarray, elements: int, engine_torque_nm: float,
               driveline: tuple[float, ...]) -> None:
        """Everything else of the tick."""
        for msg in (self.torque_turbine, self.elements, self.powertrain):
            self._stamp(msg.header.stamp, sim_time_s)
        self._stamp(self.clock.clock, sim_time_s)
        self.torque_turbine.wrench.torque.z = float(torque_turbine)
        self.elements.position = x.tolist()
        self.elements.velocity = xdot.tolist()
        self.elements.effort = normal.tolist()
        position, velocity, effort = powertrain_values(q, v, elements, engine_torque_nm, torque_turbine, driveline)
        self.powertrain.position = position
        self.powertrain.velocity = velocity
        self.powertrain.effort = effort


def clock(sim_time_s: float) -> Clock:
    return Clock(clock=stamp(sim_time_s))


def diagnostics(wall_stamp: Time, level: bytes, message: str, values: dict[str, object]) -> DiagnosticArray:
    status = DiagnosticStatus(level=level, name="clutch_damper: simulation", hardware_id="clutch_damper_ros",
                              message=message, values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = wall_stamp
    return array
