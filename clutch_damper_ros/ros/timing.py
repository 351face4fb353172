"""Timing figures the node keeps about itself: O(1) per sample, percentiles on demand."""

from __future__ import annotations

import numpy as np


class TimingHistogram:
    """Durations in 10 µs bins up to ``limit_s`` (beyond: the last bin), plus the exact maximum.

    Cheap enough for every tick (the simulation thread adds, the diagnostics timer reads); the
    percentiles are exact to one bin.
    """

    def __init__(self, limit_s: float = 0.1, bin_s: float = 1e-5):
        self.bin_s = bin_s
        self.counts = np.zeros(int(round(limit_s / bin_s)) + 1, dtype=np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        if seconds < 0.0:
            seconds = 0.0
        i = int(seconds / self.bin_s)
        self.counts[i if i < self.counts.size else -1] += 1
        self.count += 1
        if seconds > self.max_s:
            self.max_s = seconds

    def percentile(self, q: float) -> float:
        """The upper edge of the bin holding the q-th percentile [s]."""
        if self.count == 0:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(self.counts), q / 100.0 * self.count))
        return min((i + 1) * self.bin_s, self.max_s)

    def summary(self, name: str) -> dict[str, str]:
        """p50 / p99 / max in ms, for /diagnostics (empty before the first sample)."""
        if self.count == 0:
            return {}
        return {f"{name} p50 [ms]": f"{self.percentile(50) * 1e3:.3f}",
                f"{name} p99 [ms]": f"{self.percentile(99) * 1e3:.3f}",
                f"{name} max [ms]": f"{self.max_s * 1e3:.3f}"}
