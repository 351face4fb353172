"""A run's topics, their bytes, and the recorder that writes them from a background thread.

No ROS import: the node and `clutch-damper simulate --record` use the same topics, encoders
and recorder, so both bags are read the same way.

Bag time (MCAP log_time) is simulated time, anchored at the wall clock when the recording
started and running on across resets (what rosbag2 records on a simulated clock); header stamps
are the simulation's own time.  publish_time is the wall clock at publication (or, for
commands, at their arrival); offline it equals log_time.

Recorded besides the published topics:
- the commands as received (``engine_torque_cmd``, ``resistance_torque_cmd``, ``gear_cmd``,
  ``powertrain_cmd``, ``clutch_cmd``, ``pedal_cmd``);
- ``/clutch_damper/rejected_commands`` (diagnostic_msgs/DiagnosticStatus): one per command the
  input gate refused or changed, name = topic, message = why, values = value and arrival time;
- ``/clutch_damper/applied_inputs`` (sensor_msgs/JointState): the inputs handed to the model,
  whenever they change, stamped with the tick's start; names ``engine_torque_cmd``,
  ``resistance_torque_cmd`` and, once a gear, a clutch engagement or a pedal was requested,
  ``gear_cmd``, ``clutch_cmd`` and ``pedal_cmd`` (positions = values);
- ``/clutch_damper/events`` (std_msgs/String): ``reset`` (~/reset, before the first tick after
  it), ``reset (integrator divergence)`` (after the tick that diverged and published nothing)
  and ``parameters`` + the new YAML (before the first tick that uses them).
Re-simulation (`replay --resimulate`) needs only these and the parameters in the metadata.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__, cache_dir
from ..model.parameters import Parameters
from . import cdr
from .bag import CHUNK_SIZE_BYTES, BagError, BagWriter, qos_profile

DAMPER_FRAME = "damper"
INERTIA_NAMES = ("engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle")
NODE_NAMESPACE = "/clutch_damper"

WRENCH = "geometry_msgs/msg/WrenchStamped"
JOINTS = "sensor_msgs/msg/JointState"

# (key, default resolved name, type): the node passes the names it resolved (namespaces, remaps)
OUTPUT_TOPICS = (
    ("torque", "/damper/torque", WRENCH),
    ("torque_turbine", "/damper/torque_turbine_side", WRENCH),
    ("elements", "/damper/elements", JOINTS),
    ("powertrain", "/powertrain/joint_states", JOINTS),
    ("clock", "/clock", "rosgraph_msgs/msg/Clock"),
    ("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
)
COMMAND_TOPICS = (
    ("engine_torque_cmd", "/engine_torque_cmd", "std_msgs/msg/Float64"),
    ("resistance_torque_cmd", "/resistance_torque_cmd", "std_msgs/msg/Float64"),
    ("gear_cmd", "/gear_cmd", "std_msgs/msg/Int32"),
    ("powertrain_cmd", "/powertrain_cmd", JOINTS),  # several inputs at once, stamped (lockstep, doc/closed-loop.md)
    ("clutch_cmd", "/clutch_cmd", "std_msgs/msg/Float64"),  # engagement 0 open ... 1 closed (model/clutch.py)
    ("pedal_cmd", "/pedal_cmd", "std_msgs/msg/Float64"),  # 0 ... 1 of full load, in place of the torque
)
RECORD_TOPICS = (
    ("rejected", f"{NODE_NAMESPACE}/rejected_commands", "diagnostic_msgs/msg/DiagnosticStatus"),
    ("applied", f"{NODE_NAMESPACE}/applied_inputs", JOINTS),
    ("events", f"{NODE_NAMESPACE}/events", "std_msgs/msg/String"),
)
ALL_TOPICS = OUTPUT_TOPICS + COMMAND_TOPICS + RECORD_TOPICS
COMPARED_TOPICS = ("torque", "torque_turbine", "elements", "powertrain")  # re-simulation checks these
DIVERGENCE_EVENT = "reset (integrator divergence)"  # after the tick that diverged; "reset" = ~/reset


def profile_metadata(params: Parameters) -> dict[str, str]:
    """A profile run's profile itself (its file's name, text and SHA-256), so that the bag
    re-simulates wherever it is and whatever became of the file (``profile.path`` is recorded as
    given: relative, it meant the node's working directory)."""
    import hashlib

    if params["scenario"] != "profile":
        return {}
    from ..inputs.profiles import ProfileError, resolve_profile_path

    try:
        path = resolve_profile_path(params["profile.path"])
        text = path.read_text(encoding="utf-8")
    except (ProfileError, OSError, UnicodeDecodeError):
        return {}  # the run itself would have refused it
    return {"profile_name": path.name, "profile_text": text,
            "profile_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest()}


def _profile_from_bag(run: dict[str, str]) -> Path:
    """The bag's own copy of its profile, written once under the user's cache by its SHA-256."""
    import hashlib
    import os

    text = run["profile_text"]
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if digest != run.get("profile_sha256", digest):
        raise BagError("the bag's profile does not match its recorded SHA-256: the bag is damaged")
    base = cache_dir() / "profiles" / digest
    path = base / Path(run.get("profile_name", "profile.csv")).name
    if not path.is_file():
        base.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
        partial.write_text(text, encoding="utf-8")
        partial.replace(path)
    return path


def recorded_run(folder) -> tuple[dict[str, str], Parameters]:
    """The ``clutch_damper_ros`` metadata of a bag and its parameters, validated as at load.
    A bag recorded before a key existed gets the value that meant what its run did
    (model.parameters.ADDED_KEYS); ``run["added_keys"]`` lists them."""
    import yaml

    from ..model.parameters import parse_parameters, with_added_keys
    from .bag import read_run_metadata

    run = read_run_metadata(folder)
    document, added = with_added_keys(yaml.safe_load(run["parameters"]))
    run = {**run, "added_keys": ", ".join(added)}
    params = parse_parameters(document, f"{folder} (recorded parameters)")
    if params["scenario"] == "profile" and "profile_text" in run:  # the bag's own copy, not the path
        params = params.with_overrides({"profile.path": str(_profile_from_bag(run))}, origin=f"{folder} (its profile)")
    return run, params


def topic_keys(folder) -> dict[str, str]:
    """Recorded topic name -> its key in ALL_TOPICS, whatever namespace or remap the node had."""
    from .bag import read_metadata

    recorded = [t["topic_metadata"]["name"] for t in read_metadata(folder)["topics_with_message_count"]]
    keys = {}
    for key, default, _ in ALL_TOPICS:
        match = [n for n in recorded if n == default or n.endswith(default)]
        keys[match[0] if match else default] = key
    return keys


def element_names(elements: "int | list[str]") -> list[str]:
    """The joints of the element states: J coils of one spring, or the names of every coil
    (`LiveRun.coil_names`: the outer spring's, then the nested springs')."""
    return list(elements) if not isinstance(elements, int) else [f"element_{i + 1:02d}" for i in range(elements)]


class TickEncoder:
    """The bytes of one tick's outputs, from a `model.live.LiveRun` (published and recorded as they are)."""

    def __init__(self, elements: "int | list[str]", clutch: bool = False, bodies: tuple[str, ...] = INERTIA_NAMES):
        """``bodies``: the joints of powertrain/joint_states, `LiveRun.body_names` (the default's
        six, then any other body of the stage list); ``clutch``: a joint ``clutch`` after them: the
        slip angle taken up, the slip speed and the torque it transmits."""
        self.torque = cdr.WrenchStampedEncoder(DAMPER_FRAME)
        self.torque_turbine = cdr.WrenchStampedEncoder(DAMPER_FRAME)
        self.elements = cdr.JointStateEncoder(element_names(elements), DAMPER_FRAME)
        self.powertrain = cdr.JointStateEncoder(list(bodies) + (["clutch"] if clutch else []))
        self._bodies = len(bodies)
        self._joints = np.zeros((3, self._bodies + 1)) if clutch else None
        self.clock = cdr.ClockEncoder()

    def damper_torque(self, live) -> bytes:
        """First: it is what a test bench waits for."""
        return self.torque.encode(live.time_ns, live.damper_torque_pump_side_nm)

    def rest(self, live, elements=None, bodies=None) -> tuple[bytes, bytes, bytes, bytes]:
        """(turbine-side torque, elements, powertrain, clock); ``elements`` and ``bodies`` are
        `live.element_states()` and `live.body_states()` when the caller already has them."""
        t = live.time_ns
        x, xdot, normal = elements if elements is not None else live.element_states()
        q, w, effort = bodies if bodies is not None else live.body_states()
        if self._joints is not None:
            joints = self._joints
            n = self._bodies
            joints[0, :n], joints[1, :n], joints[2, :n] = q, w, effort
            joints[:, n] = live.clutch_state()
            q, w, effort = joints
        return (self.torque_turbine.encode(t, live.damper_torque_turbine_side_nm),
                self.elements.encode(t, x, xdot, normal),
                self.powertrain.encode(t, q, w, effort),
                self.clock.encode(t))


def applied_inputs_message(stamp_ns: int, inputs) -> bytes:
    names = ["engine_torque_cmd", "resistance_torque_cmd"]
    values = [inputs.engine_torque_nm, inputs.resistance_torque_nm]
    if inputs.gear_request is not None:
        names.append("gear_cmd")
        values.append(float(inputs.gear_request))
    if inputs.clutch_engagement is not None:
        names.append("clutch_cmd")
        values.append(inputs.clutch_engagement)
    if inputs.pedal is not None:
        names.append("pedal_cmd")
        values.append(inputs.pedal)
    return cdr.encode_joint_state(stamp_ns, names, values)


def rejected_message(topic: str, reason: str, value, received_wall_ns: int) -> bytes:
    return cdr.encode_diagnostic_status(cdr.Status(
        1, topic, reason, "clutch_damper_ros",
        (("value", repr(value)), ("received_wall_time_ns", str(received_wall_ns)))))


def default_bag_name(prefix: str = "clutch_damper") -> str:
    return time.strftime(f"{prefix}_%Y_%m_%d-%H_%M_%S", time.gmtime())


@dataclass(frozen=True)
class RecordSettings:
    folder: Path
    max_bag_size_bytes: int = 0
    max_bag_duration_s: float = 0.0
    flush_interval_s: float = 1.0  # of wall time and of bag time, whichever comes first
    chunk_size_bytes: int = CHUNK_SIZE_BYTES

    @classmethod
    def from_parameters(cls, params: Parameters, folder: Path | None = None) -> "RecordSettings":
        return cls(folder or Path(params["record.path"]) / default_bag_name(), params["record.max_bag_size_bytes"],
                   params["record.max_bag_duration_s"], params["record.flush_interval_s"],
                   params["record.chunk_size_bytes"])


class Recorder:
    """Writes a run to a bag from a background thread; never blocks or fails the caller.

    The caller hands over bytes (``put``); a writer thread drains them every 20 ms and ends a
    chunk every ``flush_interval_s`` of wall time; the bag writer ends one sooner, at that much
    bag time or ``chunk_size_bytes`` (a run faster than real time).  A write error (full disk, unwritable path) stops the
    recording, keeps everything flushed before, and is reported once through ``log_error``
    and in :attr:`error`; the caller goes on.
    """

    def __init__(self, settings: RecordSettings, params: Parameters, source: str,
                 topic_names: dict[str, str] | None = None, log_error: Callable[[str], None] | None = None,
                 threaded: bool = True, extra_metadata: dict[str, str] | None = None):
        names = {key: name for key, name, _ in ALL_TOPICS}
        names.update(topic_names or {})
        run = {"version": __version__, "source": source, "parameters": params.as_ros_yaml(),
               "bag_time": "simulated time, anchored at the wall clock when recording started",
               **profile_metadata(params), **(extra_metadata or {})}
        self.settings = settings
        self.log_error = log_error or (lambda message: None)
        self.error: str | None = None
        self.origin_ns = time.time_ns()
        self.writer = BagWriter(settings.folder, max_bag_size=settings.max_bag_size_bytes,
                                max_bag_duration_s=settings.max_bag_duration_s,
                                chunk_duration_s=settings.flush_interval_s, chunk_size_bytes=settings.chunk_size_bytes,
                                custom_data={"clutch_damper_ros.version": __version__,
                                             "clutch_damper_ros.source": source},
                                metadata={"clutch_damper_ros": run})
        latched = [qos_profile(depth=1, transient_local=True)]
        self.handles = {key: self.writer.add_topic(names[key], msgtype,
                                                   latched if key == "events" else None)
                        for key, _, msgtype in ALL_TOPICS}
        self._queue: collections.deque = collections.deque()
        self._stop = threading.Event()
        self._wake = threading.Event()  # the caller is waiting for the writer: drain now
        self._last_applied = None
        self.written = 0
        self._written_log_ns = self.origin_ns  # log time of the last message written
        # the queue may lag the caller by this much bag time: a SIGKILL loses the queue and the
        # chunk in progress, so at most 1.25 flush intervals of the bag in all
        self._max_lag_ns = int(0.25 * settings.flush_interval_s * 1e9)
        self._thread = threading.Thread(target=self._drain_loop, name="clutch_damper_recorder", daemon=True) \
            if threaded else None
        if self._thread is not None:
            self._thread.start()

    @property
    def folder(self) -> Path:
        return self.settings.folder

    # --- the caller's side ---------------------------------------------------------------------
    MAX_QUEUED = 50_000  # ~10 s of a 1 kHz run: reached only when the simulation outruns the disk

    def put(self, key: str, bag_time_ns: int, data: bytes, wall_ns: int | None = None) -> None:
        if self.error is not None:
            return
        queue = self._queue
        log_ns = self.origin_ns + bag_time_ns
        queue.append((self.handles[key], log_ns, data, log_ns if wall_ns is None else wall_ns))
        behind = log_ns - self._written_log_ns > self._max_lag_ns
        if len(queue) > self.MAX_QUEUED or behind:
            if self._thread is None:
                self._drain()
            else:  # faster than the writer (real_time_factor 0, a loaded machine): wait for it
                self._wake.set()
                while ((len(queue) > self.MAX_QUEUED // 5 or log_ns - self._written_log_ns > self._max_lag_ns // 2)
                       and self.error is None and self._thread.is_alive()):
                    time.sleep(0.001)

    def applied(self, bag_time_ns: int, stamp_ns: int, inputs) -> None:
        """The inputs of the tick starting now, if they differ from the last ones recorded."""
        key = (inputs.engine_torque_nm, inputs.resistance_torque_nm, inputs.gear_request, inputs.clutch_engagement,
               inputs.pedal)
        if key != self._last_applied:
            self._last_applied = key
            self.put("applied", bag_time_ns, applied_inputs_message(stamp_ns, inputs))

    def event(self, bag_time_ns: int, text: str) -> None:
        self._last_applied = None  # a reset or new parameters: record the next inputs anew
        self.put("events", bag_time_ns, cdr.encode_string(text))

    def command(self, key: str, bag_time_ns: int, wall_ns: int, data: bytes, rejection: str | None, value) -> None:
        self.put(key, bag_time_ns, data, wall_ns)
        if rejection is not None:
            self.put("rejected", bag_time_ns, rejected_message(key, rejection, value, wall_ns), wall_ns)

    # --- the writer's side ---------------------------------------------------------------------
    def _drain(self) -> None:
        queue, writer = self._queue, self.writer
        try:
            while queue:
                handle, log_ns, data, pub_ns = queue.popleft()
                writer.write(handle, log_ns, data, pub_ns)
                self.written += 1
                self._written_log_ns = log_ns
        except BagError as exc:
            self._failed(str(exc))

    def _failed(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self._queue.clear()
            self.log_error(message)

    def _drain_loop(self) -> None:
        last_flush = time.monotonic()
        interval = self.settings.flush_interval_s
        while not self._stop.is_set() and self.error is None:
            self._wake.wait(0.02)
            self._wake.clear()
            if time.monotonic() - last_flush >= interval:
                last_flush = time.monotonic()
                self.flush()
            else:
                self._drain()

    def flush(self) -> None:
        """Drain the queue and end a chunk (the writer thread calls it every flush interval;
        offline, unthreaded recorders call it themselves)."""
        self._drain()
        if self.error is None:
            try:
                self.writer.flush()
            except BagError as exc:
                self._failed(str(exc))

    def close(self) -> None:
        """Write what is queued, close the bag (summary, metadata.yaml).  Safe to call twice."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=10.0)
        if self.error is None:
            self._drain()
        if self.error is None:
            try:
                self.writer.close()
            except BagError as exc:
                self._failed(str(exc))

