"""The observer rules without ROS: a recording's gaps, the lockstep gate, stalls, exit codes."""

import signal

from hypothesis import given, settings, strategies as st
import pytest
from quad_smc_nn.protocols.observers import ObserverGate, ReaderGate, StallWatch
from quad_smc_nn.protocols.outcome import (BAD_INPUT, COMPLETE, FLIGHT_FAILED, Outcome,
                                           RECORD_INCOMPLETE, signal_code)
from quad_smc_nn.protocols.recording import Gap, GapCounter, summary_line
from quad_smc_nn.ros import topics


def _stamp(topic, data):
    return data  # the tests pass each message's stamp (ns) as its data


def _feed(counter, topic, writer, fates, period=4_000_000):
    """Publish messages 1..N of one writer; fate per message: 'ok', 'lost' or 'unwritten'."""
    for k, fate in enumerate(fates, start=1):
        if fate != 'lost':
            counter.taken(topic, writer, k, k * period, recorded=fate == 'ok')


def test_a_complete_stream_has_no_gap():
    counter = GapCounter(_stamp)
    _feed(counter, topics.ODOM, None, ['ok'] * 500)
    assert counter.gaps() == [] and counter.missing() == {}
    assert summary_line([]) == 'the record is complete'


def test_a_skipped_run_is_one_gap_bounded_by_its_neighbours():
    counter = GapCounter(_stamp)
    fates = ['ok'] * 100 + ['lost'] * 1250 + ['ok'] * 100
    _feed(counter, topics.ODOM, None, fates)
    assert counter.gaps() == [Gap(topics.ODOM, 1250, 100 * 4_000_000, 1351 * 4_000_000,
                                  'not received')]
    gap = counter.gaps()[0]
    assert gap.describe() == ('/quad/odom: 1,250 messages not received after t = 0.400 s '
                              'before t = 5.404 s')


def test_messages_not_written_are_counted_to_the_end():
    counter = GapCounter(_stamp)
    _feed(counter, topics.CLOCK, None, ['ok'] * 10 + ['unwritten'] * 7)
    assert counter.gaps() == [Gap(topics.CLOCK, 7, 40_000_000, None, 'not written', True)]
    assert counter.last_recorded_ns() == 40_000_000
    assert 'to the end' in counter.gaps()[0].describe()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(['ok', 'ok', 'ok', 'lost', 'unwritten']), min_size=1,
                max_size=80))
def test_the_count_of_missing_messages_is_exact(fates):
    counter = GapCounter(_stamp)
    _feed(counter, '/t', b'A', fates)
    taken = [k for k, f in enumerate(fates) if f != 'lost']
    # What is missing: every message between the first and the last one taken that is not
    # recorded (what a writer sent before the reader's first take, or after its last, is
    # unknown to the reader, as in DDS; the orchestrator's bag check knows the flight's end).
    expected = sum(1 for f in fates[taken[0]:taken[-1] + 1] if f != 'ok') if taken else 0
    assert sum(g.missing for g in counter.gaps()) == expected
    for gap in counter.gaps():
        if gap.after_ns is not None and gap.before_ns is not None:
            assert gap.before_ns - gap.after_ns == (gap.missing + 1) * 4_000_000
        assert gap.to_end == (gap.before_ns is None)


def test_writers_of_one_topic_are_counted_apart():
    counter = GapCounter(_stamp)
    for k in range(1, 50):  # two writers interleaved, each numbering its own samples
        counter.taken(topics.MARKERS, b'sim', k, k, True)
        if k % 10:  # the trajectory node's every tenth lost
            counter.taken(topics.MARKERS, b'traj', k, k, True)
    assert counter.missing() == {topics.MARKERS: 4}
    assert [g.missing for g in counter.gaps()] == [1, 1, 1, 1]


def test_a_writer_numbering_from_one_again_is_a_new_writer_not_a_gap():
    counter = GapCounter(_stamp)
    _feed(counter, topics.COMMAND, None, ['ok'] * 30)  # a controller, then its restart
    _feed(counter, topics.COMMAND, None, ['ok'] * 30)
    _feed(counter, topics.REFERENCE, None, ['ok'])  # restarted after its first message
    _feed(counter, topics.REFERENCE, None, ['ok'] * 3)
    assert counter.gaps() == [] and counter.missing() == {}


def test_the_summary_line_names_the_worst_topics_and_the_span():
    gaps = [Gap(topics.ODOM, 1250, 8_000_000_000, 13_000_000_000, 'not received'),
            Gap(topics.CLOCK, 5000, 8_000_000_000, 13_000_000_000, 'not received'),
            Gap(topics.REFERENCE, 1, 2_000_000_000, 2_008_000_000, 'not received')]
    line = summary_line(gaps)
    assert line == ('the record is incomplete: 6,251 messages of 3 topics are not in the bag '
                    'after t = 2.000 s up to t = 13.000 s (/clock 5,000, /quad/odom 1,250, '
                    '/quad/reference 1; 3 gaps)')
    one = summary_line([Gap(topics.ODOM, 2, 1_000_000_000, None, 'not written', True)])
    assert '2 messages of 1 topic are' in one and 'to the end' in one and '1 gap)' in one


def test_the_gate_opens_every_so_many_samples():
    gate = ObserverGate(10000)
    assert [k for k in range(0, 40001) if gate.due(k)] == [10000, 20000, 30000, 40000]
    with pytest.raises(ValueError):
        ObserverGate(0)


def test_a_stall_is_said_once_after_its_delay_and_its_end_once():
    watch = StallWatch('lockstep: waiting', 1.0)
    assert watch.waiting(10.0) is None and watch.waiting(10.9) is None
    assert watch.waiting(11.2, 'mcap_recorder_node') == ('lockstep: waiting for 1.2 s '
                                                         '(mcap_recorder_node)')
    assert watch.waiting(15.0) is None  # once per stall
    assert watch.ended(17.5) == 'lockstep: waiting: went on after 7.5 s'
    assert watch.stalls == 1
    assert watch.waiting(20.0) is None and watch.ended(20.5) is None  # a short one: nothing


def test_the_reader_gate_holds_the_due_sample_until_the_readers_have_all():
    gate = ReaderGate(4, after=1.0)
    assert [k for k in range(1, 13) if gate.hold(k, ('inputs', k))] == [4, 8, 12]
    assert gate.held == ('inputs', 12)
    readers = []
    assert gate.looked(False, 10.0, lambda: readers.append(1) or 'rec') is None
    line = gate.looked(False, 11.25, lambda: 'mcap_recorder_node')
    assert line == ('warning', f'{ReaderGate.WHAT} for 1.2 s (mcap_recorder_node)')
    assert gate.looked(False, 20.0) is None  # said once per stall
    assert gate.looked(True, 21.5) == ('info', f'{ReaderGate.WHAT}: went on after 11.5 s')
    assert gate.looked(True, 22.0) is None and gate.watch.stalls == 1
    assert gate.release() == ('inputs', 12) and gate.held is None
    assert gate.looked(False, 30.0) is None and gate.looked(True, 30.5) is None  # short


def test_exit_codes_follow_one_precedence():
    outcome = Outcome()
    assert outcome.code() == COMPLETE == 0
    outcome.record_incomplete('gaps')
    assert outcome.code() == RECORD_INCOMPLETE == 3
    outcome.flight_failed('the vehicle fell')
    assert outcome.code() == FLIGHT_FAILED == 1
    outcome.refused('--duration -1')
    assert outcome.code() == BAD_INPUT == 2
    outcome.stopped(signal.SIGTERM)
    outcome.stopped(signal.SIGINT)  # the first signal says how it ended
    assert outcome.code() == 143 == signal_code(signal.SIGTERM)
    assert signal_code(signal.SIGINT) == 130
    assert outcome.describe() == 'stopped by SIGTERM'


def test_realtime_writers_keep_their_history_and_lockstep_ones_keep_all():
    from quad_smc_nn.core.node_params import GraphParams
    from quad_smc_nn.ros.writers import writer_depth
    realtime = GraphParams(time_mode='realtime', writer_history=5.0)
    assert writer_depth(realtime, 250.0) == 1250 and writer_depth(realtime, 1000.0) == 5000
    assert writer_depth(realtime, 1.0) == 5
    assert writer_depth(GraphParams(time_mode='realtime', writer_history=60.0),
                        20000.0) == topics.MAX_HISTORY
    assert writer_depth(GraphParams(time_mode='lockstep'), 250.0) == 0
    from rclpy.qos import HistoryPolicy
    assert topics.qos(topics.ODOM, 0).history == HistoryPolicy.KEEP_ALL
    kept = topics.qos(topics.ODOM, 1250)
    assert kept.history == HistoryPolicy.KEEP_LAST and kept.depth == 1250
