"""
The live view against the flight (issue 32); prints one JSON document.

Side by side in one run, for each time mode (``--modes``, default lockstep and realtime)
and ``--repeat`` times: a ``quad_bringup run`` of the default scenario without a live
view, the same with ``--live 0`` and no viewer, and with ``--viewers`` Foxglove clients
(test/live_client/client.mjs, Foxglove's own client and decoders), ``--stalled`` of them
never reading after they subscribed. Reported per flight: the exit code, its wall time
(quad_bringup's "flew in" line), the sim's final figures (real-time factor, overruns,
state-to-command latency p50/p99/max), the distinct states in the bag, and for the
watched flights the messages each reading viewer decoded; then the medians and the ratios
each case / plain.

Needs the test client installed (``./run_tests.sh`` does it, or ``npm ci`` in
test/live_client). Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
ROS_DOMAIN_ID ``--domain`` (default 98).

Usage: ``.venv/bin/python benchmarks/bench_live_view.py [--duration 20] [--repeat 3]``
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile

from common import env
from quad_smc_nn.bag import reader
from quad_smc_nn.ros import topics, wire

BIN = os.path.dirname(sys.executable)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLIENT = os.path.join(ROOT, 'test', 'live_client', 'client.mjs')


def _sim(run_dir):
    text = open(os.path.join(run_dir, 'logs', 'quad_sim_node.log')).read()
    line = [x for x in text.splitlines() if 'flight finished' in x][-1]
    pick = lambda pattern: re.search(pattern, line).group(1)  # noqa: E731
    return {'real_time_factor': float(pick(r'real-time factor ([\d.]+)')),
            'overruns': int(pick(r'overruns (\d+)')),
            'latency_p50_us': int(pick(r'p50 (\d+) us')),
            'latency_p99_us': int(pick(r'p99 (\d+) us')),
            'latency_max_us': int(pick(r'max (\d+) us'))}


def _fly(mode, duration, domain, out, live=False, viewers=0, stalled=0):
    argv = [os.path.join(BIN, 'quad_bringup'), 'run', '--time-mode', mode, '--duration',
            str(duration), '--domain-id', str(domain), '--no-eval', '--quiet', '--out', out]
    if live:
        argv += ['--live', '0']
    proc = subprocess.Popen(argv, env=env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    clients, lines = [], []
    for line in proc.stdout:
        lines.append(line)
        if 'live view at ' in line:
            url = line.split('live view at ')[1].split()[0]
            logs = [tempfile.TemporaryFile(mode='w+') for _ in range(viewers)]
            clients = [subprocess.Popen(  # (a pipe left unread would stall a client)
                ['node', CLIENT, url, '--seconds', str(3 * duration + 60), '--topics',
                 topics.ODOM] + (['--stall'] if k < stalled else []),
                stdout=logs[k], stderr=subprocess.DEVNULL, text=True)
                for k in range(viewers)]
            break
    rest, err = proc.communicate()
    lines += rest.splitlines()
    decoded = []
    for k, client in enumerate(clients):
        client.terminate()
        client.wait()
        logs[k].seek(0)
        if k >= stalled:
            decoded.append(logs[k].read().count('"event":"message"'))
        logs[k].close()
    flew = [x for x in lines if 'flew in ' in x]
    stamps = {wire.header_stamp_ns(m.data) for m in reader.iter_raw(
        os.path.join(out, 'bag'), topics=[topics.ODOM], ordered=False)}
    return {'exit': proc.returncode, 'error': err.strip().splitlines()[-1:] if
            proc.returncode else [],
            'wall_s': float(re.search(r'flew in ([\d.]+) s wall', flew[0]).group(1))
            if flew else None, 'states_in_bag': len(stamps),
            **_sim(out), **({'decoded_by_each_reading_viewer': decoded} if viewers else {})}


def main():
    """Fly and print the JSON document."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=20.0, help='sim s per flight')
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--modes', nargs='+', default=['lockstep', 'realtime'])
    parser.add_argument('--viewers', type=int, default=5)
    parser.add_argument('--stalled', type=int, default=2)
    parser.add_argument('--domain', type=int, default=98)
    args = parser.parse_args()
    result = {'cpus': os.cpu_count(), 'load_average': os.getloadavg(),
              'duration_s': args.duration, 'viewers': args.viewers, 'stalled': args.stalled}
    with tempfile.TemporaryDirectory() as scratch:
        for mode in args.modes:
            cases = {'plain': (), 'live_no_viewer': (True,),
                     'watched': (True, args.viewers, args.stalled)}
            runs = {kind: [] for kind in cases}
            for r in range(args.repeat):
                for kind, extra in cases.items():  # side by side, in turn
                    print(f'{mode} {kind} {r + 1}/{args.repeat}', file=sys.stderr, flush=True)
                    out = os.path.join(scratch, f'{mode}-{kind}-{r}')
                    runs[kind].append(_fly(mode, args.duration, args.domain, out, *extra))
            median = {kind: {key: statistics.median(run[key] for run in flights)
                             for key in ('wall_s', 'real_time_factor', 'latency_p99_us',
                                         'states_in_bag')}
                      for kind, flights in runs.items()}
            result[mode] = {'runs': runs, 'median': median, 'ratio_to_plain': {
                kind: {key: median[kind][key] / median['plain'][key]
                       for key in ('wall_s', 'real_time_factor', 'latency_p99_us')}
                for kind in cases if kind != 'plain'}}
    result['load_average_after'] = os.getloadavg()
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
