"""The node's input gate: latest-value commands, validated, limited and counted (no ROS import).

Every command is checked when it arrives.  What is refused or changed is counted by reason, so
that diagnostics can say what was rejected; nothing refused ever reaches the model.

- non-finite torque (NaN, +-inf): refused, the previous value is kept;
- |torque| beyond its configured limit: clamped to the limit;
- unknown gear: refused, the engaged gear is kept;
- more than ``max_rate_hz`` messages per second on a topic (a flood): the excess is dropped;
- a command older than ``timeout_s`` is stale: policy ``hold`` keeps it, policy ``zero``
  ramps it linearly to 0 over a further ``timeout_s``.
"""

from __future__ import annotations

import math
import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable


@dataclass
class _Latest:
    value: float = 0.0
    received_s: float | None = None  # steady-clock time of the last accepted message
    window_start_s: float = 0.0
    window_count: int = 0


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
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def _flooded(self, latest: _Latest, now_s: float, topic: str) -> bool:
        if now_s - latest.window_start_s >= 1.0:
            latest.window_start_s = now_s
            latest.window_count = 0
        latest.window_count += 1
        if latest.window_count > self.max_rate_hz:
            self.rejected[f"{topic}: flood (> {self.max_rate_hz:g} Hz)"] += 1
            return True
        return False

    def _torque(self, latest: _Latest, value: float, limit: float, now_s: float, topic: str) -> str | None:
        with self._lock:
            if self._flooded(latest, now_s, topic):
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

    def engine_torque(self, value: float, now_s: float) -> str | None:
        """Offer an engine torque [N*m]; returns a message if it was refused or changed."""
        return self._torque(self._engine, value, self.max_engine_torque_nm, now_s, "engine_torque_cmd")

    def resistance_torque(self, value: float, now_s: float) -> str | None:
        """Offer an extra road resistance at the wheels [N*m]."""
        return self._torque(self._resistance, value, self.max_resistance_torque_nm, now_s, "resistance_torque_cmd")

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

    def snapshot(self, now_s: float) -> tuple[float, float, int | None]:
        """(engine torque, resistance torque, requested gear) to apply now."""
        with self._lock:
            return self._effective(self._engine, now_s), self._effective(self._resistance, now_s), self.gear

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
