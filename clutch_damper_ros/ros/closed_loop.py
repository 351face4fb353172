"""`clutch-damper closed-loop`: damper_node and driveline_controller as two processes, as a
launch file would start them; the bag, summary.json and the open/closed-loop figure.

Modes:
- ``lockstep``: the node waits for each command (lockstep: true, real_time_factor 0); the
  result is compared with the in-process loop (`control.closed_loop`) tick by tick, bit for bit;
- ``realtime``: the node paced at real_time_factor 1, commands taken as they come; it starts
  paused and is released once the controller is up, so that the run starts from the same state.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..control.closed_loop import LoopRun, run_closed_loop, tip_in_metrics
from ..control.settings import load_controller_settings
from ..model.parameters import ParameterError, load_parameters
from ..recording import cdr
from ..recording.bag import read_bag
from ..recording.recorder import topic_keys

MODES = ("lockstep", "realtime")


def ros_env() -> dict[str, str]:
    """This process's environment (its own rclpy too) with a domain of its own unless one is set."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return dict(os.environ)


def start_pair(out: Path, controller: str, mode: str, period_ticks: int, duration_s: float, profile: str,
               node_params: tuple[str, ...] = (), controller_params: tuple[str, ...] = (),
               env: dict[str, str] | None = None) -> tuple[subprocess.Popen, subprocess.Popen]:
    """The node (recording under ``out``) and the controller, each its own process."""
    if mode not in MODES:
        raise ParameterError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    env = env or ros_env()
    timing = (["lockstep:=true", "real_time_factor:=0.0"] if mode == "lockstep"
              else ["lockstep:=false", "real_time_factor:=1.0", "start_paused:=true", "stale_command_policy:=hold"])
    node_args = [*timing, f"lockstep_period_ticks:={period_ticks}", f"stop_after_s:={duration_s}",
                 "record.enabled:=true", f"record.path:={out}", *node_params]
    ctl_args = [f"controller:={controller}", f"period_ticks:={period_ticks}", f"demand.profile:={profile}",
                *controller_params]
    node = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args",
                             *(a for p in node_args for a in ("-p", p))], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctl = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.controller_node", "--ros-args",
                            *(a for p in ctl_args for a in ("-p", p))], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return node, ctl


def release_when_connected(timeout_s: float = 60.0) -> None:
    """Realtime mode: un-pause the node once the controller's command publisher is on the graph."""
    import rclpy
    from std_srvs.srv import SetBool

    rclpy.init()
    try:
        probe = rclpy.create_node("clutch_damper_closed_loop")
        client = probe.create_client(SetBool, "clutch_damper/pause")
        end = time.monotonic() + timeout_s
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise RuntimeError("the node's ~/pause service never appeared")
        while time.monotonic() < end and probe.count_publishers("powertrain_cmd") + probe.count_publishers(
                "engine_torque_cmd") == 0:
            rclpy.spin_once(probe, timeout_sec=0.05)
        time.sleep(1.0)  # let both directions match
        future = client.call_async(SetBool.Request(data=False))
        rclpy.spin_until_future_complete(probe, future, timeout_sec=10.0)
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()


def finish_pair(node: subprocess.Popen, ctl: subprocess.Popen, timeout_s: float) -> tuple[int, str, str]:
    try:
        node_out, _ = node.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        node.send_signal(signal.SIGINT)
        node_out, _ = node.communicate(timeout=20)
    if ctl.poll() is None:
        ctl.send_signal(signal.SIGINT)
    try:
        ctl_out, _ = ctl.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        ctl.kill()
        ctl_out, _ = ctl.communicate()
    return node.returncode, node_out, ctl_out


def newest_bag(out: Path) -> Path:
    bags = sorted((p for p in out.glob("clutch_damper_*") if p.is_dir()), key=lambda p: p.stat().st_mtime)
    if not bags:
        raise RuntimeError(f"no bag was written under {out}")
    return bags[-1]


def bag_run(folder: Path) -> tuple[LoopRun, np.ndarray]:
    """The recorded outputs as a LoopRun, and each torque message's publication wall time [s]."""
    keys = topic_keys(folder)
    names = {v: k for k, v in keys.items()}
    torque, turbine, powertrain, wall = {}, {}, {}, {}
    for m in read_bag(folder, {names["torque"], names["torque_turbine"], names["powertrain"]}):
        key = keys[m.topic]
        if key == "powertrain":
            stamp, _, _, _, w, e = cdr.decode_joint_state(m.data)
            powertrain[stamp] = (w[:6], e[0])  # the six inertias (a clutch joint may follow)
        else:
            stamp, _, _, t = cdr.decode_wrench_stamped(m.data)
            (torque if key == "torque" else turbine)[stamp] = t[2]
            if key == "torque":
                wall[stamp] = m.publish_time_ns * 1e-9
    stamps = np.array(sorted(torque), dtype=np.int64)
    run = LoopRun(stamps, np.array([torque[s] for s in stamps]), np.array([turbine[s] for s in stamps]),
                  np.array([powertrain[s][1] for s in stamps]), np.array([powertrain[s][0] for s in stamps]))
    return run, np.array([wall[s] for s in stamps])


def command_delays_ticks(folder: Path, tick_ns: int) -> dict[int, int]:
    """How many ticks after the state it answers each ``powertrain_cmd`` took effect, counted.

    A command arriving at bag time B (the ticks done by then) is applied from the tick starting at
    B; it answers the state stamped S, so it is B - S late (0 in lockstep by construction)."""
    keys = topic_keys(folder)
    names = {v: k for k, v in keys.items()}
    origin, delays = None, {}
    for m in read_bag(folder, {names["torque"], names["powertrain_cmd"]}):
        if keys[m.topic] == "torque":
            if origin is None:
                origin = m.log_time_ns - cdr.decode_wrench_stamped(m.data)[0]
        elif origin is not None:
            late = round((m.log_time_ns - origin - cdr.decode_joint_state(m.data)[0]) / tick_ns)
            delays[late] = delays.get(late, 0) + 1
    return dict(sorted(delays.items()))


def loops_identical(a: LoopRun, b: LoopRun) -> tuple[bool, float]:
    """Bit-for-bit equality of every tick's torques and speeds, and the largest torque deviation."""
    if a.time_ns.shape != b.time_ns.shape or not np.array_equal(a.time_ns, b.time_ns):
        return False, float("inf")
    same = (np.array_equal(a.damper_torque_pump_side_nm, b.damper_torque_pump_side_nm)
            and np.array_equal(a.damper_torque_turbine_side_nm, b.damper_torque_turbine_side_nm)
            and np.array_equal(a.speeds_rad_per_s, b.speeds_rad_per_s)
            and np.array_equal(a.applied_engine_torque_nm, b.applied_engine_torque_nm))
    return same, float(np.max(np.abs(a.damper_torque_pump_side_nm - b.damper_torque_pump_side_nm)))


COMPARED = (("compared/damper_torque", "Damper torque [N·m]: open loop against closed loop"),
            ("compared/engine_speed", "Engine speed [rpm]: open loop against closed loop"),
            ("compared/twist_speed", "Twist speed w_e / G - w_wheels [rpm at the wheels]"))


def compared_view(rrd: Path, bag: Path, open_loop: LoopRun, closed: LoopRun, label: str, ratio: float) -> Path:
    """The Rerun view: the runs compared on the same axes, then the closed loop's own grid (from its bag)."""
    from ..visual.rerun_view import RerunView, frames_from_bag

    frames, status, events, elements = frames_from_bag(bag)
    view = RerunView("save", elements, rrd, recording_name=f"closed loop ({label})", roots=["closed_loop"],
                     comparisons=COMPARED)
    view.log(frames, root="closed_loop")
    view.log_status(status, root="closed_loop")
    for t, text in events:
        view.event(t, text, root="closed_loop")
    common = np.intersect1d(open_loop.time_ns, closed.time_ns)
    a, b = (np.searchsorted(r.time_ns, common) for r in (open_loop, closed))
    rpm = 30.0 / np.pi

    def twist(r: LoopRun, rows) -> np.ndarray:
        w = r.speeds_rad_per_s[rows]
        return (w[:, 0] / ratio - 0.5 * (w[:, 3] + w[:, 4])) * rpm

    t = common * 1e-9
    closed_label = f"closed loop, {label}"
    view.log_compared("compared/damper_torque", t, {"open loop": open_loop.damper_torque_pump_side_nm[a],
                                                   closed_label: closed.damper_torque_pump_side_nm[b]})
    view.log_compared("compared/engine_speed", t, {"open loop": open_loop.speeds_rad_per_s[a, 0] * rpm,
                                                  closed_label: closed.speeds_rad_per_s[b, 0] * rpm})
    view.log_compared("compared/twist_speed", t, {"open loop": twist(open_loop, a), closed_label: twist(closed, b)})
    view.close()
    return rrd


def run(out: Path, controller: str = "anti_jerk", mode: str = "lockstep", period_ticks: int = 1,
        duration_s: float = 0.6, profile: str = "tip_in", figure: bool = True, quiet: bool = False,
        rerun: bool = False, node_params: tuple[str, ...] = (), schedule_file: Path | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    # the in-process twin gets the node's parameters too (a key the file lacks is refused here)
    plant = load_parameters(overrides=[p.replace(":=", "=", 1) for p in node_params])
    schedule = str(Path(schedule_file).resolve()) if schedule_file else ""
    settings = load_controller_settings(overrides={"controller": controller, "period_ticks": period_ticks,
                                                   "demand.profile": profile, "schedule_file": schedule})
    settings.build(plant)  # a bad schedule is refused here, before any process starts
    node, ctl = start_pair(out, controller, mode, period_ticks, duration_s, profile, node_params,
                           (f"schedule_file:={schedule}",) if schedule else ())
    try:
        if mode == "realtime":
            release_when_connected()
        code, node_out, ctl_out = finish_pair(node, ctl, timeout_s=120.0 + 20 * duration_s)
    finally:  # never leave the pair running behind an error
        for proc in (node, ctl):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    if code != 0:
        raise RuntimeError(f"damper_node exited with {code}:\n{node_out[-2000:]}\n{ctl_out[-2000:]}")
    folder = newest_bag(out)
    recorded, wall = bag_run(folder)
    step = settings.profile(plant).steps[1]  # the tip-in
    controller_in_process = settings.build(plant)
    in_process = run_closed_loop(plant, controller_in_process, period_ticks, duration_s)
    open_loop = run_closed_loop(plant, load_controller_settings(overrides={"controller": "open_loop",
                                "demand.profile": profile}).build(plant), 1, duration_s)
    identical, deviation = loops_identical(recorded, in_process)
    if mode == "realtime":  # no t = 0 state and no in-process twin: compare the shared ticks
        common = np.intersect1d(recorded.time_ns, in_process.time_ns)
        deviation = float(np.max(np.abs(recorded.damper_torque_pump_side_nm[np.searchsorted(recorded.time_ns, common)]
                                        - in_process.damper_torque_pump_side_nm[np.searchsorted(in_process.time_ns, common)])))
    # the loop's own pace, from the first tick to the last (not the controller's start-up before it)
    first = 1 if mode == "lockstep" else 0
    span = wall[-1] - wall[first] if wall.size > first + 1 else float("nan")
    simulated = (recorded.time_ns[-1] - recorded.time_ns[first]) * 1e-9
    summary = {
        "mode": mode, "controller": controller, "period_ticks": period_ticks, "profile": profile,
        "duration_s": duration_s, "bag": str(folder),
        "closed_loop": tip_in_metrics(recorded, step.time_s, step.engine_torque_nm),
        "open_loop": tip_in_metrics(open_loop, step.time_s, step.engine_torque_nm),
        "in_process_closed_loop": tip_in_metrics(in_process, step.time_s, step.engine_torque_nm),
        "identical_to_in_process": bool(identical),
        "max_torque_deviation_from_in_process_nm": deviation,
        "real_time_factor": simulated / span if span > 0 else float("nan"),
        "round_trips_per_s": (simulated / (period_ticks * 1e-3)) / span if span > 0 else float("nan"),
        "gains": controller_in_process.gains(step.gear),
        "command_delay_ticks": {str(k): v for k, v in command_delays_ticks(
            folder, int(round(1e9 / plant["publish_rate_hz"]))).items()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figure:
        from ..visual.figures import closed_loop_figure

        summary["figure"] = str(closed_loop_figure(open_loop, recorded, plant, f"{controller}, {mode}",
                                                   out / "closed_loop.png"))
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if rerun:
        summary["rerun"] = str(compared_view(out / "closed_loop.rrd", folder, open_loop, recorded,
                                             f"{controller}, {mode}", plant.overall_ratio(step.gear)))
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not quiet:
        c, o = summary["closed_loop"], summary["open_loop"]
        print(f"closed loop ({controller}, {mode}, period {period_ticks}): peak {c['peak_damper_torque_nm']:.1f} N*m, "
              f"90 % after {c['time_to_90_percent_s']:.3f} s, residual {c['residual_peak_to_peak_nm']:.2f} N*m; "
              f"open loop: {o['peak_damper_torque_nm']:.1f} N*m, {o['time_to_90_percent_s']:.3f} s, "
              f"{o['residual_peak_to_peak_nm']:.2f} N*m")
        print(f"commands applied this many ticks after the state they answer: {summary['command_delay_ticks']}")
        print(f"identical to the in-process loop: {identical} (max deviation {deviation:.3g} N*m); "
              f"real-time factor {summary['real_time_factor']:.2f}; wrote {out / 'summary.json'}")
    return summary
