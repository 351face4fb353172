"""A built-in scenario run tick by tick, as the node runs it, written to a bag (no ROS import).

The bag has the node's topics and types (``/clock`` included, as for a node on its own clock),
so replay, re-simulation and the Rerun view treat it like a node's bag.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..runs.live import LiveRun
from ..model.parameters import Parameters
from ..inputs.scenarios import Scenario
from . import cdr
from .recorder import DIVERGENCE_EVENT, Recorder, RecordSettings, TickEncoder


def offline_diagnostics(live: LiveRun, stamp_ns: int, ticks: int, resets: int) -> bytes:
    sim = live.sim
    values = (("simulated time [s]", f"{sim.time_s:.6f}"), ("real-time factor requested", "0 (offline)"),
              ("solves per step", f"{sim.statistics()['mean_solves_per_step']:.3f}"), ("gear", str(sim.gear)),
              ("ticks", str(ticks)), ("integrator divergences (reset)", str(resets)))
    return cdr.encode_diagnostic_array(stamp_ns, [cdr.Status(0, "clutch_damper: simulation", "offline run",
                                                             "clutch_damper_ros", values)])


def record_scenario(params: Parameters, folder: Path, source: str = "clutch-damper simulate",
                    progress: Callable[[float, float], None] | None = None, scenario: Scenario | None = None) -> Recorder:
    """Run ``scenario`` (default: ``params['scenario']``, a built-in one or a profile) to its
    end into a bag at ``folder``.  A write error (a full disk) ends the run there: the
    recorder's ``error`` says why, and the bag keeps what was flushed before (the caller must
    check it)."""
    live = LiveRun(params, scenario)
    if live.scenario is None:
        raise ValueError("record_scenario needs a scenario (the parameter 'scenario' is none)")
    recorder = Recorder(RecordSettings.from_parameters(params, folder), params, source, threaded=False)
    encoder = TickEncoder(live.coil_names, live.clutch is not None, live.body_names)
    tick_ns = int(round(1e9 / params["publish_rate_hz"]))
    flush_ns = int(params["record.flush_interval_s"] * 1e9)
    bag_ns, next_flush, next_diagnostics, ticks = 0, flush_ns, 1_000_000_000, 0
    try:
        while not live.scenario_done and recorder.error is None:
            inputs = live.scenario_inputs()
            recorder.applied(bag_ns, live.time_ns, inputs)
            trouble = live.tick(inputs)
            bag_ns += tick_ns
            if trouble is not None:
                recorder.event(bag_ns, DIVERGENCE_EVENT)
                continue
            ticks += 1
            turbine, elements, powertrain, clock = encoder.rest(live)
            recorder.put("torque", bag_ns, encoder.damper_torque(live))
            recorder.put("torque_turbine", bag_ns, turbine)
            recorder.put("elements", bag_ns, elements)
            recorder.put("powertrain", bag_ns, powertrain)
            recorder.put("clock", bag_ns, clock)
            if bag_ns >= next_diagnostics:
                recorder.put("diagnostics", bag_ns, offline_diagnostics(live, recorder.origin_ns + bag_ns, ticks,
                                                                        live.divergences))
                next_diagnostics += 1_000_000_000
            if bag_ns >= next_flush:
                recorder.flush()
                next_flush += flush_ns
                if progress is not None:
                    progress(live.sim.time_s, live.scenario.duration_s)
    finally:
        recorder.close()
    if progress is not None:
        progress(live.sim.time_s, live.scenario.duration_s)
    return recorder
