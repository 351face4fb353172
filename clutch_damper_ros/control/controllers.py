"""Driveline controllers as plain classes (no ROS import): the controller node and the in-process
closed loop (`control.closed_loop`) run the same objects, so the two loops can be compared bit
for bit.

A controller is called once per control period with what `powertrain/joint_states` carries
(stamp, the six speeds) and answers the engine torque and gear for the next period:

- ``open_loop``: engine torque = driver demand (the reference the others are measured against);
- ``feedback``: demand - K (w_e / G - w_wheels), active damping on the twist speed alone;
- ``shaping``: the demand low-pass filtered and scaled by the feedforward, no feedback;
- ``anti_jerk``: feedforward + the twist-speed feedback (Pettersson and Nielsen's structure:
  the engine delivers the reference and damps the driveline's twist).  Shaping on top of the
  feedback only slowed the response here (doc/closed-loop.md, measured), so it is left out.

Every gain comes from `control.driveline.two_inertia_driveline` of the plant's parameter set
and a design damping ratio (doc/closed-loop.md):

- K = 2 zeta sqrt(k mu) (J_1 + J_2) / (G J_2): the shuffle mode at damping ratio zeta;
- feedforward: demand x (J_1 + J_2) / (J_1 + J_2 - G^2 I_p), so that the damper, not the engine,
  carries the demand while the car accelerates;
- shaping: a first-order filter with tau = 1 / (zeta w_n), the time constant of the shuffle mode
  at the design damping, so the reference never asks for more than that mode follows.

The design damping ratio defaults to 1/sqrt(2), the textbook optimum of a second-order mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.parameters import Parameters
from ..inputs.scenarios import TorqueStep, paper_step, step_at
from .driveline import TwoInertiaDriveline, two_inertia_driveline

DESIGN_DAMPING_RATIO = 1.0 / math.sqrt(2.0)
LAWS = ("open_loop", "feedback", "shaping", "anti_jerk")
# indices in powertrain/joint_states (recording.recorder.INERTIA_NAMES)
ENGINE, WHEEL_LEFT, WHEEL_RIGHT = 0, 3, 4


@dataclass(frozen=True)
class DemandProfile:
    """The driver's demand over time: engine torque and gear from each step's time on."""

    name: str
    steps: tuple[TorqueStep, ...]

    def at(self, time_s: float) -> TorqueStep:
        return step_at(self.steps, time_s) or self.steps[0]

    @property
    def gears(self) -> set[int]:
        return {s.gear for s in self.steps}


PROFILES = ("tip_in", "tip_in_shift")


def demand_profile(plant: Parameters, name: str, shift_time_s: float = 0.4, shift_gear: int = 4) -> DemandProfile:
    """``tip_in``: the paper's step, the steps of `model.scenarios.paper_step` (0 -> 100 N*m at
    0.05 s in 3rd, from 40 km/h); ``tip_in_shift``: the same, then a shift to ``shift_gear`` at
    ``shift_time_s`` with the demand held."""
    steps = paper_step(plant).steps
    if name == "tip_in_shift":
        plant.overall_ratio(shift_gear)  # unknown gear: ValueError now
        steps += (TorqueStep(shift_time_s, steps[-1].engine_torque_nm, shift_gear),)
    elif name != "tip_in":
        raise ValueError(f"unknown demand profile {name!r}: one of {', '.join(PROFILES)}")
    return DemandProfile(name, steps)


@dataclass(frozen=True)
class _GearLaw:
    """The gains of one gear, computed once (see the module docstring)."""

    overall_ratio: float
    feedback_gain: float  # K [N*m per rad/s]
    feedforward: float
    shaping_time_constant_s: float
    shaping_step: float  # 1 - exp(-period / tau): the filter's gain per period

    @classmethod
    def of(cls, model: TwoInertiaDriveline, damping_ratio: float, period_s: float) -> "_GearLaw":
        tau = 1.0 / (damping_ratio * model.shuffle_rad_per_s)
        return cls(model.overall_ratio, model.twist_feedback_gain(damping_ratio), model.inertia_compensation, tau,
                   -math.expm1(-period_s / tau))


@dataclass(frozen=True)
class Command:
    """What the controller answers for one period."""

    engine_torque_nm: float
    gear: int


class DrivelineController:
    """One control law on one demand source, called once per period of ``period_s``."""

    def __init__(self, plant: Parameters, law: str, period_s: float, damping_ratio: float = DESIGN_DAMPING_RATIO,
                 profile: DemandProfile | None = None):
        if law not in LAWS:
            raise ValueError(f"unknown controller {law!r}: one of {', '.join(LAWS)}")
        if not damping_ratio > 0.0:
            raise ValueError(f"damping_ratio must be > 0, got {damping_ratio!r}")
        self.law = law
        self.period_s = period_s
        self.damping_ratio = damping_ratio
        self.profile = profile or demand_profile(plant, "tip_in")
        self.limit_nm = plant["max_engine_torque_nm"]  # the actuator's limit, as the plant's gate has it
        self.models: dict[int, TwoInertiaDriveline] = {g: two_inertia_driveline(plant, g)
                                                       for g in self.profile.gears if plant.overall_ratio(g) != 0.0}
        self._laws = {g: _GearLaw.of(m, damping_ratio, period_s) for g, m in self.models.items()}
        self.use_feedback = law in ("feedback", "anti_jerk")
        self.use_shaping = law == "shaping"
        self.use_feedforward = law in ("shaping", "anti_jerk")
        self.external_demand_nm: float | None = None  # set by a driver_demand topic; overrides the profile
        self.reset()

    def reset(self) -> None:
        self.shaped_nm = self.profile.at(0.0).engine_torque_nm

    def gains(self, gear: int) -> dict[str, float]:
        """The gains this controller uses in ``gear`` (for the docs and summary.json)."""
        m, law = self.models[gear], self._laws[gear]
        return {"overall_ratio": m.overall_ratio, "shuffle_hz": m.shuffle_hz,
                "twist_feedback_gain_nm_per_rad_per_s": law.feedback_gain, "feedforward_factor": law.feedforward,
                "shaping_time_constant_s": law.shaping_time_constant_s,
                "uses": [name for name, on in (("shaping", self.use_shaping), ("feedforward", self.use_feedforward),
                                               ("feedback", self.use_feedback)) if on]}

    def step(self, time_ns: int, speeds: np.ndarray) -> Command:
        """The command for the period that starts at ``time_ns`` (the stamp of the state answered)."""
        wanted = self.profile.at(time_ns * 1e-9)
        demand = wanted.engine_torque_nm if self.external_demand_nm is None else self.external_demand_nm
        law = self._laws.get(wanted.gear)
        if law is None:  # neutral: nothing to damp
            return Command(self._limited(demand), wanted.gear)
        torque = demand
        if self.use_shaping:
            self.shaped_nm += (demand - self.shaped_nm) * law.shaping_step
            torque = self.shaped_nm
        if self.use_feedforward:
            torque *= law.feedforward
        if self.use_feedback:
            wheels = 0.5 * (speeds[WHEEL_LEFT] + speeds[WHEEL_RIGHT])
            torque -= law.feedback_gain * (speeds[ENGINE] / law.overall_ratio - wheels)  # K x twist speed
        return Command(self._limited(torque), wanted.gear)

    def _limited(self, torque: float) -> float:
        return max(-self.limit_nm, min(self.limit_nm, float(torque)))
