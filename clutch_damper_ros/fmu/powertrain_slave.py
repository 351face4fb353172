"""The co-simulation slave: the damper in its 6-DOF powertrain, or the damper alone between two
prescribed flange speeds (``variant: damper``); pythonfmu builds it as FMI 2.0, pythonfmu3 (after
build.py swaps the import line) as FMI 3.0.

Copied into the FMU's resources with ``fmu_config.json`` (J, the exposed parameters and their
start values, written by `clutch-damper fmu`); the importing machine runs it in its Python,
which must have clutch_damper_ros installed (doc/fmu.md).

Each communication step runs the model's own `LiveRun` a 1 ms tick at a time (the node's
tick: gear requests shift as in the node), or an integrator step at a time when the parameter
``communication_step_s`` is not a whole number of milliseconds; the damper alone runs the bench
mode with both flange speeds held over the step (`Simulation.hold_flange_speeds`).  Steps may
vary (canHandleVariableCommunicationStepSize) in whole ticks; another step is refused.  So are a
non-finite input and a fixed parameter set after initialisation, each naming what it refused.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

# build.py swaps this line for pythonfmu3's names to make the FMI 3.0 FMU
from pythonfmu import DefaultExperiment, Fmi2Causality as Causality, Fmi2Initial as Initial, Fmi2Slave as Slave, Fmi2Variability as Variability, Integer, Real  # FMI-2  # noqa: E501

SPEEDS = ("engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle")


class ClutchDamper(Slave):
    author = "clutch_damper_ros"
    description = "Discrete arc-spring clutch damper (one mass per coil, extended Dahl friction) in a 6-DOF powertrain"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        config = json.loads((Path(self.resources) / "fmu_config.json").read_text())
        self.damper_only = config.get("variant") == "damper"
        if self.damper_only:  # the arc springs alone between two prescribed flanges
            self.modelName = "ClutchDamperOnly"
            self.description = ("Discrete arc-spring clutch damper alone: both flange speeds in, both torques out "
                                "(one mass per coil, extended Dahl friction)")
        self.fmi3 = Slave.__name__ == "Fmi3Slave"
        if self.fmi3:
            self.modelName = (self.modelName or type(self).__name__) + "Fmi3"
        self.elements = int(config["elements"])
        # every coil's output name: the outer spring's element_<i>, then each nested spring's <name>_<j>
        self.coils = [f"element_{i}" for i in range(1, self.elements + 1)] + [
            f"{name}_{j}" for name, count in config.get("nested", []) for j in range(1, int(count) + 1)]
        self.parameter_values = dict(config["parameters"])  # dotted key -> value
        self.base_parameters = config.get("base_parameters")  # the set built from (YAML); None: the default
        self.inputs = ({"pump_speed_rad_per_s": config["initial_speed_rad_per_s"],
                        "turbine_speed_rad_per_s": config["initial_speed_rad_per_s"]} if self.damper_only
                       else {"engine_torque_nm": 0.0, "extra_resistance_nm": 0.0, "clutch_engagement": 1.0, "pedal": -1.0})
        self.gear = int(config["initial_gear"])
        self.outputs = {name: 0.0 for name in self._output_names()}
        self.communication_step_s = float(config["communication_step_s"])
        # the paper run's length at the built step: an importer's defaults (fmpy's simulate_fmu
        # with only a stop time) then take the one step this FMU accepts
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.6, step_size=self.communication_step_s)
        self.live = None
        self.initialized = False  # fixed parameters may change until exit_initialization_mode
        if self.fmi3:  # FMI 3.0 wants its independent variable declared
            self.time = 0.0
            self.register_variable(Real("time", causality=Causality.independent, variability=Variability.continuous),
                                   nested=False)
        for key in self.parameter_values:
            self.register_variable(Real(key, causality=Causality.parameter, variability=Variability.fixed,
                                        start=self.parameter_values[key], getter=self._get_param(key),
                                        setter=self._set_param(key)), nested=False)
        self.register_variable(Real("communication_step_s", causality=Causality.parameter,
                                    variability=Variability.fixed, start=self.communication_step_s,
                                    getter=lambda: self.communication_step_s,
                                    setter=self._set_step), nested=False)
        for name in self.inputs:
            self.register_variable(Real(name, causality=Causality.input, variability=Variability.continuous,
                                        start=self.inputs[name], getter=self._get_input(name),
                                        setter=self._set_input(name)), nested=False)
        if not self.damper_only:
            self.register_variable(Integer("gear", causality=Causality.input, variability=Variability.discrete,
                                           start=self.gear, getter=lambda: self.gear,
                                           setter=lambda v: setattr(self, "gear", int(v))), nested=False)
        for name in self.outputs:
            self.register_variable(Real(name, causality=Causality.output, variability=Variability.continuous,
                                        initial=Initial.exact, start=0.0, getter=self._get_output(name)),
                                   nested=False)

    def _output_names(self) -> list[str]:
        names = ["damper_torque_pump_side_nm", "damper_torque_turbine_side_nm", "windup_rad"]
        if not self.damper_only:
            names += [f"{body}_speed_rad_per_s" for body in SPEEDS] + ["vehicle_speed_m_per_s"]
            names += ["clutch_slip_rad_per_s", "clutch_torque_nm", "clutch_energy_j", "clutch_locked"]
        names += [f"{coil}_displacement_m" for coil in self.coils]
        names += [f"{coil}_normal_force_n" for coil in self.coils]
        return names

    def _get_param(self, key):
        return lambda: self.parameter_values[key]

    def _fixed(self, key: str, value) -> float:
        if self.initialized:
            now = self.communication_step_s if key == "communication_step_s" else self.parameter_values[key]
            raise ValueError(f"{key} is a fixed parameter: set it before exit_initialization_mode, not after "
                             f"(got {value!r}; it stays {now!r})")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{key} = {value}: must be finite")
        return value

    def _set_param(self, key):
        def setter(value):
            self.parameter_values[key] = self._fixed(key, value)
        return setter

    def _set_step(self, value) -> None:
        value = self._fixed("communication_step_s", value)
        if not value > 0.0:
            raise ValueError(f"communication_step_s = {value}: must be > 0")
        self.communication_step_s = value

    def _get_input(self, name):
        return lambda: self.inputs[name]

    def _set_input(self, name):
        def setter(value):
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{name} = {value}: refused, inputs must be finite (it stays {self.inputs[name]!r})")
            if name == "clutch_engagement" and not 0.0 <= value <= 1.0:
                raise ValueError(f"clutch_engagement = {value}: refused, not in [0, 1] (it stays {self.inputs[name]!r})")
            if name == "pedal" and value > 1.0:
                raise ValueError(f"pedal = {value}: refused, above 1 (it stays {self.inputs[name]!r}; below 0: "
                                 f"engine_torque_nm is the demand)")
            self.inputs[name] = value
        return setter

    def _get_output(self, name):
        return lambda: self.outputs[name]

    # --- FMI ---------------------------------------------------------------------------------------
    def _known(self, vrs) -> None:
        unknown = [vr for vr in vrs if vr not in self.vars]
        if unknown:
            raise ValueError(f"no variable has the value reference {unknown[0]} (this FMU's are 0 ... "
                             f"{len(self.vars) - 1}: modelDescription.xml)")

    def exit_initialization_mode(self):
        from clutch_damper_ros.runs.live import LiveRun
        from clutch_damper_ros.model.parameters import load_parameters, parse_parameters

        changes = dict(self.parameter_values)
        changes["arc_spring.elements"] = self.elements
        changes["paper_step.gear"] = self.gear  # the initial gear: the gear input's value at initialisation
        if self.base_parameters is None:
            built = load_parameters()
        else:
            import yaml

            built = parse_parameters(yaml.safe_load(self.base_parameters), "the FMU's parameter set")
        base = built.with_overrides(changes, origin="FMU parameters")
        h = base["integrator.time_step_s"]
        steps = self.communication_step_s / h
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
            raise ValueError(f"communication_step_s = {self.communication_step_s:g} s is not a whole number of "
                             f"integrator steps ({h:g} s)")
        millis = self.communication_step_s / 1e-3
        tick = 1e-3 if abs(millis - round(millis)) < 1e-9 and round(millis) >= 1 else h
        self.params = base.with_overrides({"publish_rate_hz": 1.0 / tick, "scenario": "none"}, origin="FMU")
        self.tick_s, self.h = tick, h
        self.initialized = True
        if self.damper_only:
            from clutch_damper_ros.model.simulation import Simulation

            self.sim = Simulation(self.params)
            self.sim.set_bench(self.inputs["turbine_speed_rad_per_s"], 0.0, 0.0, 0.0)  # unwound, coils at rest
            self.sim.hold_flange_speeds(self.inputs["pump_speed_rad_per_s"], self.inputs["turbine_speed_rad_per_s"])
            self.buffer = self.sim.record_buffers(1)
            self.sim.advance(0, self.buffer, 0, True)
            self._publish_damper()
            return
        self.live = LiveRun(self.params)
        self._publish()

    def do_step(self, current_time: float, step_size: float) -> bool:
        from clutch_damper_ros.runs.live import TickInputs

        self.time = current_time + step_size

        unit = self.h if self.damper_only else self.tick_s
        count = step_size / unit
        if abs(count - round(count)) > 1e-9 * max(1.0, count) or round(count) < 1:
            raise ValueError(f"communication step {step_size:g} s: steps may vary, in whole {unit * 1e3:g} ms "
                             f"{'integrator steps' if self.damper_only else 'ticks'} (communication_step_s = "
                             f"{self.communication_step_s:g} s set the tick)")
        count = int(round(count))
        if self.damper_only:  # both flange speeds held over the step, from where the flanges are
            self.sim.hold_flange_speeds(self.inputs["pump_speed_rad_per_s"], self.inputs["turbine_speed_rad_per_s"])
            self.buffer.rows = 0
            self.sim.advance(count, self.buffer, 0, True)
            self._publish_damper()
            return True
        for _ in range(count):
            inputs = self.inputs
            pedal = inputs["pedal"] if inputs["pedal"] >= 0.0 else None
            trouble = self.live.tick(TickInputs(inputs["engine_torque_nm"], inputs["extra_resistance_nm"], self.gear,
                                                inputs["clutch_engagement"], pedal))
            if trouble is not None:
                raise RuntimeError(f"t = {current_time:.6f} s: {trouble}")
        self._publish()
        return True

    def _publish_damper(self) -> None:
        b, out, J = self.buffer, self.outputs, len(self.coils)
        out["damper_torque_pump_side_nm"] = float(b.torque[0, 0])
        out["damper_torque_turbine_side_nm"] = float(b.torque[0, 1])
        out["windup_rad"] = float(b.q[0, 0] - b.q[0, J + 1])
        for i, coil in enumerate(self.coils):
            out[f"{coil}_displacement_m"] = float(b.q[0, 1 + i])
            out[f"{coil}_normal_force_n"] = float(b.normal[0, i])
        if not all(math.isfinite(v) for v in out.values()):
            raise RuntimeError("non-finite output")

    def _publish(self) -> None:
        live, out = self.live, self.outputs
        out["damper_torque_pump_side_nm"] = live.damper_torque_pump_side_nm
        out["damper_torque_turbine_side_nm"] = live.damper_torque_turbine_side_nm
        angles, speeds, _ = live.body_states()
        out["windup_rad"] = float(angles[0] - angles[1])
        for name, value in zip(SPEEDS, speeds):
            out[f"{name}_speed_rad_per_s"] = float(value)
        out["vehicle_speed_m_per_s"] = float(speeds[5]) * self.params["vehicle.tyre_radius_m"]
        clutch = live.clutch  # model/clutch.py; without one the pump is one inertia, always "locked"
        slip, torque = (live.clutch_state()[1:] if clutch is not None else (0.0, live.damper_torque_pump_side_nm))
        out["clutch_slip_rad_per_s"], out["clutch_torque_nm"] = slip, torque
        out["clutch_energy_j"] = clutch.heat_j if clutch is not None else 0.0
        out["clutch_locked"] = 1.0 if clutch is None or clutch.locked else 0.0
        x, _, normal = live.element_states()
        for i, coil in enumerate(self.coils):
            out[f"{coil}_displacement_m"] = float(x[i])
            out[f"{coil}_normal_force_n"] = float(normal[i])
        if not all(math.isfinite(v) for v in out.values()):
            raise RuntimeError("non-finite output")


def _checked(name: str):
    """ClutchDamper's ``name`` (an accessor of pythonfmu's or pythonfmu3's slave): the value
    references checked first, then the base class's own."""
    def accessor(self, vrs, *values):
        self._known(vrs)
        return getattr(super(ClutchDamper, self), name)(vrs, *values)

    accessor.__name__ = name
    return accessor


for _name in ("get_real", "set_real", "get_integer", "set_integer",  # FMI 2.0
              "get_float64", "set_float64", "get_int32", "set_int32"):  # FMI 3.0
    setattr(ClutchDamper, _name, _checked(_name))
