"""The recorder node over real DDS: counts, three readers, SIGINT/SIGTERM/kill -9, quad_bag."""

import os
import signal
import subprocess
import sys
import time

from bag_harness import (BIN, check_message, index_of, ROOT, ros_env, run_publisher,
                         start_recorder, stop_recorder, TOPICS, VENV)
import graph_harness as gh
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from quad_smc_nn.bag import reader as bag_reader
from quad_smc_nn.ros.runtime import can_leave_idle
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

os.environ.setdefault('AMENT_PREFIX_PATH', str(VENV))
COUNT, RATE = 300, 250.0


def record(tmp_path, slot, count=COUNT, params=(), topics=None, signum=signal.SIGINT):
    """Record the publisher's messages; return (bag dir, counts sent, recorder output)."""
    env = ros_env(slot)
    out = tmp_path / f'bag{slot}'
    recorder = start_recorder(out, env, *params)
    try:
        sent = run_publisher(env, count, RATE, topics)
    except BaseException:
        recorder.kill()
        raise
    log = stop_recorder(recorder, signum)
    assert recorder.returncode == 0, log
    return out, sent, log


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    return record(tmp_path_factory.mktemp('recording'), slot=0)


def test_sigint_gives_a_finalized_bag_with_every_message(recording):
    out, sent, log = recording
    info = bag_reader.summary(str(out))
    assert info['finalized']
    assert info['statistics_message_count'] == info['message_count']
    for topic, count in sent.items():
        assert info['topics'][topic]['count'] == count, (topic, log)
    assert 'wrote' in log and '/quad/odom: 300' in log


def test_three_readers_decode_the_published_values(recording):
    out, sent, _ = recording
    mcap_path = bag_reader.mcap_file(str(out))
    seen = {topic: [] for topic in sent}
    with open(mcap_path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=list(sent)):
            i = index_of(channel.topic, decoded)
            check_message(channel.topic, decoded, i)
            seen[channel.topic].append(i)
            assert 0 < message.publish_time and 0 < message.log_time
        for channel in reader.get_summary().channels.values():
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    assert all(sorted(v) == list(range(sent[t])) for t, v in seen.items())

    store = get_typestore(Stores.EMPTY)
    with Reader(out) as reader:
        wanted = [c for c in reader.connections if c.topic in sent]
        for connection in wanted:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            assert connection.msgcount == sent[connection.topic]
        counted = dict.fromkeys(sent, 0)
        for connection, _, raw in reader.messages(connections=wanted):
            msg = store.deserialize_cdr(raw, connection.msgtype)
            check_message(connection.topic, msg, index_of(connection.topic, msg))
            counted[connection.topic] += 1
        assert counted == sent
        clock = next(c for c in wanted if c.topic == '/clock')
        assert clock.ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'

    for topic, type_name, _, _, msg in bag_reader.read_messages(str(out), ['/quad/reference']):
        assert type_name == TOPICS[topic][0]
        check_message(topic, msg, index_of(topic, msg))


def test_sigterm_gives_a_finalized_bag_of_the_selected_topics(tmp_path):
    out, sent, _ = record(tmp_path, slot=1, count=100, signum=signal.SIGTERM,
                          topics=['/quad/odom', '/clock'],
                          params=['topics:=[/quad/odom, /clock]', 'executor:=single',
                                  'compression:=zstd'])
    with open(bag_reader.mcap_file(str(out)), 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == sent
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    # The SingleThreadedExecutor gives the send time (publish_time <= log_time).
    for raw in bag_reader.iter_raw(str(out)):
        assert raw.publish_time <= raw.log_time


def test_kill9_keeps_the_messages_of_finished_chunks(tmp_path):
    env = ros_env(2)
    out = tmp_path / 'killed'
    chunk_size = 4096
    recorder = start_recorder(out, env, f'chunk_size:={chunk_size}')
    try:
        sent = run_publisher(env, COUNT, RATE)
        total = sum(sent.values())
        per_chunk = chunk_size // (31 + 12) + 1  # smallest message record: a Clock
        deadline = time.monotonic() + 30.0
        while bag_reader.summary(str(out))['message_count'] < total - per_chunk:
            assert time.monotonic() < deadline, 'finished chunks did not reach the file'
            time.sleep(0.1)
    finally:
        recorder.kill()
        recorder.communicate()
    info = bag_reader.summary(str(out))
    assert not info['finalized']
    assert info['message_count'] >= total - per_chunk
    odom = [index_of('/quad/odom', m[4])
            for m in bag_reader.read_messages(str(out), ['/quad/odom'])]
    assert odom == list(range(len(odom))) and len(odom) >= COUNT - per_chunk
    result = quad_bag('info', str(out))
    assert result.returncode == 0 and 'finalized:   NO' in result.stdout


def quad_bag(*args, **kwargs):
    return subprocess.run([os.path.join(BIN, 'quad_bag'), *args], cwd=ROOT,
                          env=ros_env(3), capture_output=True, text=True, timeout=120,
                          **kwargs)


def test_quad_bag_info_and_export(recording, tmp_path):
    out, sent, _ = recording
    result = quad_bag('info', str(out))
    assert result.returncode == 0, result.stderr
    assert 'finalized:   yes' in result.stdout
    for topic in sent:
        line = next(x for x in result.stdout.splitlines() if x.split()[:1] == [topic])
        assert line.split()[1:3] == [TOPICS[topic][0], str(sent[topic])]
    result = quad_bag('export', str(out), '--format', 'csv', '--out', str(tmp_path / 'csv'),
                      '--topics', '/quad/odom')
    assert result.returncode == 0, result.stderr
    lines = (tmp_path / 'csv' / 'quad__odom.csv').read_text().splitlines()
    header = lines[0].split(',')
    assert len(lines) == COUNT + 1
    assert {'log_time', 'header.stamp', 'pose.pose.position.x', 'pose.covariance[35]'} <= set(
        header)
    first = dict(zip(header, lines[1].split(',')))
    assert float(first['header.stamp']) == pytest.approx(100.0)
    result = quad_bag('export', str(out), '--format', 'npz', '--out', str(tmp_path / 'npz'))
    assert result.returncode == 0, result.stderr
    import numpy as np
    with np.load(result.stdout.split()[-1]) as arrays:
        assert arrays['quad/rotor_command/velocity[2]'].tolist() == [
            float(i + 2) for i in range(COUNT)]
        assert len(arrays['clock/clock']) == COUNT


def test_log_time_is_the_reception_and_publish_time_the_writers_stamp(recording):
    # The recorder takes its readers itself, every poll_period: the log time is when DDS
    # received a message, not when the recorder got to it, and the publish time is the
    # writer's source timestamp (two different instants, the second before the first).
    out, _, _ = recording
    gaps = [m.log_time - m.publish_time for m in bag_reader.iter_raw(str(out))
            if not m.topic.startswith(('/rosout', '/parameter_events'))]
    assert len(gaps) >= 300
    assert all(0 <= gap < 1_000_000_000 for gap in gaps), (min(gaps), max(gaps))
    assert sum(1 for gap in gaps if gap > 0) >= 0.9 * len(gaps), 'times of one instant'


def _thread_values(pid: int, read) -> dict:
    """Return {thread name and id: read(tid)} of a process (threads that ended left out)."""
    found = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/comm') as stream:
                name = stream.read().strip()
            found[f'{name} {tid}'] = read(int(tid))
        except (FileNotFoundError, ProcessLookupError):
            continue  # the thread ended meanwhile
    return found


def _recorder_threads(tmp_path, params, read) -> dict:
    """Start a recorder with ``params``; return ``read`` of each thread once it has them all."""
    recorder = start_recorder(tmp_path / 'bag', ros_env(5), *params)
    try:
        # The bag directory exists once the node set its threads up (later ones inherit).
        gh.wait_for(lambda: (tmp_path / 'bag').is_dir()
                    and any(n.startswith('dds') for n in _thread_values(recorder.pid, read)),
                    30, 'the recorder and its middleware threads')
        return _thread_values(recorder.pid, read)
    finally:
        stop_recorder(recorder)


@pytest.mark.parametrize('nice', [None, 0, 12])
def test_the_recorder_yields_the_cpu_to_the_flight(tmp_path, nice):
    # Every thread, the middleware's too, gets the recorder's `nice` (default 5) added.
    own = os.getpriority(os.PRIO_PROCESS, 0)
    threads = _recorder_threads(tmp_path, [] if nice is None else [f'nice:={nice}'],
                                lambda tid: os.getpriority(os.PRIO_PROCESS, tid))
    want = min(19, own + (5 if nice is None else nice))
    assert threads and set(threads.values()) == {want}, threads


@pytest.mark.parametrize('params, want', [
    (['idle:=false'], os.SCHED_BATCH), (['idle:=false', 'batch:=false'], os.SCHED_OTHER)])
def test_a_woken_recorder_does_not_preempt_the_flight(tmp_path, params, want):
    # Without SCHED_IDLE every thread, the middleware's too, runs SCHED_BATCH or, batch
    # false, the default policy.
    threads = _recorder_threads(tmp_path, params, os.sched_getscheduler)
    assert len(threads) > 3 and set(threads.values()) == {want}, threads


def _children(pid: int) -> list:
    """Return the command lines of a process's children."""
    found = []
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/children') as stream:
                children = stream.read().split()
        except FileNotFoundError:
            continue
        for child in children:
            with open(f'/proc/{child}/cmdline', 'rb') as stream:
                found.append(stream.read().replace(b'\0', b' ').decode())
    return found


@pytest.mark.skipif(not can_leave_idle(), reason='leaving SCHED_IDLE needs CAP_SYS_NICE')
def test_the_recorder_runs_on_the_cpu_time_the_flight_leaves(tmp_path):
    # By default every thread runs SCHED_IDLE, watched by an idle_watch process of its own.
    recorder = start_recorder(tmp_path / 'bag', ros_env(6))
    try:
        gh.wait_for(lambda: (tmp_path / 'bag').is_dir() and set(
            _thread_values(recorder.pid, os.sched_getscheduler).values()) == {os.SCHED_IDLE},
            30, 'every recorder thread under SCHED_IDLE')
        watches = [c for c in _children(recorder.pid) if 'quad_smc_nn.ros.idle_watch' in c]
        assert len(watches) == 1 and f' {recorder.pid} 0.5' in watches[0], watches
    finally:
        log = stop_recorder(recorder)
    assert recorder.returncode == 0 and 'fell behind' not in log, log


@pytest.mark.skipif(not can_leave_idle(), reason='leaving SCHED_IDLE needs CAP_SYS_NICE')
def test_a_starved_recorder_returns_to_sched_batch_and_loses_nothing(tmp_path):
    # Its threads and a busy process share one CPU: under SCHED_IDLE the recorder would
    # get none of it; the watch returns it to SCHED_BATCH and every message is in the bag.
    env = ros_env(7)
    cpu = min(os.sched_getaffinity(0))
    recorder = start_recorder(tmp_path / 'bag', env)
    hog = None
    try:
        gh.wait_for(lambda: (tmp_path / 'bag').is_dir() and set(
            _thread_values(recorder.pid, os.sched_getscheduler).values()) == {os.SCHED_IDLE},
            30, 'every recorder thread under SCHED_IDLE')
        _thread_values(recorder.pid, lambda tid: os.sched_setaffinity(tid, {cpu}))
        hog = subprocess.Popen([sys.executable, '-c', f'import os\nos.sched_setaffinity(0, '
                                f'{{{cpu}}})\nwhile True:\n    pass'])
        sent = run_publisher(env, COUNT, RATE)
        gh.wait_for(lambda: set(_thread_values(recorder.pid, os.sched_getscheduler).values())
                    == {os.SCHED_BATCH}, 30, 'the recorder back under SCHED_BATCH')
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
        log = stop_recorder(recorder)
    assert recorder.returncode == 0, log
    assert log.count('fell behind under SCHED_IDLE (thread ') == 1, log
    info = bag_reader.summary(str(tmp_path / 'bag'))
    for topic, count in sent.items():
        assert info['topics'][topic]['count'] == count, (topic, log)


def test_quad_bag_errors_are_one_line_exit_2(tmp_path):
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file')
    for path in (tmp_path / 'missing', tmp_path / 'junk.mcap'):
        result = quad_bag('info', str(path))
        assert result.returncode == 2
        assert result.stderr.count('\n') == 1 and result.stderr.startswith('quad_bag: error:')


def test_recorder_refuses_a_non_empty_output_and_a_missing_one(tmp_path):
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'x').write_text('x')
    for params in (['-p', f'output:={tmp_path / "old"}'], []):
        result = subprocess.run(
            [os.path.join(BIN, 'mcap_recorder_node'), '--ros-args', *params],
            cwd=ROOT, env=ros_env(4), capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        errors = [x for x in result.stderr.splitlines() if 'RTPS_TRANSPORT_SHM' not in x]
        assert len(errors) == 1 and '[mcap_recorder_node]: output' in errors[0], result.stderr
