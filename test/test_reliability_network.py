"""
Reliability: no packet leaves loopback during a flight.

Design: read the TX packet counters of every non-loopback interface in /proc/net/dev
over a quiet baseline window just before (BASELINE s, nothing of ours running), then over
the window of a short lockstep flight (start to exit, a few seconds); the flight's delta
must not exceed the baseline's, scaled to the flight's window when that is longer (both
are normally 0; other traffic of the machine shows up in both). DDS discovery is
LOCALHOST only. The machine's other traffic is bursty, ours would be in every flight: up
to ATTEMPTS (baseline, flight) pairs are measured and one must pass.
"""

import time

import graph_harness as gh

from quad_smc_nn import conversions as cv


def _tx_packets():
    """Return the sum of TX packets of the non-loopback interfaces."""
    total = 0
    with open('/proc/net/dev') as f:
        for line in f.readlines()[2:]:
            name, _, fields = line.partition(':')
            if name.strip() != 'lo':
                total += int(fields.split()[9])
    return total


BASELINE = 4.0  # s
ATTEMPTS = 3


def _measure(duration):
    """Return (flight delta, baseline delta, flight window) of one baseline and flight."""
    baseline_start = _tx_packets()
    time.sleep(BASELINE)  # a measurement window, not a synchronisation
    baseline = _tx_packets() - baseline_start
    start = time.monotonic()
    domain = gh.next_domain()
    observer = gh.Observer(domain, [cv.ODOM])
    before = _tx_packets()
    with gh.Graph(domain, {'sim.duration': duration, 'sim_node.on_finish': 'exit',
                           'sim_node.wait_for_subscribers': 2}) as graph:
        gh.wait_for(lambda: graph.processes['quad_sim_node'].poll() is not None, 120,
                    'the flight to finish')
    window = time.monotonic() - start
    flight = _tx_packets() - before
    observer.close()
    assert observer.last_stamp(cv.ODOM) >= duration - 1e-6
    return flight, baseline, window


def test_a_flight_sends_nothing_off_loopback():
    tries = []
    for _ in range(ATTEMPTS):
        flight, baseline, window = _measure(3.0)
        tries.append((flight, baseline, window))
        if flight <= baseline * max(1.0, window / BASELINE):
            return
    raise AssertionError(f'TX packets off loopback (flight, baseline, window s): {tries}')
