"""CDR (XCDR1, little endian) for the few message types the project publishes and records.

No ROS import: the offline runs write the same bytes as the node.  The node publishes these
bytes as they are (``Publisher.publish`` takes serialized bytes), so what is recorded is exactly
what went on the wire; test/recording/test_cdr.py checks every encoder against
``rclpy.serialization.serialize_message``.

The per-tick messages have a fixed layout once the names are known, so each has a template
built once and patched in place: the 1 kHz encoders cost a few microseconds.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")


def split_ns(time_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of a time in integer nanoseconds."""
    sec, nanosec = divmod(int(time_ns), 1_000_000_000)
    return sec, nanosec


class CdrWriter:
    """Appends CDR fields with their alignment (offsets count from after the encapsulation)."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def _align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)

    def int8(self, v: int) -> None:
        self.buf += struct.pack("<b", v)

    def uint8(self, v: int) -> None:
        self.buf += struct.pack("<B", v)

    def int32(self, v: int) -> int:
        self._align(4)
        at = len(self.buf)
        self.buf += struct.pack("<i", v)
        return at

    def uint32(self, v: int) -> int:
        self._align(4)
        at = len(self.buf)
        self.buf += struct.pack("<I", v)
        return at

    def float64(self, v: float) -> int:
        self._align(8)
        at = len(self.buf)
        self.buf += _F64.pack(v)
        return at

    def string(self, s: str) -> None:
        raw = s.encode("utf-8")
        self.uint32(len(raw) + 1)
        self.buf += raw + b"\x00"

    def stamp(self, time_ns: int) -> int:
        sec, nanosec = split_ns(time_ns)
        at = self.int32(sec)
        self.uint32(nanosec)
        return at

    def header(self, time_ns: int, frame_id: str) -> int:
        at = self.stamp(time_ns)
        self.string(frame_id)
        return at

    def float64_sequence(self, values) -> int:
        """Returns the offset of the first double."""
        self.uint32(len(values))
        if len(values):  # as Fast-CDR: no padding for an empty sequence
            self._align(8)
        at = len(self.buf)
        self.buf += np.asarray(values, dtype="<f8").tobytes()
        return at

    def string_sequence(self, strings) -> None:
        self.uint32(len(strings))
        for s in strings:
            self.string(s)

    def bytes(self) -> bytes:
        return bytes(self.buf)


class CdrReader:
    def __init__(self, data: bytes | memoryview):
        if bytes(data[:2]) not in (b"\x00\x01",):
            raise ValueError("not little-endian CDR")
        self.data = memoryview(data)
        self.at = 4

    def _align(self, n: int) -> None:
        self.at += (-(self.at - 4)) % n

    def _unpack(self, fmt: str, size: int):
        self._align(size)
        (v,) = struct.unpack_from(fmt, self.data, self.at)
        self.at += size
        return v

    def uint8(self) -> int:
        v = self.data[self.at]
        self.at += 1
        return v

    def int32(self) -> int:
        return self._unpack("<i", 4)

    def uint32(self) -> int:
        return self._unpack("<I", 4)

    def float64(self) -> float:
        return self._unpack("<d", 8)

    def string(self) -> str:
        n = self.uint32()
        s = bytes(self.data[self.at:self.at + n - 1]).decode("utf-8")
        self.at += n
        return s

    def stamp_ns(self) -> int:
        sec = self.int32()
        return sec * 1_000_000_000 + self.uint32()

    def float64_sequence(self) -> np.ndarray:
        n = self.uint32()
        if n:  # Fast-CDR aligns the elements, not an empty sequence
            self._align(8)
        out = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.at).copy()
        self.at += 8 * n
        return out

    def string_sequence(self) -> list[str]:
        return [self.string() for _ in range(self.uint32())]


# --- fixed-layout encoders for the per-tick topics ---------------------------------------------
class WrenchStampedEncoder:
    """geometry_msgs/WrenchStamped with only torque.z set (the damper torque)."""

    def __init__(self, frame_id: str):
        w = CdrWriter()
        self._stamp_at = w.header(0, frame_id)
        for _ in range(5):
            w.float64(0.0)
        self._torque_z_at = w.float64(0.0)
        self._buf = w.buf

    def encode(self, time_ns: int, torque_z: float) -> bytes:
        _STAMP.pack_into(self._buf, self._stamp_at, *split_ns(time_ns))
        _F64.pack_into(self._buf, self._torque_z_at, torque_z)
        return bytes(self._buf)


class JointStateEncoder:
    """sensor_msgs/JointState with fixed names: position, velocity, effort of len(names)."""

    def __init__(self, names: list[str], frame_id: str = ""):
        n = len(names)
        w = CdrWriter()
        self._stamp_at = w.header(0, frame_id)
        w.string_sequence(names)
        self._offsets = [w.float64_sequence(np.zeros(n)) for _ in range(3)]
        self._buf = w.buf
        self._views = [np.frombuffer(self._buf, dtype="<f8", count=n, offset=o) for o in self._offsets]
        self.size = n

    def encode(self, time_ns: int, position, velocity, effort) -> bytes:
        _STAMP.pack_into(self._buf, self._stamp_at, *split_ns(time_ns))
        self._views[0][:] = position
        self._views[1][:] = velocity
        self._views[2][:] = effort
        return bytes(self._buf)


class ClockEncoder:
    def __init__(self) -> None:
        self._buf = bytearray(ENCAPSULATION + bytes(8))

    def encode(self, time_ns: int) -> bytes:
        _STAMP.pack_into(self._buf, 4, *split_ns(time_ns))
        return bytes(self._buf)


# --- variable messages --------------------------------------------------------------------------
def encode_float64(value: float) -> bytes:
    return ENCAPSULATION + _F64.pack(value)


def encode_int32(value: int) -> bytes:
    return ENCAPSULATION + struct.pack("<i", value)


def encode_string(text: str) -> bytes:
    w = CdrWriter()
    w.string(text)
    return w.bytes()


def encode_joint_state(time_ns: int, names, position, velocity=(), effort=(), frame_id: str = "") -> bytes:
    w = CdrWriter()
    w.header(time_ns, frame_id)
    w.string_sequence(list(names))
    for seq in (position, velocity, effort):
        w.float64_sequence(list(seq))
    return w.bytes()


@dataclass(frozen=True)
class Status:
    """diagnostic_msgs/DiagnosticStatus."""

    level: int  # 0 OK, 1 WARN, 2 ERROR, 3 STALE
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def _status(w: CdrWriter, s: Status) -> None:
    w.uint8(s.level)
    w.string(s.name)
    w.string(s.message)
    w.string(s.hardware_id)
    w.uint32(len(s.values))
    for key, value in s.values:
        w.string(key)
        w.string(value)


def encode_diagnostic_status(status: Status) -> bytes:
    w = CdrWriter()
    _status(w, status)
    return w.bytes()


def encode_diagnostic_array(time_ns: int, statuses: list[Status], frame_id: str = "") -> bytes:
    w = CdrWriter()
    w.header(time_ns, frame_id)
    w.uint32(len(statuses))
    for s in statuses:
        _status(w, s)
    return w.bytes()


# --- decoders (for replay, resimulation and tests) ----------------------------------------------
def decode_wrench_stamped(data) -> tuple[int, str, np.ndarray, np.ndarray]:
    """(stamp [ns], frame_id, force xyz, torque xyz)."""
    r = CdrReader(data)
    t = r.stamp_ns()
    frame = r.string()
    v = np.array([r.float64() for _ in range(6)])
    return t, frame, v[:3], v[3:]


def decode_joint_state(data) -> tuple[int, str, list[str], np.ndarray, np.ndarray, np.ndarray]:
    r = CdrReader(data)
    t = r.stamp_ns()
    frame = r.string()
    names = r.string_sequence()
    return (t, frame, names, r.float64_sequence(), r.float64_sequence(), r.float64_sequence())


def decode_float64(data) -> float:
    return CdrReader(data).float64()


def decode_int32(data) -> int:
    return CdrReader(data).int32()


def decode_string(data) -> str:
    return CdrReader(data).string()


def _read_status(r: CdrReader) -> Status:
    level = r.uint8()
    name, message, hardware_id = r.string(), r.string(), r.string()
    values = tuple((r.string(), r.string()) for _ in range(r.uint32()))
    return Status(level, name, message, hardware_id, values)


def decode_diagnostic_status(data) -> Status:
    return _read_status(CdrReader(data))


def decode_diagnostic_array(data) -> tuple[int, list[Status]]:
    r = CdrReader(data)
    t = r.stamp_ns()
    r.string()
    return t, [_read_status(r) for _ in range(r.uint32())]
