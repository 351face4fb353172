"""The input scenarios: what drives the model over time (doc/model.md s5)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..model.parameters import Parameters
from ..units import rpm_to_rad_per_s
from .profiles import Profile, load_profile


@dataclass(frozen=True)
class TorqueStep:
    """From ``time_s`` on, the engine torque is ``engine_torque_nm`` and the gear ``gear``."""

    time_s: float
    engine_torque_nm: float
    gear: int


def step_at(steps: tuple[TorqueStep, ...], time_s: float) -> TorqueStep | None:
    """The step in force at ``time_s`` (the last one started), None before the first."""
    current = None
    for step in steps:
        if time_s + 1e-12 >= step.time_s:
            current = step
    return current


@dataclass(frozen=True)
class Bench:
    """Test bench: both damper sides driven (doc/model.md s1, s5 exp. 2).

    theta_t = w t and theta_p = theta_t + mean - amplitude cos(2 pi f t): a sinusoidal wind-up
    starting at rest, at a held mean speed w.
    """

    speed_rad_per_s: float
    amplitude_rad: float
    mean_windup_rad: float
    frequency_hz: float
    cycles: int
    harmonics: tuple[tuple[float, float], ...] = ()  # a measured stroke's Fourier series on top (cos, sin of k f)


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    initial_vehicle_speed_m_per_s: float = 0.0
    initial_gear: int = 0
    steps: tuple[TorqueStep, ...] = field(default_factory=tuple)
    bench: Bench | None = None
    profile: Profile | None = None  # inputs from a file (profiles.py) instead of steps
    # the engine's own torque (model/engine.py) whatever engine.model says; its speed at the
    # start (neutral only: in gear the vehicle speed sets it) and when its start is requested
    combustion: bool = False
    initial_engine_speed_rad_per_s: float | None = None
    key_on_s: float | None = None
    pulsation: bool = False  # the firing pulsation (engine.orders) on, whatever engine.pulsation says
    # the clutch's engagement (0 open ... 1 closed) and the pedal (of full load) against time:
    # (t, value) points, linear between them, held beyond; none: closed, and the torque commands
    clutch: tuple[tuple[float, float], ...] = ()
    pedal: tuple[tuple[float, float], ...] = ()

    def engagement_at(self, t: float) -> float:
        return _between(self.clutch, t) if self.clutch else 1.0

    def pedal_at(self, t: float) -> float | None:
        return _between(self.pedal, t) if self.pedal else None


def _between(points: tuple[tuple[float, float], ...], t: float) -> float:
    times = [p[0] for p in points]
    values = [p[1] for p in points]
    if t <= times[0]:
        return values[0]
    for (t0, v0), (t1, v1) in zip(points, points[1:]):
        if t <= t1:
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0) if t1 > t0 else v1
    return values[-1]


def from_profile(params: Parameters, path, duration_s: float | None = None) -> Scenario:
    """A scenario driven by an input profile file (profiles.py; ProfileError if it is bad)."""
    profile = load_profile(path, params)

    def points(values) -> tuple[tuple[float, float], ...]:
        return tuple(zip(profile.time_s.tolist(), values.tolist())) if values is not None else ()

    engine_rpm = profile.initial_engine_speed_rpm
    return Scenario(
        name=f"profile:{profile.name}",
        duration_s=duration_s if duration_s is not None else profile.duration_s,
        initial_vehicle_speed_m_per_s=profile.initial_vehicle_speed_m_per_s,
        initial_gear=profile.initial_gear,
        profile=profile,
        clutch=points(profile.clutch), pedal=points(profile.pedal), combustion=profile.pedal is not None,
        initial_engine_speed_rad_per_s=None if engine_rpm is None else rpm_to_rad_per_s(engine_rpm),
    )


def paper_step(params: Parameters, duration_s: float | None = None) -> Scenario:
    """Experiment 1 (Figs. 6-8): rolling steadily in the scenario gear, then a torque step."""
    v = params.values
    gear = v["paper_step.gear"]
    params.overall_ratio(gear)  # unknown gear -> ValueError now, not mid-run
    return Scenario(
        name="paper_step",
        duration_s=duration_s if duration_s is not None else v["paper_step.duration_s"],
        initial_vehicle_speed_m_per_s=v["paper_step.initial_vehicle_speed_m_per_s"],
        initial_gear=gear,
        steps=(
            TorqueStep(0.0, v["paper_step.engine_torque_before_nm"], gear),
            TorqueStep(v["paper_step.step_time_s"], v["paper_step.engine_torque_after_nm"], gear),
        ),
    )


def tip_in_tip_out(params: Parameters, duration_s: float | None = None) -> Scenario:
    """The paper's run, then a tip-out to a negative (coast) torque: both directions of the spring
    (doc/model.md s6).  Same start and tip-in as ``paper_step``; ``tip_out.*`` gives the rest."""
    base = paper_step(params)
    v = params.values
    tip_out = TorqueStep(v["tip_out.time_s"], v["tip_out.engine_torque_nm"], base.initial_gear)
    return Scenario(
        name="tip_in_tip_out",
        duration_s=duration_s if duration_s is not None else v["tip_out.duration_s"],
        initial_vehicle_speed_m_per_s=base.initial_vehicle_speed_m_per_s,
        initial_gear=base.initial_gear,
        steps=base.steps + (tip_out,),
    )


def bench_hysteresis(
    params: Parameters,
    engine_speed_rad_per_s: float | None = None,
    amplitude_rad: float | None = None,
    frequency_hz: float | None = None,
    mean_windup_rad: float | None = None,
    cycles: int | None = None,
) -> Scenario:
    """Experiment 2 (Figs. 9-10) on a test bench; unset arguments come from ``bench.*``."""
    v = params.values
    bench = Bench(
        speed_rad_per_s=v["bench.engine_speed_rad_per_s"] if engine_speed_rad_per_s is None else engine_speed_rad_per_s,
        amplitude_rad=v["bench.amplitude_rad"] if amplitude_rad is None else amplitude_rad,
        mean_windup_rad=v["bench.mean_windup_rad"] if mean_windup_rad is None else mean_windup_rad,
        frequency_hz=v["bench.frequency_hz"] if frequency_hz is None else frequency_hz,
        cycles=v["bench.cycles"] if cycles is None else cycles,
    )
    return Scenario(name="bench_hysteresis", duration_s=bench.cycles / bench.frequency_hz, bench=bench)


def engine_start(params: Parameters, duration_s: float | None = None) -> Scenario:
    """In neutral, from rest: the key turned at ``engine_start.key_on_s``, the starter cranking,
    firing from engine.firing_speed_rpm, the idle governor taking it to idle."""
    v = params.values
    return Scenario(name="engine_start", duration_s=duration_s or v["engine_start.duration_s"], initial_gear=0,
                    combustion=True, initial_engine_speed_rad_per_s=0.0, key_on_s=v["engine_start.key_on_s"])


def idle(params: Parameters, duration_s: float | None = None) -> Scenario:
    """In neutral, idling at engine.idle_speed_rpm under the governor, no demand, with the
    firing pulsation on (engine.orders, amplitudes_nm)."""
    v = params.values
    return Scenario(name="idle", duration_s=duration_s or v["idle.duration_s"], initial_gear=0, combustion=True,
                    initial_engine_speed_rad_per_s=rpm_to_rad_per_s(v["engine.idle_speed_rpm"]), pulsation=True)


def launch(params: Parameters, duration_s: float | None = None, clutch_time_s: float | None = None,
           pedal: float | None = None, pedal_time_s: float | None = None) -> Scenario:
    """From standstill in ``launch.gear``, the engine idling under its governor and the clutch
    open: from ``launch.start_s`` the pedal ramps 0 -> ``pedal`` over ``pedal_time_s`` and,
    ``launch.clutch_delay_s`` later, the engagement 0 -> 1 over ``clutch_time_s`` (unset
    arguments from ``launch.*``)."""
    v = params.values
    gear = v["launch.gear"]
    params.overall_ratio(gear)
    start = v["launch.start_s"]
    bite = start + v["launch.clutch_delay_s"]
    clutch_time = v["launch.clutch_time_s"] if clutch_time_s is None else clutch_time_s
    pedal_to = v["launch.pedal"] if pedal is None else pedal
    pedal_time = v["launch.pedal_time_s"] if pedal_time_s is None else pedal_time_s
    return Scenario(name="launch", duration_s=duration_s or v["launch.duration_s"], initial_gear=gear, combustion=True,
                    initial_engine_speed_rad_per_s=rpm_to_rad_per_s(v["engine.idle_speed_rpm"]),
                    clutch=((0.0, 0.0), (bite, 0.0), (bite + clutch_time, 1.0)),
                    pedal=((0.0, 0.0), (start, 0.0), (start + pedal_time, pedal_to)))


def stall(params: Parameters, duration_s: float | None = None) -> Scenario:
    """The launch's start with the clutch let in over ``stall.clutch_time_s`` and no pedal."""
    v = params.values
    base = launch(params, duration_s or v["stall.duration_s"], clutch_time_s=v["stall.clutch_time_s"], pedal=0.0)
    return replace(base, name="stall")


def idle_in_gear(params: Parameters, duration_s: float | None = None) -> Scenario:
    """Idling in ``launch.gear`` at standstill with the clutch open, the firing pulsation on."""
    v = params.values
    gear = v["launch.gear"]
    params.overall_ratio(gear)
    return Scenario(name="idle_in_gear", duration_s=duration_s or v["idle.duration_s"], initial_gear=gear,
                    combustion=True, initial_engine_speed_rad_per_s=rpm_to_rad_per_s(v["engine.idle_speed_rpm"]),
                    pulsation=True, clutch=((0.0, 0.0),), pedal=((0.0, 0.0),))


def named(params: Parameters, name: str, duration_s: float | None = None, profile=None) -> Scenario:
    """A scenario by name: paper_step, tip_in_tip_out, hysteresis (or bench_hysteresis: the
    test bench), or profile (the file ``profile``; ProfileError if it is bad).  ``duration_s``
    overrides the scenario's own."""
    if name == "paper_step":
        return paper_step(params, duration_s)
    if name == "tip_in_tip_out":
        return tip_in_tip_out(params, duration_s)
    if name in ("hysteresis", "bench_hysteresis"):
        scenario = bench_hysteresis(params)
        return scenario if duration_s is None else replace(scenario, duration_s=duration_s)
    if name == "profile":
        return from_profile(params, profile, duration_s)
    if name == "engine_start":
        return engine_start(params, duration_s)
    if name == "idle":
        return idle(params, duration_s)
    if name in SCENARIOS_WITH_CLUTCH:
        if params.driveline.clutch is None:  # without one the engine is tied to the wheels at standstill
            raise ValueError(f"scenario {name!r} lets a clutch in, and driveline.stages has no stage of kind "
                             f"clutch: {', '.join(params['driveline.stages'])}")
        return SCENARIOS_WITH_CLUTCH[name](params, duration_s)
    raise ValueError(f"unknown scenario {name!r}: paper_step, tip_in_tip_out, hysteresis, engine_start, idle, "
                     f"idle_in_gear, launch, stall or profile")


SCENARIOS_WITH_CLUTCH = {"launch": launch, "stall": stall, "idle_in_gear": idle_in_gear}



