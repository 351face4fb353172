"""The simulation thread's loop of damper_node: real-time pacing (or as fast as possible),
pause, reset, the stop conditions, and lockstep (each command releases one period of ticks and
the node waits at the state it must answer).  A mixin of ``DamperNode``: the wiring (publishers,
subscribers, services, parameters) is in node.py, the pacing here."""

from __future__ import annotations

import os
import threading
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError

from ..recording.recorder import rejected_message
from ..runs.live import TickInputs


class PacedLoop:
    """``_run`` is the simulation thread's target (node.py starts it)."""

    # --- lockstep ----------------------------------------------------------------------------
    def _wait_here(self, publish: bool) -> None:
        """The state now is the one the next command must answer; publish it (at t = 0 and after
        a reset: recorded, as the bag's first message of the run)."""
        offered_to = self._subscriber_counts()  # before publishing: a subscriber matched in between gets it again
        with self.sim_lock:
            if publish:
                self._publish_outputs(time.monotonic(), record=True)
            self._awaited_ns = self.live.time_ns
        self._offered_to = offered_to
        self._waiting_since = time.monotonic()
        self._timeout_warned = False

    def _await_release(self) -> TickInputs | None:
        """The inputs of the next period, or None after a few ms without a command (the caller
        loops: pause, reset and shutdown stay responsive, and simulated time stays put)."""
        waited_from = time.monotonic()
        release = self.releases.take(0.005)
        now = time.monotonic()
        if self._lockstep_time["periods"]:  # not the wait for the controller to start
            self._lockstep_time["waiting"] += now - waited_from
        if release is None:
            counts = self._subscriber_counts()
            joined = tuple(c > o for c, o in zip(counts, self._offered_to))
            if any(joined):
                # a controller (re)joined an output topic, or matched it after the state was
                # published: offer that topic's state again (not recorded); the others' subscribers
                # have it already
                with self.sim_lock:
                    self._publish_outputs(now, record=False, topics=joined)
                self.stats["lockstep: state offered again to a new subscriber"] += 1
            self._offered_to = counts
            waited = now - self._waiting_since if self._waiting_since is not None else 0.0
            if waited > self.params["lockstep_timeout_s"] and not self._timeout_warned:
                self._timeout_warned = True
                self.get_logger().warn(self._waiting_text(now))
            return None
        if release.answers_ns is not None and release.answers_ns != self._awaited_ns:
            why = (f"powertrain_cmd answers t = {release.answers_ns * 1e-9:.6f} s, the node waits at "
                   f"t = {self._awaited_ns * 1e-9:.6f} s: refused")
            self.gate.rejected["powertrain_cmd: answers another state"] += 1
            self.get_logger().warn(why, throttle_duration_sec=1.0)
            if self.recorder is not None:
                self.recorder.put("rejected", self.bag_time_ns, rejected_message("powertrain_cmd", why, release.answers_ns,
                                                                              time.time_ns()))
            return None
        self._waiting_since = None
        self._lockstep_time["periods"] += 1
        return TickInputs(release.engine_torque_nm, release.resistance_torque_nm, release.gear, release.clutch,
                          release.pedal)

    def _subscriber_counts(self) -> tuple[int, ...]:
        """Matched subscriptions of every output topic a controller may answer from, in the
        order of ``_publish_outputs``' ``topics``."""
        return tuple(p.get_subscription_count() for p in (self.pub_torque, self.pub_torque_turbine,
                                                          self.pub_elements, self.pub_powertrain, self.pub_clock))

    def _waiting_text(self, now: float) -> str:
        waited = now - self._waiting_since if self._waiting_since is not None else 0.0
        return (f"lockstep: waiting {waited:.1f} s for engine_torque_cmd or powertrain_cmd answering "
                f"t = {self._awaited_ns * 1e-9:.6f} s; simulated time does not advance")

    def _realtime_priority(self) -> None:
        """SCHED_FIFO for this thread when ``realtime_priority`` > 0 and the run is paced in real
        time (needs CAP_SYS_NICE / root).  Never as fast as possible: that thread never sleeps."""
        priority = self.params["realtime_priority"]
        if priority <= 0 or self.params["real_time_factor"] == 0.0:
            return
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(priority))
            self.get_logger().info(f"simulation thread at SCHED_FIFO priority {priority}")
        except (OSError, AttributeError) as exc:
            self.get_logger().warn(f"realtime_priority {priority} not granted ({exc}); running at normal priority")

    def _run(self) -> None:
        self._realtime_priority()
        tick_sim_s = 1.0 / self.params["publish_rate_hz"]
        origin_wall, origin_sim = time.monotonic(), self.live.sim.time_s
        target: float | None = None
        period_ticks = self.params["lockstep_period_ticks"]
        ticks_left, period_inputs = 0, None
        if self.lockstep:
            self._wait_here(publish=True)
        while rclpy.ok() and not self.finished.is_set():
            if self.paused.is_set():
                time.sleep(0.005)
                origin_wall, origin_sim = time.monotonic(), self.live.sim.time_s
                target = None
                continue
            if self.reset_requested.is_set():
                with self.sim_lock:
                    if self.view is not None:
                        self._flush_view()
                        self._view_event("reset (~/reset)")
                    self.live.build()
                    self.gate.reset()
                    self._pending_event = "reset"
                self.reset_requested.clear()
                origin_wall, origin_sim = time.monotonic(), self.live.sim.time_s
                target = None
                if self.lockstep:
                    self.releases.clear()
                    ticks_left = 0
                    with self.sim_lock:
                        if self.recorder is not None:  # the reset, then the state the node waits at
                            self.recorder.event(self.bag_time_ns, "reset")
                            self._pending_event = None
                    self._wait_here(publish=True)
            if self.lockstep and ticks_left == 0:
                try:
                    period_inputs = self._await_release()
                except RCLError:
                    if self.context.ok():
                        raise
                    break  # shut down while waiting
                if period_inputs is None:
                    continue
                ticks_left = period_ticks
            if target is not None:
                self.lateness.add(time.monotonic() - target)
            try:
                started = time.monotonic()
                self._tick(period_inputs)
                if self.lockstep:
                    self._lockstep_time["ticking"] += time.monotonic() - started
                    ticks_left -= 1
                    if ticks_left == 0:
                        self._wait_here(publish=False)
            except RCLError:
                if self.context.ok():
                    raise
                break  # SIGINT/SIGTERM shut the context down mid-tick: stop quietly, main() closes the bag
            stop_after = self.params["stop_after_s"]
            if self.live.scenario_done or (stop_after > 0.0 and self.live.sim.time_s >= stop_after - 1e-9):
                self.finished.set()
                break
            rtf = self.params["real_time_factor"]
            if rtf > 0.0:
                target = origin_wall + (self.live.sim.time_s - origin_sim) / rtf
                delay = target - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                elif delay < -tick_sim_s / rtf:
                    self.stats["step overruns"] += 1
                    if delay < -0.1:  # far behind: do not burst to catch up, re-anchor instead
                        origin_wall, origin_sim = time.monotonic(), self.live.sim.time_s
                        target = None
