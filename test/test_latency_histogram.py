"""The sim's whole-flight latency histogram against numpy's percentiles (pure, no ROS)."""

import numpy as np
import pytest
from quad_smc_nn.ros.latency import LatencyHistogram


@pytest.mark.parametrize('seed', range(5))
def test_quantiles_are_within_one_bin_of_numpy(seed):
    rng = np.random.default_rng(seed)
    latencies = rng.lognormal(np.log(5e-4), 0.8, size=int(rng.integers(10, 20000)))
    histogram = LatencyHistogram()
    for value in latencies:
        histogram.add(float(value))
    assert histogram.n == latencies.size and histogram.max == latencies.max()
    for q in (0.5, 0.9, 0.99, 1.0):
        exact = np.quantile(latencies, q, method='inverted_cdf')
        assert exact <= histogram.quantile(q) <= exact + LatencyHistogram.BIN


def test_above_the_last_bin_the_maximum_is_kept():
    histogram = LatencyHistogram()
    for value in (1e-4, 2e-4, 0.5):
        histogram.add(value)
    assert histogram.quantile(1.0) == 0.5 and histogram.max == 0.5
    assert 'max 500000 us over 3 states' in histogram.describe()
    assert LatencyHistogram().describe() == 'no state-to-command latency measured'
