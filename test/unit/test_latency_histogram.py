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


def test_the_meter_pairs_each_command_with_its_state_across_threads():
    import threading
    from quad_smc_nn.ros.latency import LatencyMeter
    meter = LatencyMeter(recent=10)
    for k in range(200):  # the physics thread's states, 1 ms apart
        meter.sent(k, k * 1e-3)
    assert len(meter._sent) == LatencyMeter.PENDING  # the oldest unanswered were dropped
    meter.answered(5, 1.0)  # dropped long ago: no latency
    assert meter.histogram.n == 0 and meter.diagnostics()['latency_samples'] == '0'
    meter.answered(150, 0.150 + 0.002)
    meter.answered(150, 0.2)  # a repeated answer counts once
    assert meter.histogram.n == 1 and abs(meter.recent[0] - 0.002) < 1e-12

    def physics():
        for k in range(1000, 21000):
            meter.sent(k, 0.0)
    thread = threading.Thread(target=physics)
    thread.start()  # the executor answers while the physics thread publishes
    for k in range(1000, 21000):
        meter.answered(k, 1e-4)
    thread.join()
    assert meter.histogram.n >= 2  # no "dictionary changed size" on either thread
    values = meter.diagnostics()
    assert values['latency_samples'] == str(len(meter.recent))
    assert float(values['latency_max_us']) > 0
