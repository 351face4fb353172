"""rosbag2 bag folders: ``metadata.yaml`` beside MCAP files, as rosbag2 on Jazzy writes them.

:class:`BagWriter` writes one bag (possibly several files, by ``max_bag_size`` /
``max_bag_duration`` as rosbag2 rotates), :func:`read_bag` reads one back in write order,
:func:`repair_bag` makes a bag cut short whole again, :func:`bag_info` is ``ros2 bag info``.
No ROS import.
"""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import yaml

from .mcap_file import McapError, McapFile, repair_file, scan_file
from .schemas import DEFINITIONS, TYPE_HASHES

BAG_VERSION = 9  # rosbag2 metadata version written by Jazzy
INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration as rosbag2 prints it


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message names the path."""


def qos_profile(depth: int = 100, reliable: bool = True, transient_local: bool = False) -> dict:
    """One offered QoS profile in rosbag2's v9 form."""
    return {
        "history": "keep_last", "depth": depth, "reliability": "reliable" if reliable else "best_effort",
        "durability": "transient_local" if transient_local else "volatile", "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE), "liveliness": "automatic", "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


@dataclass
class Topic:
    name: str
    msgtype: str
    qos: list[dict] = field(default_factory=lambda: [qos_profile()])
    count: int = 0


def file_entry(name: str, summary) -> dict:
    """One ``files`` entry of metadata.yaml from an MCAP file's summary."""
    start = summary.start_ns
    return {"path": name, "starting_time": {"nanoseconds_since_epoch": start or 0},
            "duration": {"nanoseconds": (summary.end_ns - start) if start is not None else 0},
            "message_count": summary.message_count}


RESERVE = ".reserve"  # room kept for the files' tails and metadata.yaml, given up when the disk is full
RESERVE_MIN_BYTES = 64 * 1024
CHUNK_SIZE_BYTES = 786432  # the mcap library's default chunk size, which rosbag2's MCAP storage uses


class BagWriter:
    """Write one bag folder.  ``write`` is cheap (appends to the chunk in memory).  A chunk ends
    when it holds ``chunk_duration_s`` of log time or ``chunk_size_bytes``, whichever comes
    first, or when the caller calls :meth:`flush` (the recorder does, once a wall-clock
    interval): a crash keeps all but the chunk in progress, however fast the run.

    An OSError while writing (unwritable path, full disk) is raised as :class:`BagError` after
    the files already written are closed where they stand; nothing already flushed is lost.
    Room for that is kept from the start: a reserve file in the folder, as large as the tails
    of the open file and metadata.yaml need, is given up when the disk is full.
    """

    def __init__(self, folder: str | os.PathLike, *, max_bag_size: int = 0, max_bag_duration_s: float = 0.0,
                 custom_data: dict[str, str] | None = None, metadata: dict[str, dict[str, str]] | None = None,
                 chunk_duration_s: float = 1.0, chunk_size_bytes: int = CHUNK_SIZE_BYTES):
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(f"{self.folder}: already exists; a bag is never overwritten") from None
        except OSError as exc:
            raise BagError(f"{self.folder}: cannot create the bag folder: {exc.strerror}") from None
        self.chunk_duration_ns = int(chunk_duration_s * 1e9)
        self.chunk_size_bytes = int(chunk_size_bytes)
        self._reserved = 0
        try:
            self._keep_reserve(RESERVE_MIN_BYTES)
        except OSError as exc:
            _remove_quietly(self.folder / RESERVE)
            _remove_quietly(self.folder)
            raise BagError(f"{self.folder}: no room to start a bag: {_reason(exc)}") from None
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_s * 1e9)
        self.custom_data = dict(custom_data or {})
        self.metadata = dict(metadata or {})
        self.topics: list[Topic] = []  # Topic.count: messages accepted (their sequence numbers)
        self.files: list[dict] = []  # closed files: path, starting time, duration, count
        self._summaries: list = []  # of the closed files: what is on disk
        self._file: McapFile | None = None
        self._file_start_ns: int | None = None
        self._channel_ids: list[int] = []
        self.closed = False
        try:
            self._open_next()
        except BagError:
            self._give_up_reserve()
            for leftover in self.folder.iterdir():
                _remove_quietly(leftover)
            _remove_quietly(self.folder)
            raise

    # --- the reserve ---------------------------------------------------------------------------
    def _keep_reserve(self, size: int) -> None:
        """Grow the reserve file to at least ``size`` bytes, in whole RESERVE_MIN_BYTES (written,
        not sparse: the space is taken; grown a few times an hour, not at every chunk)."""
        if size <= self._reserved:
            return
        size = -(-size // RESERVE_MIN_BYTES) * RESERVE_MIN_BYTES
        with open(self.folder / RESERVE, "ab") as f:
            f.write(bytes(size - self._reserved))
            f.flush()
            os.fsync(f.fileno())
        self._reserved = size

    def _give_up_reserve(self) -> None:
        _remove_quietly(self.folder / RESERVE)
        self._reserved = 0

    # --- files ---------------------------------------------------------------------------------
    def _open_next(self) -> None:
        path = self.folder / f"{self.folder.name}_{len(self.files)}.mcap"
        try:
            self._file = McapFile(path, metadata=self.metadata)
            schema_ids: dict[str, int] = {}
            self._channel_ids = []
            for topic in self.topics:
                self._channel_ids.append(self._add_channel(topic, schema_ids))
            self._file_start_ns = None
            self._write_metadata_yaml(in_progress=True)
        except OSError as exc:
            raise BagError(f"{path}: cannot write: {_reason(exc)}") from None

    def _add_channel(self, topic: Topic, schema_ids: dict[str, int]) -> int:
        assert self._file is not None
        if topic.msgtype not in schema_ids:
            schema_ids[topic.msgtype] = self._file.add_schema(topic.msgtype, "ros2msg",
                                                              DEFINITIONS[topic.msgtype].encode())
        meta = {"offered_qos_profiles": yaml.safe_dump(topic.qos, sort_keys=False),
                "topic_type_hash": TYPE_HASHES[topic.msgtype]}
        return self._file.add_channel(topic.name, schema_ids[topic.msgtype], "cdr", meta)

    def add_topic(self, name: str, msgtype: str, qos: list[dict] | None = None) -> int:
        """Register a topic; returns the handle for :meth:`write`."""
        if msgtype not in DEFINITIONS:
            raise BagError(f"{self.folder}: no schema for message type '{msgtype}'")
        topic = Topic(name, msgtype, qos if qos is not None else [qos_profile()])
        self.topics.append(topic)
        try:
            self._channel_ids.append(self._add_channel(topic, self._schema_ids()))
        except OSError as exc:
            raise self._fail(exc) from None
        return len(self.topics) - 1

    def _schema_ids(self) -> dict[str, int]:
        assert self._file is not None
        return {s.name: sid for sid, s in self._file.summary.schemas.items()}

    def write(self, handle: int, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        f = self._file
        if f is None:
            raise BagError(f"{self.folder}: the bag is closed")
        if self._file_start_ns is None:
            self._file_start_ns = log_time_ns
        elif self.max_bag_duration_ns and log_time_ns - self._file_start_ns >= self.max_bag_duration_ns:
            self._rotate()
            f = self._file
            self._file_start_ns = log_time_ns
        f.add_message(self._channel_ids[handle], log_time_ns, data,
                      log_time_ns if publish_time_ns is None else publish_time_ns, self.topics[handle].count)
        self.topics[handle].count += 1
        if f.chunk_bytes >= self.chunk_size_bytes or log_time_ns - f.chunk_start_ns >= self.chunk_duration_ns:
            self.flush()

    def flush(self) -> None:
        """End the current chunk and hand it to the OS (rotate first if the file is full)."""
        f = self._file
        if f is None:
            return
        try:
            f.flush()
            self._keep_reserve(2 * (f.tail_bytes_estimate + self._metadata_bytes_estimate()))
        except OSError as exc:
            raise self._fail(exc) from None
        if self.max_bag_size and f.size >= self.max_bag_size:
            self._rotate()

    def _metadata_bytes_estimate(self) -> int:
        return 4096 + 1200 * len(self.topics) + 256 * (len(self.files) + 1)

    def _close_file(self) -> None:
        f = self._file
        assert f is not None
        f.close()
        self._retire(f)

    def _retire(self, f: McapFile) -> None:
        self.files.append(file_entry(Path(f.path).name, f.summary))
        self._summaries.append(f.summary)
        self._file = None

    def _rotate(self) -> None:
        try:
            self._close_file()
            self._open_next()
        except OSError as exc:
            raise self._fail(exc) from None

    def _fail(self, exc: OSError) -> BagError:
        reason = _reason(exc)
        path = self._file.path if self._file is not None else self.folder
        self._give_up_reserve()  # the room the tails need
        whole = True
        if self._file is not None:
            whole = self._file.abandon()
            self._retire(self._file)
        self.closed = True
        try:
            self._write_metadata_yaml(in_progress=False)
        except OSError:
            whole = False
        return BagError(f"{path}: recording stopped: {reason}; the data flushed before is kept"
                        + ("" if whole else " (run `clutch-damper bag repair` once there is room)"))

    def close(self) -> None:
        if self.closed:
            return
        try:
            self._give_up_reserve()
            if self._file is not None:
                self._close_file()
            self._write_metadata_yaml(in_progress=False)
        except OSError as exc:
            raise self._fail(exc) from None
        self.closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def message_count(self) -> int:
        """Messages on disk, in every file of the bag."""
        return sum(s.message_count for s in self._summaries) + (self._file.message_count if self._file else 0)

    # --- metadata.yaml -------------------------------------------------------------------------
    def _write_metadata_yaml(self, in_progress: bool) -> None:
        files = list(self.files)
        summaries = list(self._summaries)
        if in_progress and self._file is not None:
            files.append({"path": Path(self._file.path).name, "starting_time": {"nanoseconds_since_epoch": 0},
                          "duration": {"nanoseconds": 0}, "message_count": 0})
        # every file registers the topics in the same order: channel id = topic index + 1
        on_disk = [Topic(t.name, t.msgtype, t.qos, sum(s.counts.get(i + 1, 0) for s in summaries))
                   for i, t in enumerate(self.topics)]
        write_metadata_yaml(self.folder, on_disk, files, self.custom_data)


def write_metadata_yaml(folder: Path, topics: list[Topic], files: list[dict], custom_data: dict[str, str]) -> None:
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in files if f["message_count"]]
    ends = [f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"]
            for f in files if f["message_count"]]
    start = min(starts) if starts else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f["message_count"] for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos, "type_description_hash": TYPE_HASHES[t.msgtype]},
             "message_count": t.count}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f["path"] for f in files],
        "files": files,
        "custom_data": dict(custom_data),
        "ros_distro": "jazzy",
    }
    tmp = folder / ".metadata.yaml.tmp"
    try:
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        os.replace(tmp, folder / "metadata.yaml")  # never a half-written metadata.yaml
    except OSError:
        _remove_quietly(tmp)
        raise


def _reason(exc: OSError) -> str:
    return "disk full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (exc.strerror or str(exc))


def _remove_quietly(path: Path) -> None:
    try:
        path.rmdir() if path.is_dir() else path.unlink(missing_ok=True)
    except OSError:
        pass


# --- reading ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def bag_files(folder: str | os.PathLike) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise BagError(f"{folder}: not a bag folder")
    meta = folder / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            paths = [folder / p for p in info["relative_file_paths"]]
            if all(p.is_file() for p in paths):
                return paths
        except (yaml.YAMLError, KeyError, TypeError):
            pass
    paths = sorted(folder.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not paths:
        raise BagError(f"{folder}: no .mcap file in the bag folder")
    return paths


def read_metadata(folder: str | os.PathLike) -> dict:
    path = Path(folder) / "metadata.yaml"
    try:
        return yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: cannot read: {exc}") from None


def read_bag(folder: str | os.PathLike, topics: set[str] | None = None) -> Iterator[BagMessage]:
    """Every message in write order (file by file), with the ``mcap`` library's reader."""
    from mcap.reader import make_reader

    for path in bag_files(folder):
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(topics=list(topics) if topics else None,
                                                                  log_time_order=False):
                yield BagMessage(channel.topic, schema.name if schema else "", message.log_time,
                                 message.publish_time, message.data)


def read_run_metadata(folder: str | os.PathLike) -> dict[str, str]:
    """The ``clutch_damper_ros`` metadata record (parameters, version) of the bag's first file."""
    from mcap.reader import make_reader

    path = bag_files(folder)[0]
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "clutch_damper_ros":
                return dict(record.metadata)
    raise BagError(f"{path}: no 'clutch_damper_ros' metadata record: not a run of this package")


def repair_bag(folder: str | os.PathLike) -> list[str]:
    """Make every file of a bag whole and rewrite metadata.yaml; returns what was done, per file."""
    folder = Path(folder)
    paths = sorted(folder.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not paths:
        raise BagError(f"{folder}: no .mcap file to repair")
    for leftover in (RESERVE, ".metadata.yaml.tmp"):  # a recorder killed mid-run: room given back first
        _remove_quietly(folder / leftover)
    report, files = [], []
    topics: dict[str, Topic] = {}
    custom: dict[str, str] = {}
    try:
        old = read_metadata(folder)
        custom = dict(old.get("custom_data") or {})
    except BagError:
        pass
    for path in paths:
        try:
            before = scan_file(path)
            result = repair_file(path)
        except McapError as exc:
            raise BagError(f"{path}: cannot repair: {exc}") from None
        except OSError as exc:
            raise BagError(f"{path}: cannot repair: {_reason(exc)}; the file is left as it was up to its last "
                           f"complete chunk (make room and repair again)") from None
        s = result.summary
        report.append(f"{path.name}: " + ("already whole" if before.complete else
                                          f"repaired, {s.message_count} messages kept, {before.torn_bytes} torn bytes dropped"))
        files.append(file_entry(path.name, s))
        for cid, channel in s.channels.items():
            schema = s.schemas.get(channel.schema_id)
            t = topics.setdefault(channel.topic, Topic(channel.topic, schema.name if schema else "",
                                                       yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]"))))
            t.count += s.counts.get(cid, 0)
    try:
        write_metadata_yaml(folder, list(topics.values()), files, custom)
    except OSError as exc:
        raise BagError(f"{folder / 'metadata.yaml'}: cannot write: {_reason(exc)}; the .mcap files are whole "
                       f"(make room and repair again)") from None
    return report


def bag_info(folder: str | os.PathLike) -> str:
    """What ``ros2 bag info`` prints."""
    info = read_metadata(folder)
    size = sum(p.stat().st_size for p in bag_files(folder))
    start = info["starting_time"]["nanoseconds_since_epoch"]
    duration = info["duration"]["nanoseconds"]
    import datetime

    def when(ns: int) -> str:
        t = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
        return f"{t:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"

    topics = info["topics_with_message_count"]
    width = max((len(t["topic_metadata"]["name"]) for t in topics), default=0)
    lines = [
        f"Files:             {'  '.join(info['relative_file_paths'])}",
        f"Bag size:          {size / 1024 / 1024:.1f} MiB",
        f"Storage id:        {info['storage_identifier']}",
        f"ROS Distro:        {info.get('ros_distro', '')}",
        f"Duration:          {duration / 1e9:.9f}s",
        f"Start:             {when(start)}",
        f"End:               {when(start + duration)}",
        f"Messages:          {info['message_count']}",
    ]
    if not topics:
        lines.append("Topic information: none")
    for i, t in enumerate(topics):
        m = t["topic_metadata"]
        lines.append(("Topic information: " if i == 0 else " " * 19) + f"Topic: {m['name']:<{width}} | Type: {m['type']} | "
                     f"Count: {t['message_count']} | Serialization Format: {m['serialization_format']}")
    return "\n".join(lines)
