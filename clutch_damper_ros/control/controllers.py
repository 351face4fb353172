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
- ``designed``: designed from the linearised plant (`control.design`, a gain schedule per gear):
  a Kalman observer of the reduced model from the measured speeds, u = u_ff - K (xi - xi*).

The first four take every gain from `control.driveline.two_inertia_driveline` of the plant's parameter set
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
from .plant import measurement_rows, observer_model

DESIGN_DAMPING_RATIO = 1.0 / math.sqrt(2.0)
LAWS = ("open_loop", "feedback", "shaping", "anti_jerk", "designed")
# indices in powertrain/joint_states (recording.recorder.INERTIA_NAMES)
ENGINE, GEARBOX, WHEEL_LEFT, WHEEL_RIGHT = 0, 2, 3, 4
# the designed law's gear change: unwind to a small drive torque, not to 0 (at 0 the springs lift
# off their plates, the coils held compressed by friction, and the driveline crosses that free
# travel at speed: a 9.97 N*m one-tick step on the nominal plant), until the estimate is within
# UNWOUND_NM of it and the feedback term below UNWIND_SETTLED_NM (the shuffle has died down), or
# after the timeout;
# engaged once the gearbox turns at the new ratio within ENGAGED_SLIP (rad/s at the gearbox,
# twice the synchroniser's match: model.gearshift)
UNWIND_TARGET_NM = 6.0
UNWOUND_NM = 2.0
UNWIND_SETTLED_NM = 3.0
UNWIND_TIMEOUT_S = 0.3
ENGAGED_SLIP_RAD_PER_S = 0.1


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
                 profile: DemandProfile | None = None, schedule=None):
        if law not in LAWS:
            raise ValueError(f"unknown controller {law!r}: one of {', '.join(LAWS)}")
        self.schedule = schedule
        self.observer: DesignedLaw | None = None
        if not damping_ratio > 0.0:
            raise ValueError(f"damping_ratio must be > 0, got {damping_ratio!r}")
        self.law = law
        self.period_s = period_s
        self.damping_ratio = damping_ratio
        self.profile = profile or demand_profile(plant, "tip_in")
        self.limit_nm = plant["max_engine_torque_nm"]  # the actuator's limit, as the plant's gate has it
        self.shift_time_s = plant["shift_time_s"]  # the gearbox's shortest shift (the designed law waits for it)
        self.shift_phase: str | None = None
        self.shift_started_s = 0.0
        self.models: dict[int, TwoInertiaDriveline] = {g: two_inertia_driveline(plant, g)
                                                       for g in self.profile.gears if plant.overall_ratio(g) != 0.0}
        self._laws = {g: _GearLaw.of(m, damping_ratio, period_s) for g, m in self.models.items()}
        self.use_feedback = law in ("feedback", "anti_jerk")
        self.use_shaping = law == "shaping"
        self.use_feedforward = law in ("shaping", "anti_jerk")
        self.external_demand_nm: float | None = None  # set by a driver_demand topic; overrides the profile
        if law == "designed":
            if schedule is None:
                raise ValueError("the designed controller needs a gain schedule (clutch-damper design-controller)")
            if abs(schedule.period_s - period_s) > 1e-12:
                raise ValueError(f"the gain schedule was designed for a period of {schedule.period_s} s, "
                                 f"the loop runs at {period_s} s")
            missing = sorted(g for g in self.models if g not in schedule.gears)
            if missing:
                raise ValueError(f"the gain schedule has no design for gear(s) {missing} of the demand profile "
                                 f"(it has {sorted(schedule.gears)})")
        self.reset()

    def reset(self) -> None:
        self.shaped_nm = self.profile.at(0.0).engine_torque_nm
        self.observer = None
        self.shift_phase = None

    def gains(self, gear: int) -> dict[str, float]:
        """The gains this controller uses in ``gear`` (for the docs and summary.json)."""
        if self.law == "designed":
            d = self.schedule.gears[gear]
            return {"overall_ratio": d.overall_ratio, "states": len(d.b), "measurements": list(d.measurements),
                    "feedback_gain": list(d.feedback_gain), "engine_torque_weight": d.engine_torque_weight,
                    "reference_time_constant_s": d.reference_time_constant_s,
                    "closed_loop_poles_hz_zeta": d.closed_loop_poles_hz, "uses": ["observer", "feedforward", "feedback"]}
        m, law = self.models[gear], self._laws[gear]
        return {"overall_ratio": m.overall_ratio, "shuffle_hz": m.shuffle_hz,
                "twist_feedback_gain_nm_per_rad_per_s": law.feedback_gain, "feedforward_factor": law.feedforward,
                "shaping_time_constant_s": law.shaping_time_constant_s,
                "uses": [name for name, on in (("shaping", self.use_shaping), ("feedforward", self.use_feedforward),
                                               ("feedback", self.use_feedback)) if on]}

    def step(self, time_ns: int, speeds: np.ndarray, applied_engine_torque_nm: float | None = None) -> Command:
        """The command for the period that starts at ``time_ns`` (the stamp of the state answered).
        ``applied_engine_torque_nm``: the torque the plant applied over the last tick (the state's
        engine effort), where it differs from what was sent (the gearbox's own ramp after a shift);
        the designed law predicts with it."""
        wanted = self.profile.at(time_ns * 1e-9)
        demand = wanted.engine_torque_nm if self.external_demand_nm is None else self.external_demand_nm
        law = self._laws.get(wanted.gear)
        if law is None:  # neutral: nothing to damp
            self.observer = None
            return Command(self._limited(demand), wanted.gear)
        if self.law == "designed":
            return self._designed(time_ns * 1e-9, wanted.gear, demand, speeds, applied_engine_torque_nm)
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

    def _designed(self, now_s: float, gear: int, demand_nm: float, speeds: np.ndarray,
                  applied_nm: float | None) -> Command:
        """The designed law, and a gear change as an ECU's torque intervention does it: unwind the
        driveline with the old gear's loop (reference UNWIND_TARGET_NM) until its estimated damper
        torque is within UNWOUND_NM of that and its feedback term below UNWIND_SETTLED_NM (or
        UNWIND_TIMEOUT_S has passed), then ask for the new gear with no torque, and start
        the new gear's loop from 0 once the plant can have engaged (its ``shift_time_s`` passed
        and gearbox and wheels turning at the new ratio)."""
        law = self.observer
        if law is None:
            law = self.observer = DesignedLaw(self.schedule.gears[gear])
            self.shift_phase, self.shift_started_s = None, 0.0
        if applied_nm is not None:
            law.applied(applied_nm)
        if gear != law.design.gear and self.shift_phase is None:
            self.shift_phase, self.shift_started_s = "unwinding", now_s
        if self.shift_phase == "unwinding":
            torque = self._limited(law.command(UNWIND_TARGET_NM, speeds))
            law.sent(torque)
            if (abs(law.damper_torque_estimate_nm() - UNWIND_TARGET_NM) < UNWOUND_NM
                    and abs(law.feedback_nm) < UNWIND_SETTLED_NM) or now_s - self.shift_started_s >= UNWIND_TIMEOUT_S:
                self.shift_phase, self.shift_started_s = "shifting", now_s
            return Command(torque, law.design.gear)
        if self.shift_phase == "shifting":
            ratio = self.schedule.gears[gear].overall_ratio
            slip = speeds[GEARBOX] - ratio * 0.5 * (speeds[WHEEL_LEFT] + speeds[WHEEL_RIGHT])
            if now_s - self.shift_started_s < self.shift_time_s or abs(slip) > ENGAGED_SLIP_RAD_PER_S:
                return Command(0.0, gear)
            self.shift_phase = None
            law = self.observer = DesignedLaw(self.schedule.gears[gear], reference_nm=0.0)
        torque = self._limited(law.command(demand_nm, speeds))
        law.sent(torque)
        return Command(torque, gear)

    def _limited(self, torque: float) -> float:
        return max(-self.limit_nm, min(self.limit_nm, float(torque)))


class DesignedLaw:
    """One gear's designed controller (`control.design.GearDesign`) with its observer's state.

    Each period: correct the estimate of (xi, w) with the measured speeds (deviations from the
    design's operating point, less the discarded modes' steady share under the torque held over
    the last period; w the road resistance's deviation from the operating point's),
    command u = u_ff(demand, w) - K (xi - xi*(u_ff, w)), predict with the torque sent (again
    with the one applied, where the plant reports a different one: `applied`).  The
    estimate starts at the modes' steady state for the demand with no extra resistance, the
    rigid coordinates fitted to the measurements; it starts afresh at a gear change.
    """

    def __init__(self, design, reference_nm: float | None = None):
        """``reference_nm``: where the demand's filter starts (None: at the first demand)."""
        self.design = design
        arrays = design.arrays()
        self.c, self.c_torque = arrays["c_measured"], arrays["c_torque"]
        self.k, self.m = arrays["feedback_gain"], arrays["observer_gain"]
        self.rows = measurement_rows(design.measurements, design.overall_ratio)
        self.measured_op = arrays["measured_nm"]
        self.rigid = np.asarray(design.rigid, dtype=bool)
        self.steady_u = arrays["steady_response"]
        self.steady_w = arrays["steady_response_resistance"]
        self.a_aug, self.b_aug = observer_model(design)
        self.c_aug = design.observer_output()
        self.d_measured = arrays["d_measured"]  # the torque held over the last period, in what is measured
        self.last_sent_nm = 0.0
        self.estimate: np.ndarray | None = None  # the prediction of (xi, w) for this period's measurement
        self.corrected: np.ndarray | None = None
        tau = design.reference_time_constant_s
        self.reference_step = -math.expm1(-design.period_s / tau) if tau > 0.0 else 1.0
        self.start_reference_nm = reference_nm
        self.reference_nm = 0.0  # the filtered demand
        self.feedback_nm = 0.0  # the last command's feedback term, K (xi - xi*)

    def command(self, demand_nm: float, speeds: np.ndarray) -> float:
        d = self.design
        y = self.rows @ speeds - self.measured_op
        if self.estimate is None:  # steady for the reference, no extra resistance; the rigid part from y
            self.reference_nm = demand_nm if self.start_reference_nm is None else self.start_reference_nm
            w = -d.resistance_nm
            u_ff = d.feedforward_nm(self.reference_nm, 0.0)
            self.last_sent_nm = u_ff
            xi = self.steady_u * (u_ff - d.engine_torque_nm) + self.steady_w * w
            if self.rigid.any():
                rest = y - self.c[:, ~self.rigid] @ xi[~self.rigid] - self.c_aug[:, -1] * w \
                    - self.d_measured * (u_ff - d.engine_torque_nm)
                xi[self.rigid] = np.linalg.lstsq(self.c[:, self.rigid], rest, rcond=None)[0]
            self.estimate = np.append(xi, w)
        else:
            self.reference_nm += (demand_nm - self.reference_nm) * self.reference_step
        y = y - self.d_measured * (self.last_sent_nm - d.engine_torque_nm)
        self.corrected = self.estimate + self.m @ (y - self.c_aug @ self.estimate)
        xi, w = self.corrected[:-1], self.corrected[-1]
        u_ff = d.feedforward_nm(self.reference_nm, d.resistance_nm + w)
        target = self.steady_u * (u_ff - d.engine_torque_nm) + self.steady_w * w
        self.feedback_nm = float(self.k @ (xi - target))
        return u_ff - self.feedback_nm

    def sent(self, torque_nm: float) -> None:
        self.last_sent_nm = torque_nm
        self.estimate = self.a_aug @ self.corrected + self.b_aug * (torque_nm - self.design.engine_torque_nm)

    def applied(self, torque_nm: float) -> None:
        """Predict again with the torque the plant reports having applied, if it is not what was
        sent (a report that is not finite is ignored: the prediction keeps the torque sent)."""
        if self.corrected is not None and math.isfinite(torque_nm) and torque_nm != self.last_sent_nm:
            self.sent(torque_nm)

    def damper_torque_estimate_nm(self) -> float:
        """T_1 as the last corrected estimate has it (the discarded modes' share left out)."""
        return self.design.damper_torque_nm + float(self.c_torque @ self.corrected[:-1])
