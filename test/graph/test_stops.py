"""
Every stop is clean (SPEC 9, "Stops"): the rule without processes, then a hunt.

The hunt starts each command as a terminal's foreground job would have it (SIGINT at its
default disposition, a process group of its own) and sends it 1 to 3 signals, INT or
TERM, to the process or its group, at moments spread over its whole life, drawn from a
seed it prints. Each time: it ends within STOP_BOUND s of the first signal, with 128 +
that signal, one line saying it stopped and what it kept, no traceback or warning,
no process left behind, and every bag it wrote readable (finalized unless a second
signal hurried the stop). ``QUAD_SIGNAL_MOMENTS`` sets the moments per command (3).
"""

import os
import random
import signal
import subprocess
import sys
import time

from domains import next_domain
import pytest
from quad_smc_nn import procs
from quad_smc_nn.bag import reader
from quad_smc_nn.protocols.stops import install, restore, StopRule
from quad_smc_nn.ros import topics

BIN = os.path.dirname(sys.executable)
STOP_BOUND = 15.0  # s: the longest stop allowed (measured here: docs/reliability.md)
MOMENTS = int(os.environ.get('QUAD_SIGNAL_MOMENTS', '3'))
SEED = int(os.environ.get('QUAD_SIGNAL_SEED', str(int(time.time()) % 100000)))


def _pid_after(seconds):
    time.sleep(seconds)
    return os.getpid()


def test_a_pools_workers_are_found_and_stopped():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from quad_smc_nn.workers import leave_signals_to_parent, pool_processes, stop_pool
    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context('spawn'),
                               initializer=leave_signals_to_parent)
    started = {f.result(timeout=120) for f in [pool.submit(_pid_after, 1.0) for _ in range(2)]}
    futures = [pool.submit(time.sleep, 60) for _ in range(2)]
    workers = pool_processes(pool)
    assert {w.pid for w in workers} == started  # both started (their initializer ran)
    assert len(workers) == 2 and all(w.is_alive() for w in workers)
    for worker in workers:
        os.kill(worker.pid, signal.SIGTERM)  # ignored: the parent decides
    time.sleep(0.3)  # the signal's chance to (not) end them
    assert all(w.is_alive() for w in workers)
    start = time.monotonic()
    stop_pool(pool, hurry=lambda: True)  # a hurried stop kills them
    # (by /proc: Process.is_alive() says True for a moment when the pool's own manager
    # thread reaps the killed worker first: its waitpid then fails with ECHILD)
    from quad_smc_nn.procs import alive
    assert not any(alive(w.pid) for w in workers) and time.monotonic() - start < 10
    from concurrent.futures import wait
    wait(futures, timeout=30)  # the pool's manager thread marks them once it sees the deaths
    assert all(f.cancelled() or f.done() for f in futures)


class _SignalWhilePickled:
    """An initializer argument that sends this process SIGINT as the pool launches a worker."""

    def __reduce__(self):
        os.kill(os.getpid(), signal.SIGINT)  # (pickled in the parent, mid-launch)
        return (str, ())


def _group():
    return os.getpgid(0)


def test_a_signal_while_a_worker_starts_is_kept_and_the_worker_is_out_of_the_group():
    # The command's other threads must not take the signal and lose it (they did when the
    # command ignored the signals while starting a worker, so that the worker inherited them
    # ignored), and the worker must not get the group's signals before its initializer ran.
    import threading
    from quad_smc_nn.workers import pool, stop_pool
    rule, idle = StopRule(), threading.Event()
    other = threading.Thread(target=idle.wait, daemon=True)  # a thread that could take it
    other.start()
    previous = install(rule)
    try:
        workers = pool(1, str, (_SignalWhilePickled(),))
        try:
            group = workers.submit(_group).result(timeout=120)
        finally:
            stop_pool(workers, hurry=lambda: True)
    finally:
        restore(previous)
        idle.set()
    assert rule.signals == [signal.SIGINT]
    assert group != os.getpgid(0)


def _big_result(size):
    return bytes(size)


def _writing_to_a_pipe(pid):
    try:
        with open(f'/proc/{pid}/wchan') as stream:
            return stream.read().endswith('pipe_write')  # (waiting for its reader to take more)
    except OSError:
        return False


def test_a_worker_killed_while_it_sends_its_result_does_not_hang_the_command():
    # The pool's manager thread then reads the rest of the message forever, and the
    # interpreter's exit joins it: stop_pool must end that read (workers._unstick).
    from concurrent.futures import wait
    from quad_smc_nn.workers import leave_signals_to_parent, pool, pool_processes, stop_pool
    size = 100_000_000
    workers = pool(1, leave_signals_to_parent)
    future = workers.submit(_big_result, size)
    worker = pool_processes(workers)[0]
    deadline = time.monotonic() + 60
    while not _writing_to_a_pipe(worker.pid) and not future.done():
        assert time.monotonic() < deadline, 'the worker never sent its result'
        time.sleep(0.0005)
    assert not future.done()  # mid-way through its result
    os.kill(worker.pid, signal.SIGKILL)
    thread = workers._executor_manager_thread
    try:
        stop_pool(workers, hurry=lambda: True)
        assert not thread.is_alive(), 'the pool manager still reads the killed result'
        wait([future], timeout=10)
        assert future.done()
    finally:
        if thread.is_alive():  # (so that a failure here does not hang pytest's exit)
            thread.result_queue._writer.close()


# The hunt ------------------------------------------------------------------------------

def _env(domain):
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'AMENT_PREFIX_PATH': sys.prefix, 'ROS_DOMAIN_ID': str(domain)}


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('flown') / 'run'
    domain = next_domain()
    done = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--duration', '3',
                           '--out', str(out), '--no-eval', '--quiet', '--domain-id',
                           str(domain)], env=_env(domain), capture_output=True, text=True,
                          timeout=240)
    assert done.returncode == 0, done.stderr
    return str(out / 'bag')


def _commands(out, domain, bag):
    """Each command with its life (s) unsignalled on this machine (measured 2026-12-21)."""
    d = ['--domain-id', str(domain)]
    return {
        'run': ([os.path.join(BIN, 'quad_bringup'), 'run', '--duration', '2', '--no-plots',
                 '--quiet', '--out', out, *d], 3.5),
        'study': ([os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--cases', 'smc:0.8',
                   'smc_nn:0.8', '--trajectories', 'circle', '--duration', '2', '--jobs', '1',
                   '--no-plots', '--quiet', '--out', out, *d], 6.5),
        'study_parallel': ([os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--cases',
                            'smc:0.8', 'smc_nn:0.8', '--trajectories', 'circle', '--duration',
                            '2', '--jobs', '2', '--no-plots', '--quiet', '--out', out, *d], 6.0),
        'study_ray': ([os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--cases', 'smc:0.8',
                       'smc_nn:0.8', '--trajectories', 'circle', '--duration', '2', '--engine',
                       'ray', '--no-plots', '--quiet', '--out', out, *d], 19.8),
        'offline': ([os.path.join(BIN, 'quad_study'), '--offline', '--duration', '30',
                     '--cases', 'smc:0.8', 'smc_nn:0.8', '--no-plots', '--out', out], 3.3),
        'robustness': ([os.path.join(BIN, 'quad_study'), '--robustness', '--seeds', '1',
                        '--duration', '11', '--trajectories', 'spiral', '--no-plots',
                        '--jobs', '2', '--out', out], 8.5),
        'robustness_ray': ([os.path.join(BIN, 'quad_study'), '--robustness', '--engine', 'ray',
                            '--seeds', '1', '--duration', '11', '--trajectories', 'spiral',
                            '--no-plots', '--jobs', '2', '--out', out], 11.0),
        'eval': ([os.path.join(BIN, 'quad_eval'), bag, bag, '--out', out], 4.0),
    }


def _start(argv, env):
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _left(out, session):
    from quad_smc_nn.analysis.ray_head import OWNER  # (a local Ray head's own session)
    return [p for p in procs.processes() if out in ' '.join(p.argv) or p.pgid == session
            or f'{OWNER}={session}' in p.environ()]


def _bags(out):
    for folder, dirs, files in os.walk(out):
        if any(f.endswith('.mcap') for f in files):
            yield folder


def _catches_stop_signals(pid):
    """Whether process ``pid`` has handlers for SIGINT and SIGTERM (its SigCgt mask)."""
    try:
        with open(f'/proc/{pid}/status') as stream:
            caught = next(int(line.split()[1], 16) for line in stream
                          if line.startswith('SigCgt:'))
    except (OSError, StopIteration):
        return False
    return all(caught >> (s - 1) & 1 for s in (signal.SIGINT, signal.SIGTERM))


def _trial(tool, argv, env, out, moment, signals):
    """Signal one run of ``argv``; return what happened (asserting the stop's rules)."""
    proc = _start(argv, env)
    # The moments count from the command's first line (bringup_scripts/entry.py): before
    # it, in the interpreter's own start (about 40 ms here), no program handles a signal.
    deadline = time.monotonic() + 30
    while not _catches_stop_signals(proc.pid) and proc.poll() is None:
        assert time.monotonic() < deadline, f'{tool} never set its stop handlers'
        time.sleep(0.001)
    time.sleep(moment)  # the moment of the first signal (drawn from the seed)
    if proc.poll() is not None:
        stdout, stderr = proc.communicate()
        assert proc.returncode == 0, f'{tool} failed before the signal:\n{stderr}'
        return 'done before'
    first = time.monotonic()
    for k, (signum, to_group, gap) in enumerate(signals):
        if k:
            time.sleep(gap)
        if proc.poll() is None:
            (os.killpg if to_group else os.kill)(proc.pid, signum)
    try:
        stdout, stderr = proc.communicate(timeout=STOP_BOUND + 60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        raise AssertionError(f'{tool} hung after {signals}:\n{stderr[-3000:]}')
    took = time.monotonic() - first
    what = f'{tool} at {moment:.2f} s, {signals}: exit {proc.returncode} in {took:.1f} s'
    assert took < STOP_BOUND, what
    assert 'Traceback' not in stderr and 'KeyboardInterrupt' not in stderr, \
        f'{what}\n{stderr}'
    assert 'leaked' not in stderr, f'{what}\n{stderr}'
    name = signal.Signals(signals[0][0]).name
    if proc.returncode == 0:  # it had ended in the instant before the signal
        assert 'stopped by' not in stderr, f'{what}\n{stderr}'
        return 'done before'
    assert proc.returncode == 128 + signals[0][0], f'{what}\n{stderr}'
    lines = [x for x in stderr.splitlines() if f'stopped by {name}' in x]
    assert len(lines) == 1, f'{what}: one line saying the stop\n{stderr}'
    deadline = time.monotonic() + 10.0
    while _left(out, proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _left(out, proc.pid), f'{what}: left {[p.argv[:3] for p in _left(out, proc.pid)]}'
    for bag in _bags(out):
        info = reader.summary(bag)  # readable, whatever happened
        if len(signals) == 1:
            assert info['finalized'], f'{what}: {bag} not finalized'
    return f'stopped in {took:.1f} s'


@pytest.mark.parametrize('tool', ['run', 'study', 'study_parallel', 'offline', 'robustness',
                                  'eval', 'study_ray', 'robustness_ray'])
def test_a_stop_at_any_moment_is_clean(tool, tmp_path, recorded_bag):
    rng = random.Random(f'{SEED}-{tool}')
    print(f'QUAD_SIGNAL_SEED={SEED} ({tool})')
    outcomes = []
    for n in range(MOMENTS):
        out, domain = str(tmp_path / f'{n}'), next_domain()
        argv, life = _commands(out, domain, recorded_bag)[tool]
        # Spread over the life: one moment per slice, anywhere in it (the first slice
        # holds the start: imports, the graph coming up).
        moment = (n + rng.random()) * life / MOMENTS
        count = rng.choice([1, 1, 2, 3])
        signals = [(rng.choice([signal.SIGINT, signal.SIGTERM]), rng.random() < 0.5,
                    rng.uniform(0.0, 1.0)) for _ in range(count)]
        outcomes.append(_trial(tool, argv, _env(domain), out, moment, signals))
    print(f'{tool}: {outcomes}')
    assert any(o.startswith('stopped') for o in outcomes), outcomes  # the hunt hit its life


def test_the_nodes_by_hand_stop_cleanly_on_either_signal(tmp_path):
    # As the ros2/examples nodes do: the signal ends the spin, the node is destroyed,
    # rclpy shut down, exit 0; the recorder finalizes its bag (3: it lacks messages).
    import bag_harness as bh
    import graph_harness as gh
    rng = random.Random(f'{SEED}-nodes')
    print(f'QUAD_SIGNAL_SEED={SEED} (nodes)')
    domain, bag = next_domain(), tmp_path / 'bag'
    recorder = bh.start_recorder(str(bag), gh.node_env(domain))
    observer = gh.Observer(domain, [topics.ODOM])
    graph = gh.Graph(domain, {'graph.time_mode': 'realtime', 'sim.duration': 0.0,
                              'sim_node.wait_for_subscribers': 3})
    try:
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > 1.0, 90, 'a second of flight')
        order = list(graph.processes.items())
        rng.shuffle(order)
        for name, process in order:
            time.sleep(rng.uniform(0.0, 0.5))  # the moment, drawn from the seed
            process.send_signal(rng.choice([signal.SIGINT, signal.SIGTERM]))
            assert process.wait(timeout=STOP_BOUND) == 0, graph.output(name)
            assert 'Traceback' not in graph.output(name), graph.output(name)
        recorder.send_signal(rng.choice([signal.SIGINT, signal.SIGTERM]))
        output, _ = recorder.communicate(timeout=STOP_BOUND)
    finally:
        observer.close()
        graph.stop()
        if recorder.poll() is None:
            recorder.kill()
    assert recorder.returncode in (0, 3) and 'Traceback' not in output, output
    assert reader.summary(str(bag))['finalized']


@pytest.mark.parametrize('tool', ['study', 'offline'])
def test_a_stopped_study_goes_on_where_it_stopped(tool, tmp_path):
    out, domain = str(tmp_path / 'out'), next_domain()
    argv, _ = _commands(out, domain, '')[tool]
    first = (os.path.join(out, 'runs', 'smc-circle-d0.8', 'run.json') if tool == 'study'
             else os.path.join(out, 'flights', 'smc-circle-d0.8.json'))
    proc = _start(argv, _env(domain))
    deadline = time.monotonic() + 120
    while not os.path.exists(first) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)  # once the first flight is kept
    _, stderr = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.fail(f'{tool} ended before the stop: make its flights longer')
    assert proc.returncode == 130 and 'the same command flies the rest' in stderr, stderr
    kept = os.path.getmtime(first)
    again = subprocess.run(argv, env=_env(domain), capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    assert 'kept from before' in again.stdout, again.stdout
    assert os.path.getmtime(first) == kept  # not flown again


def test_a_killed_command_leaves_no_ray_process_behind(tmp_path):
    # The local Ray head runs in a session of its own (quad_smc_nn/analysis/ray_head.py):
    # no group's signal reaches it, so it must die with the command, and Ray's processes
    # with it, even when the command is killed and cannot stop it.
    from quad_smc_nn.analysis.ray_head import OWNER
    out, domain = str(tmp_path / 'out'), next_domain()
    argv, _ = _commands(out, domain, '')['robustness_ray']
    proc = _start(argv, _env(domain))
    mark = f'{OWNER}={proc.pid}'
    head = lambda: [p for p in procs.processes() if mark in p.environ()]  # noqa: E731
    deadline = time.monotonic() + 120
    while proc.poll() is None and not any(p.argv[0].startswith('ray::') for p in head()):
        assert time.monotonic() < deadline, 'the local Ray head never came up'
        time.sleep(0.05)  # till Ray's agents or workers run (they outlived a killed raylet)
    assert proc.poll() is None, proc.communicate()[1]
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    deadline = time.monotonic() + 20
    while head() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not head(), [p.argv[:3] for p in head()]
