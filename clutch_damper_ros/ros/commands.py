"""The node's input gate: latest-value commands, validated, limited and counted (no ROS import).

Every command is checked when it arrives.  What is refused or changed is counted by reason, so
that diagnostics can say what was rejected; nothing refused ever reaches the model.

- non-finite torque (NaN, +-inf): refused, the previous value is kept;
- |torque| beyond its configured limit: clamped to the limit;
- unknown gear: refused, the engaged gear is kept;
- more than ``max_rate_hz`` messages per second on a topic (a flood): the excess is dropped,
  evenly (a token bucket), so the value applied stays the latest but for 1 / max_rate_hz;
- a command older than ``timeout_s`` is stale: policy ``hold`` keeps it, policy ``zero``
  ramps it linearly to 0 over a further ``timeout_s`` (not in lockstep: there the inputs are
  what the last command said, whatever the wall clock).

- a clutch engagement (``clutch_cmd``) or a pedal (``pedal_cmd``, 0 ... 1 of full load, in place
  of the torque command) that is not finite or outside [0, 1]: refused, the previous value is
  kept; a clutch command is held however old, a stale pedal goes as a stale torque does.

``powertrain_cmd`` (sensor_msgs/JointState) carries several inputs at once: names among
``engine_torque_cmd``, ``resistance_torque_cmd``, ``gear_cmd``, ``clutch_cmd`` (or ``clutch``),
values in ``position``, and the header stamp of the state it answers.  `LockstepQueue` holds the periods that commands release.
"""

from __future__ import annotations

import collections
import math
import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable


COMBINED_NAMES = ("engine_torque_cmd", "resistance_torque_cmd", "gear_cmd", "clutch_cmd", "clutch")
FRACTIONS = {"clutch_cmd": "clutch engagement", "pedal_cmd": "pedal"}  # commands in [0, 1]


@dataclass
class _Latest:
    value: float = 0.0
    received_s: float | None = None  # steady-clock time of the last accepted message
    tokens: float | None = None  # the flood limit's bucket (None: full, no message yet)
    refilled_s: float = 0.0


FLOOD_BURST_S = 0.05  # a burst of this many seconds' worth of messages passes the flood limit at once


@dataclass
class CommandGate:
    """Latest engine torque, resistance torque and gear, as the simulation thread sees them."""

    max_engine_torque_nm: float
    max_resistance_torque_nm: float
    timeout_s: float
    stale_policy: str  # "zero" or "hold"
    gear_ratio: Callable[[int], float]  # raises ValueError for an unknown gear
    max_rate_hz: float = 5000.0
    rejected: Counter = field(default_factory=Counter)
    _engine: _Latest = field(default_factory=_Latest)
    _resistance: _Latest = field(default_factory=_Latest)
    gear: int | None = None
    clutch: float | None = None  # engagement 0 ... 1; None: none commanded yet
    _pedal: _Latest | None = None  # 0 ... 1 of full load; None: the torque command is the demand
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def _flooded(self, latest: _Latest, now_s: float, topic: str) -> bool:
        """A token bucket: ``max_rate_hz`` messages a second on average, bursts of
        ``FLOOD_BURST_S`` worth.  A flood is thinned evenly, so the value applied is never older
        than about 1 / max_rate_hz (a counter per one-second window took the first messages of
        each second and dropped the rest: the command went stale inside a flood)."""
        burst = max(1.0, FLOOD_BURST_S * self.max_rate_hz)
        if latest.tokens is None:
            latest.tokens = burst
        else:
            latest.tokens = min(burst, latest.tokens + max(0.0, now_s - latest.refilled_s) * self.max_rate_hz)
        latest.refilled_s = now_s
        if latest.tokens < 1.0:
            self.rejected[f"{topic}: flood (> {self.max_rate_hz:g} Hz)"] += 1
            return True
        latest.tokens -= 1.0
        return False

    def _torque(self, latest: _Latest, value: float, limit: float, now_s: float, topic: str,
                flood_check: bool = True) -> str | None:
        with self._lock:
            if flood_check and self._flooded(latest, now_s, topic):
                return "flood"
            if not math.isfinite(value):
                self.rejected[f"{topic}: non-finite"] += 1
                return f"{topic}: non-finite value {value!r} refused"
            note = None
            if abs(value) > limit:
                self.rejected[f"{topic}: beyond limit, clamped"] += 1
                note = f"{topic}: {value:g} N*m beyond the limit {limit:g} N*m, clamped"
                value = math.copysign(limit, value)
            latest.value = value
            latest.received_s = now_s
            return note

    def engine_torque(self, value: float, now_s: float, flood_check: bool = True) -> str | None:
        """Offer an engine torque [N*m]; returns a message if it was refused or changed.  In
        lockstep there is no flood check: each message releases one period, that is back-pressure."""
        return self._torque(self._engine, value, self.max_engine_torque_nm, now_s, "engine_torque_cmd", flood_check)

    def resistance_torque(self, value: float, now_s: float, flood_check: bool = True) -> str | None:
        """Offer an extra road resistance at the wheels [N*m]."""
        return self._torque(self._resistance, value, self.max_resistance_torque_nm, now_s, "resistance_torque_cmd",
                            flood_check)

    def combined(self, names, values, now_s: float, flood_check: bool = True) -> list[str]:
        """A ``powertrain_cmd``: each named input offered as if on its own topic; the messages of
        what was refused or changed.  A refused engine torque refuses the whole command (the first
        message says so): a period must not run on half a command."""
        values = [float(v) for v in values]
        if len(names) != len(values):
            self.rejected["powertrain_cmd: malformed"] += 1
            return [f"powertrain_cmd: {len(names)} names but {len(values)} positions; refused"]
        given = dict(zip(names, values))
        unknown = sorted(set(given) - set(COMBINED_NAMES))
        if unknown or "engine_torque_cmd" not in given:
            self.rejected["powertrain_cmd: malformed"] += 1
            return [f"powertrain_cmd: names must include engine_torque_cmd and be among {', '.join(COMBINED_NAMES)}"
                    f"{'; unknown ' + ', '.join(unknown) if unknown else ''}; refused"]
        gear = given.get("gear_cmd")
        if gear is not None and (not math.isfinite(gear) or gear != int(gear)):
            self.rejected["powertrain_cmd: gear not a whole number"] += 1
            return [f"powertrain_cmd: gear_cmd {gear!r} is not a whole number; refused"]
        if not math.isfinite(given["engine_torque_cmd"]) or not math.isfinite(given.get("resistance_torque_cmd", 0.0)):
            self.rejected["powertrain_cmd: non-finite"] += 1
            return [f"powertrain_cmd: non-finite value in {given!r}; refused"]
        if "clutch" in given and "clutch_cmd" in given:
            self.rejected["powertrain_cmd: malformed"] += 1
            return ["powertrain_cmd: both clutch and clutch_cmd given; refused"]
        clutch = given.get("clutch_cmd", given.get("clutch"))
        if clutch is not None and not 0.0 <= clutch <= 1.0:  # NaN fails this too
            self.rejected["powertrain_cmd: clutch outside [0, 1]"] += 1
            return [f"powertrain_cmd: clutch engagement {clutch!r} is not in [0, 1]; refused"]
        if gear is not None:  # checked before anything is applied: all or nothing
            try:
                self.gear_ratio(int(gear))
            except ValueError as exc:
                self.rejected["powertrain_cmd: unknown gear"] += 1
                return [f"powertrain_cmd: {exc}; refused"]
        notes = [self.engine_torque(given["engine_torque_cmd"], now_s, flood_check)]
        if "resistance_torque_cmd" in given:
            notes.append(self.resistance_torque(given["resistance_torque_cmd"], now_s, flood_check))
        if gear is not None:
            notes.append(self.gear_command(int(gear), now_s))
        if clutch is not None:
            notes.append(self.clutch_command(clutch, now_s))
        return [n for n in notes if n]

    def clutch_command(self, value: float, now_s: float) -> str | None:
        """Offer a clutch engagement, 0 open ... 1 closed; returns why if it was refused."""
        with self._lock:
            why = self._refused_fraction("clutch_cmd", value, self.clutch, "the clutch closed (none commanded yet)")
            if why is None:
                self.clutch = float(value)
            return why

    def pedal_command(self, value: float, now_s: float) -> str | None:
        """Offer a pedal, 0 ... 1 of the engine's full load at its speed, in place of the torque."""
        with self._lock:
            why = self._refused_fraction("pedal_cmd", value, None if self._pedal is None else self._pedal.value,
                                         "the torque command (no pedal yet)")
            if why is None:
                self._pedal = _Latest(float(value), now_s)
            return why

    def _refused_fraction(self, topic: str, value: float, kept: float | None, unset: str) -> str | None:
        """Why ``value`` is no fraction in [0, 1] (counted), or None; the lock held."""
        keeping = unset if kept is None else f"{kept:g}"
        if not math.isfinite(value):
            self.rejected[f"{topic}: non-finite"] += 1
            return f"{topic}: non-finite value {value!r} refused; keeping {keeping}"
        if not 0.0 <= value <= 1.0:
            self.rejected[f"{topic}: outside [0, 1]"] += 1
            return f"{topic}: {value:g} is not a {FRACTIONS[topic]} in [0, 1]; refused, keeping {keeping}"
        return None

    def gear_command(self, gear: int, now_s: float) -> str | None:
        with self._lock:
            try:
                self.gear_ratio(gear)
            except ValueError as exc:
                self.rejected["gear_cmd: unknown gear"] += 1
                return f"gear_cmd: {exc}; keeping the engaged gear"
            self.gear = gear
            return None

    def _effective(self, latest: _Latest, now_s: float) -> float:
        if latest.received_s is None:
            return latest.value
        age = now_s - latest.received_s
        if age <= self.timeout_s or self.stale_policy == "hold":
            return latest.value
        return latest.value * max(0.0, 1.0 - (age - self.timeout_s) / self.timeout_s)

    def snapshot(self, now_s: float) -> tuple[float, float, int | None, float | None, float | None]:
        """(engine torque, resistance torque, requested gear, clutch engagement, pedal) to apply now."""
        with self._lock:
            return (self._effective(self._engine, now_s), self._effective(self._resistance, now_s), self.gear,
                    self.clutch, None if self._pedal is None else self._effective(self._pedal, now_s))

    def ages(self, now_s: float) -> dict[str, float | None]:
        with self._lock:
            return {name: (None if latest.received_s is None else now_s - latest.received_s)
                    for name, latest in (("engine_torque_cmd", self._engine), ("resistance_torque_cmd", self._resistance))}

    def stale(self, now_s: float) -> list[str]:
        return [name for name, age in self.ages(now_s).items() if age is not None and age > self.timeout_s]

    def reset(self) -> None:
        with self._lock:
            self._engine = _Latest()
            self._resistance = _Latest()
            self.gear = None
            self.clutch = None
            self._pedal = None


@dataclass(frozen=True)
class Release:
    """One command that releases one lockstep period: the inputs for it, and the stamp of the
    state it answers (None for a plain engine_torque_cmd, which carries no stamp)."""

    engine_torque_nm: float
    resistance_torque_nm: float
    gear: int | None
    answers_ns: int | None
    clutch: float | None = None
    pedal: float | None = None


class LockstepQueue:
    """Commands waiting to release periods, in arrival order (one message, one period)."""

    def __init__(self, capacity: int = 1000):
        self._queue: collections.deque[Release] = collections.deque()
        self._ready = threading.Condition()
        self.capacity = capacity

    def put(self, release: Release) -> bool:
        with self._ready:
            if len(self._queue) >= self.capacity:
                return False
            self._queue.append(release)
            self._ready.notify()
            return True

    def take(self, timeout_s: float) -> Release | None:
        with self._ready:
            if not self._queue:
                self._ready.wait(timeout_s)
            return self._queue.popleft() if self._queue else None

    def clear(self) -> None:
        with self._ready:
            self._queue.clear()
