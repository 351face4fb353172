"""A careless FMI host, through fmpy's low-level API: ``python -m test.fmu.fmi_host CASE VERSION
FMU`` runs one case against the FMU (FMI ``VERSION`` 2 or 3) and prints, as its last line, the
JSON of what each call returned (0 OK ... 3 Error, 4 Fatal) and what it read.  The FMU's log
lines go to stdout before it (fmpy's default logger)."""

from __future__ import annotations

import json
import math
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

STEP = 1e-3


class Host:
    def __init__(self, path: str, version: int, token: str | None = None, drop_resources: bool = False):
        self.version = version
        description = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in description.modelVariables}
        folder = extract(path)
        if drop_resources:
            shutil.rmtree(f"{folder}/resources")
        if version == 2:
            from fmpy.fmi2 import FMU2Slave as Slave
        else:
            from fmpy.fmi3 import FMU3Slave as Slave
        self.fmu = Slave(guid=token or description.guid, unzipDirectory=folder,
                         modelIdentifier=description.coSimulation.modelIdentifier, instanceName="careless")

    def call(self, name: str, *args, **kwargs) -> int:
        try:
            getattr(self.fmu, name)(*args, **kwargs)
            return 0
        except FMICallException as exc:
            return int(exc.status)

    def instantiate(self) -> int:
        try:
            self.fmu.instantiate(loggingOn=True)
            return 0
        except Exception:  # fmpy's words for a NULL instance
            return -1

    def enter(self) -> int:
        if self.version == 2:
            status = self.call("setupExperiment", startTime=0.0)
            return status or self.call("enterInitializationMode")
        return self.call("enterInitializationMode", startTime=0.0)

    def initialise(self) -> int:
        return self.instantiate() or self.enter() or self.call("exitInitializationMode")

    def set_real(self, name: str, value: float) -> int:
        return self.call("setReal" if self.version == 2 else "setFloat64", [self.vr[name]], [value])

    def set_reference(self, reference: int, value: float) -> int:
        return self.call("setReal" if self.version == 2 else "setFloat64", [reference], [value])

    def set_integer(self, name: str, value: int) -> int:
        return self.call("setInteger" if self.version == 2 else "setInt32", [self.vr[name]], [value])

    def get_real(self, name: str) -> float:
        get = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return float(get([self.vr[name]])[0])

    def step(self, t: float, h: float) -> int:
        return self.call("doStep", currentCommunicationPoint=t, communicationStepSize=h)

    def run(self, steps: int, h: float = STEP, torque: float = 100.0) -> list[float]:
        """``steps`` steps of ``h`` under ``torque`` from t = 0: the damper torque after each."""
        out = []
        for k in range(steps):
            assert self.set_real("engine_torque_nm", torque) == 0 and self.step(k * h, h) == 0
            out.append(self.get_real("damper_torque_pump_side_nm"))
        return out

    def null_debug_logging(self) -> int:
        try:
            if self.version == 2:
                return int(self.fmu.fmi2SetDebugLogging(None, 1, 0, None))
            return int(self.fmu.fmi3SetDebugLogging(None, True, 0, None))
        except FMICallException as exc:
            return int(exc.status)


def case(name: str, version: int, path: str) -> dict:
    if name == "wrong_token":
        host = Host(path, version, token="{00000000-0000-0000-0000-000000000000}")
        return {"instantiate": host.instantiate()}
    if name == "missing_resources":
        host = Host(path, version, drop_resources=True)
        return {"instantiate": host.instantiate()}
    host = Host(path, version)
    out: dict = {}
    if name == "null_debug_logging":
        out["null"] = host.null_debug_logging()
        out["initialise"] = host.initialise()
    elif name == "step_before_initialisation":
        out["instantiate"] = host.instantiate()
        out["step"] = host.step(0.0, STEP)
    elif name == "exit_without_enter":
        out["instantiate"] = host.instantiate()
        out["exit"] = host.call("exitInitializationMode")
    elif name == "unknown_reference_then_reset":
        out["initialise"] = host.initialise()
        out["unknown"] = host.set_reference(999_999, 1.0)
        out["step_in_error"] = host.step(0.0, STEP)
        out["reset"] = host.call("reset")
        out["again"] = host.enter() or host.call("exitInitializationMode")
        out["torque"] = host.run(60)
    elif name == "wrong_type":
        out["initialise"] = host.initialise()
        out["integer_on_real"] = host.set_integer("engine_torque_nm", 1)
    elif name == "nan_step":
        out["initialise"] = host.initialise()
        out["step"] = host.step(0.0, math.nan)
    elif name == "time_backwards":
        out["initialise"] = host.initialise()
        out["first"] = host.step(0.0, STEP)
        out["back"] = host.step(-5.0, STEP)
    elif name == "time_jump":
        out["initialise"] = host.initialise()
        out["first"] = host.step(0.0, STEP)
        out["jump"] = host.step(100.0, STEP)
    elif name == "step_after_terminate":
        out["initialise"] = host.initialise()
        out["first"] = host.step(0.0, STEP)
        out["terminate"] = host.call("terminate")
        out["step"] = host.step(STEP, STEP)
    elif name == "fixed_after_initialisation":
        out["initialise"] = host.initialise()
        before = host.get_real("arc_spring.rate_n_per_m")
        out["set"] = host.set_real("arc_spring.rate_n_per_m", 10.0)
        out["reads_back"] = host.get_real("arc_spring.rate_n_per_m")
        out["before"] = before
    elif name == "nan_input":
        out["initialise"] = host.initialise()
        out["nan"] = host.set_real("engine_torque_nm", math.nan)
        out["reset"] = host.call("reset")
        out["again"] = host.enter() or host.call("exitInitializationMode")
        out["inf"] = host.set_real("extra_resistance_nm", math.inf)
    elif name == "variable_step":
        out["initialise"] = host.initialise()
        out["torque_2ms"] = host.run(30, 2 * STEP)
        out["odd"] = host.step(0.06, 1.5 * STEP)  # not a whole number of ticks
        out["reset"] = host.call("reset")
        out["again"] = host.enter() or host.call("exitInitializationMode")
        out["torque_1ms"] = host.run(60, STEP)[1::2]
    else:
        raise SystemExit(f"unknown case {name}")
    host.fmu.freeInstance()
    return out


if __name__ == "__main__":
    name, version, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    print(json.dumps(case(name, version, path)), flush=True)
