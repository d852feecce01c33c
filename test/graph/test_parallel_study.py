"""quad_bringup study --jobs 2: two real graphs fly at once, each in a domain of its own."""

import json
import os
import re
import subprocess
import sys

from domains import next_domain
import numpy as np
import pytest
from quad_smc_nn.analysis.study import paper_matrix, parse_case
from quad_smc_nn.bag.flight_log import bag_scenario, flight_log
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.scenario import Scenario

BIN = os.path.dirname(sys.executable)
STAMP = re.compile(r'^\[(?:INFO|WARN)\] \[(\d+\.\d+)\] \[\w+\]: ', re.M)
REPRODUCTION_BOUND = 1e-6  # m, as test_graph_flights: lockstep reproduces fly()
CASES = ('smc_nn:0', 'smc:0.8', 'smc_nn:0.8')


def _graph_interval(run_dir):
    """Return the wall times (s) of the first and the last log line of a run's four nodes."""
    stamps = [float(m.group(1)) for log in (run_dir / 'logs').glob('*.log')
              for m in STAMP.finditer(log.read_text())]
    assert stamps, run_dir
    return min(stamps), max(stamps)


@pytest.mark.slow
def test_a_study_flies_two_graphs_at_once_each_in_its_own_domain(tmp_path):
    out = tmp_path / 'study'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', AMENT_PREFIX_PATH=sys.prefix,
               ROS_DOMAIN_ID=str(next_domain()))
    proc = subprocess.run(
        [os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--cases', *CASES,
         '--trajectories', 'circle', '--duration', '10', '--jobs', '2', '--no-plots', '--quiet',
         '--out', str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert '2 graphs at once' in proc.stdout
    order = re.findall(r'\] (\S+) \(domain (\d+)\)', proc.stdout)  # as handed to the workers
    names = [name for name, _ in order]
    assert sorted(names) == sorted(['smc_nn-circle-d0', 'smc-circle-d0.8', 'smc_nn-circle-d0.8'])
    assert order[0][1] == env['ROS_DOMAIN_ID'] != order[1][1]  # one domain each
    # Each lockstep graph on CPUs of its own: the sims' affinities, read as they started.
    cpus = dict(re.findall(r'\] (\S+): [\d.]+ s wall, \d+ states recorded(?:, on CPU ([\d,]+))?',
                           proc.stdout))
    assert sorted(cpus) == sorted(names), proc.stdout
    machine = sorted(os.sched_getaffinity(0))
    if len(machine) >= 2:
        first, second = ({int(c) for c in cpus[n].split(',')} for n in names[:2])
        assert first and second and not first & second, cpus
        assert first | second <= set(machine)
    else:
        assert not any(cpus.values()), cpus  # one CPU: nothing to pin to
    # The first two graphs were up at once (their nodes' logs overlap in wall time; one
    # sim may still wait to start flying, see docs/graph.md#time-modes).
    (start_a, end_a), (start_b, end_b) = (_graph_interval(out / 'runs' / n) for n in names[:2])
    assert start_a < end_b and start_b < end_a, (start_a, end_a, start_b, end_b)
    # Lockstep still reproduces the offline core, flight by flight.
    for name in names:
        bag = str(out / 'runs' / name / 'bag')
        scenario, _ = bag_scenario(bag)
        log, _ = flight_log(bag, scenario)
        offline = fly(scenario, keys=('t', 'position'))
        assert len(log['t']) == len(offline['t'])
        assert np.abs(log['position'] - offline['position']).max() < REPRODUCTION_BOUND, name
    # The report keeps the matrix's order, whichever flight ended first.
    report = json.loads((out / 'report' / 'study.json').read_text())
    assert [r['scenario']['name'] for r in report['runs']] == [
        s.name for s in paper_matrix(Scenario().with_(sim={'duration': 10.0}), cases=[
            parse_case(c) for c in CASES], trajectories=['circle'])]
    assert report['graphs_at_once'] == 2
