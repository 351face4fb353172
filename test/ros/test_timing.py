"""The node's timing histogram against numpy's percentiles."""

from __future__ import annotations

import numpy as np

from clutch_damper_ros.ros.timing import TimingHistogram


def test_percentiles_agree_with_numpy_to_one_bin_and_the_maximum_is_exact():
    rng = np.random.default_rng(3)
    samples = np.concatenate([rng.exponential(0.5e-3, 20_000), [0.2]])  # one beyond the histogram's range
    h = TimingHistogram()
    for s in samples:
        h.add(float(s))
    for q in (50, 99):
        assert abs(h.percentile(q) - np.percentile(samples, q)) <= h.bin_s
    assert h.max_s == 0.2 and h.count == samples.size
    assert set(h.summary("x")) == {"x p50 [ms]", "x p99 [ms]", "x max [ms]"}
    assert TimingHistogram().summary("x") == {}
