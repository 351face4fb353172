"""A scenario run from its initial state to its end, in chunks (no ROS import).

``ScenarioRun.chunks()`` yields the recorded rows a chunk at a time, so that a long run can be
streamed to disk with flat memory (recording/table.py); ``run_scenario`` collects them.

Inputs: a scenario's torque steps change at the nearest integrator step; a profile's columns
come per step (profiles.py).  A gear change goes through ``GearShift`` (torque cut,
synchroniser, re-engagement) a publish tick at a time, as in the node.
"""

from __future__ import annotations

import time
from typing import Callable, Iterator


from ..model.clutch import clutch_for
from ..model.engine import engine_for, engine_tick
from ..model.gearshift import GearShift
from .live import steps_per_tick
from ..model.parameters import Parameters
from ..inputs.scenarios import Scenario
from ..model.simulation import Result, Simulation

DEFAULT_CHUNK_S = 1.0


class ScenarioRun:
    """One run of ``scenario``; iterate :meth:`chunks` once.  ``wall_time_s``: the time spent
    computing the chunks, not what the consumer spends between them."""

    def __init__(self, params: Parameters, scenario: Scenario, record_interval_s: float | None = None,
                 chunk_s: float = DEFAULT_CHUNK_S):
        self.params = params
        self.scenario = scenario
        self.sim = Simulation(params)
        h = self.sim.time_step_s
        self.total_steps = int(round(scenario.duration_s / h))
        self.record_every = max(1, int(round((record_interval_s or h) / h)))
        self.chunk_steps = max(self.record_every, int(round(chunk_s / h)))
        self.steps_per_tick = steps_per_tick(params)
        self.wall_time_s = 0.0
        sim = self.sim
        sim.start(scenario)
        self.shift = GearShift(sim, self.steps_per_tick * h, shift_time_s=params["shift_time_s"])
        # input changes, as step indices: torque steps, and the profile's gear changes
        if scenario.profile is not None:
            self._changes = [(int(round(t / h)), None, gear)
                             for t, gear in scenario.profile.gear_changes(scenario.duration_s)]
        else:
            self._changes = [(int(round(s.time_s / h)), s.engine_torque_nm, s.gear) for s in scenario.steps]
        self._changes.sort(key=lambda c: c[0])
        self._commanded = 0.0
        self.engine = engine_for(params, scenario)
        self.clutch = clutch_for(sim, scenario)

    def _next_change(self, at: int) -> int:
        return min((c[0] for c in self._changes if c[0] > at), default=self.total_steps)

    def _apply_changes(self, at: int) -> None:
        for step, torque, gear in self._changes:
            if step == at:
                if torque is not None:
                    self._commanded = torque
                if gear is not None and gear != (self.shift.target if self.shift.shifting else self.sim.gear):
                    self.shift.request(gear)

    def chunks(self, progress: Callable[[float, float], None] | None = None) -> Iterator[Result]:
        """The recorded rows, a chunk (``chunk_s`` of simulated time, at most) at a time; the
        last chunk ends with the final state."""
        sim, scenario, profile = self.sim, self.scenario, self.scenario.profile
        h, every, total = sim.time_step_s, self.record_every, self.total_steps
        # a shift's last tick may run past the chunk's end: room for one tick more
        buf = sim.record_buffers((self.chunk_steps + self.steps_per_tick) // every + 3)
        start = time.perf_counter()
        at, chunk_end = 0, min(self.chunk_steps, total)
        if scenario.bench is None:
            self._apply_changes(0)
        while at < total or total == 0:
            if total == 0:
                sim.advance(0, buf, every, record_last=True)
                break
            if scenario.bench is None and at > 0:
                self._apply_changes(at)
            shifting = self.shift.shifting or self.shift.phase == "ramp"
            clutch = self.clutch
            clutch_moves = clutch is not None and (bool(scenario.clutch) or not clutch.locked or sim.clutch_cannot_hold)
            if shifting or self.engine is not None or clutch_moves:  # a tick at a time, as the node does
                n = min(self.steps_per_tick, self._next_change(at) - at)  # never past an input change
                commanded = self._commanded
                if profile is not None:
                    commanded, sim.extra_resistance_nm = profile.over(at * h, n * h)
                commanded = self.shift.engine_torque(commanded)
                if self.engine is not None:
                    commanded = engine_tick(self.engine, scenario, sim, commanded, n * h,
                                            clutch.engine_speed if clutch is not None else None, scenario.pedal_at(at * h))
                if clutch is not None:
                    clutch.tick(commanded, scenario.engagement_at(at * h), n, buf, every, record_last=(at + n == total))
                else:
                    sim.engine_torque_nm = commanded
                    sim.advance(n, buf, every, record_last=(at + n == total))
            else:
                n = min(chunk_end, self._next_change(at)) - at
                if profile is not None:
                    torque, resistance = profile.per_step(at, n, h)
                    sim.advance(n, buf, every, record_last=(at + n == total), torque_per_step=torque,
                                resistance_per_step=resistance)
                else:
                    sim.engine_torque_nm = self._commanded
                    sim.advance(n, buf, every, record_last=(at + n == total))
                n = sim.last_steps  # fewer where the locked clutch could not hold: slipping from there
            at += n
            if at >= chunk_end or at == total:
                part = buf.to_result(sim, scenario.name, self.wall_time_s + time.perf_counter() - start)
                self.wall_time_s = part.wall_time_s  # the run's own time: not what the consumer spends
                yield part
                start = time.perf_counter()
                buf.rows = 0
                chunk_end = min(chunk_end + self.chunk_steps, total)
                if progress is not None:
                    progress(sim.time_s, scenario.duration_s)
        if total == 0:
            self.wall_time_s = time.perf_counter() - start
            yield buf.to_result(sim, scenario.name, self.wall_time_s)


def run_scenario(
    params: Parameters,
    scenario: Scenario,
    record_interval_s: float | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """Run ``scenario`` from its initial state; record every ``record_interval_s`` (default: every step)."""
    run = ScenarioRun(params, scenario, record_interval_s, chunk_s=0.05)
    parts = list(run.chunks(progress))
    result = Result.concatenate(parts)
    result.wall_time_s = run.wall_time_s
    return result
