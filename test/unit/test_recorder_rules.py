"""The recorder's rules without ROS: topics, QoS, GID takes, names, write errors, the drain."""

import time

from hypothesis import given, settings, strategies as st
from quad_smc_nn.protocols.recorder import (adapted_qos, bag_record, by_writer_gid, Drain,
                                            DRAIN_BUDGET, DRAIN_IDLE, DRAIN_IDLE_SPINS,
                                            gap_lines, is_hidden, QUEUE_DEPTH, ReaderQoS,
                                            TopicSelection, WriteErrorRule, writer_name,
                                            wrote_line)
from quad_smc_nn.protocols.recording import Gap, summary_line
from quad_smc_nn.ros import topics
import yaml

_PART = st.text(alphabet='ab_', min_size=1, max_size=4)
_TOPIC = st.lists(_PART, min_size=1, max_size=3).map(lambda parts: '/' + '/'.join(parts))


def test_hidden_topics_have_a_part_that_starts_with_an_underscore():
    assert is_hidden('/_private') and is_hidden('/quad/_debug') and is_hidden('/_a/b')
    assert not is_hidden(topics.ODOM) and not is_hidden('/a_b/c_') and not is_hidden('/')


@settings(max_examples=300, deadline=None)
@given(_TOPIC, st.sets(_TOPIC, max_size=3), st.sets(_TOPIC, max_size=3))
def test_a_topic_is_recorded_when_named_or_visible_and_never_when_excluded(
        topic, named, excluded):
    selected = TopicSelection(named, excluded).selected(topic)
    if topic in excluded:
        assert not selected  # even when named
    elif named:
        assert selected == (topic in named)  # a hidden topic too, when named
    else:
        assert selected == (not is_hidden(topic))


def test_the_selection_is_said_in_order_or_as_all():
    assert TopicSelection().describe() == 'all'
    assert TopicSelection([topics.ODOM, topics.CLOCK]).describe() == '/clock, /quad/odom'
    selection = TopicSelection([topics.ODOM, '/_hidden'], [topics.ODOM])
    assert selection.selected('/_hidden') and not selection.selected(topics.ODOM)
    assert not TopicSelection(exclude=[topics.CLOCK]).selected(topics.CLOCK)
    assert not TopicSelection().selected('/_hidden')


_OFFER = st.fixed_dictionaries({'reliability': st.sampled_from(['reliable', 'best_effort']),
                                'durability': st.sampled_from(['transient_local', 'volatile'])})


@settings(max_examples=300, deadline=None)
@given(st.lists(_OFFER, max_size=5))
def test_the_reader_is_reliable_and_latched_only_if_every_publisher_is(offers):
    qos = adapted_qos(offers)
    reliable = bool(offers) and all(o['reliability'] == 'reliable' for o in offers)
    latched = bool(offers) and all(o['durability'] == 'transient_local' for o in offers)
    assert qos.reliability == ('reliable' if reliable else 'best_effort')
    assert qos.durability == ('transient_local' if latched else 'volatile')
    assert qos.history == ('keep_all' if reliable else 'keep_last')  # slow writers, no loss
    assert qos.depth == QUEUE_DEPTH == 1000


def test_one_best_effort_publisher_makes_the_reader_best_effort():
    reliable, best_effort = ({'reliability': r, 'durability': 'volatile'}
                             for r in ('reliable', 'best_effort'))
    assert adapted_qos([reliable, reliable]) == ReaderQoS('keep_all', 1000, 'reliable',
                                                          'volatile')
    assert adapted_qos([reliable, best_effort]) == ReaderQoS('keep_last', 1000, 'best_effort',
                                                             'volatile')
    assert adapted_qos([]) == ReaderQoS('keep_last', 1000, 'best_effort', 'volatile')


def test_rclpy_offers_read_through_the_bag_form_give_the_rclpy_reader():
    # The node's side: rclpy profiles -> qos_profile_dict -> adapted_qos -> QoSProfile.
    from mcap_recorder_node.node import reader_qos
    from quad_smc_nn.bag.schema import qos_profile_dict
    from rclpy.qos import (DurabilityPolicy as Durability, HistoryPolicy as History,
                           QoSProfile, ReliabilityPolicy as Reliability)
    latched = QoSProfile(depth=1, reliability=Reliability.RELIABLE,
                         durability=Durability.TRANSIENT_LOCAL)
    qos = reader_qos([qos_profile_dict(latched), qos_profile_dict(latched)])
    assert (qos.history, qos.depth, qos.reliability, qos.durability) == (
        History.KEEP_ALL, QUEUE_DEPTH, Reliability.RELIABLE, Durability.TRANSIENT_LOCAL)
    clock = QoSProfile(depth=1, reliability=Reliability.BEST_EFFORT)
    qos = reader_qos([qos_profile_dict(latched), qos_profile_dict(clock)])
    assert (qos.history, qos.depth, qos.reliability, qos.durability) == (
        History.KEEP_LAST, QUEUE_DEPTH, Reliability.BEST_EFFORT, Durability.VOLATILE)


def test_gids_are_taken_once_a_topic_has_several_writers_and_then_for_good():
    def never():
        raise AssertionError('the publisher count is not asked once taking by GID')
    assert by_writer_gid(True, never)
    counts = range(4)
    assert [by_writer_gid(False, lambda n=n: n) for n in counts] == [False, False, True, True]


def test_a_new_writer_is_named_by_its_gid_or_as_the_topics_one_publisher():
    publishers = [('quad_sim_node', b'\x01' * 16), ('trajectory_node', b'\x02' * 16)]
    assert writer_name(b'\x02' * 16, publishers) == 'trajectory_node'
    assert writer_name(b'\x03' * 16, publishers) is None  # gone already
    assert writer_name(None, publishers) is None  # which one: not known
    assert writer_name(None, publishers[:1]) == 'quad_sim_node'
    assert writer_name(None, []) is None


def test_a_write_error_says_when_and_after_what():
    wall = time.mktime((2026, 12, 21, 22, 2, 2, 0, 0, -1))
    error = WriteErrorRule.error('No space left on device (ENOSPC)', wall, 10_572_000_000)
    assert error == ('No space left on device (ENOSPC) at 22:02:02, after the messages of '
                     't = 10.572 s')
    assert WriteErrorRule.error('EIO', wall + 0.5, None) == 'EIO at 22:02:02'
    going = WriteErrorRule('continue')
    assert going.line(error, 18589, True) == (
        'the bag cannot be written any more (No space left on device (ENOSPC) at 22:02:02, '
        'after the messages of t = 10.572 s): it holds 18589 messages and is finalized: every '
        'reader reads it; what comes from now on is counted, not written')
    assert WriteErrorRule('stop').line('EIO', 3, False) == (
        'the bag cannot be written any more (EIO): it holds 3 messages and is not finalized: '
        'readers read it up to its last complete chunk; the recorder stops')


def test_on_write_error_stop_stops_and_skips_the_drain_once_the_bag_is_closed():
    going, stopping = WriteErrorRule('continue'), WriteErrorRule('stop')
    assert not going.stops and stopping.stops
    assert going.drains(False) and going.drains(True)  # it counts what it cannot write
    assert stopping.drains(False) and not stopping.drains(True)


def _drain(counts, cost=0.001, **rule):
    """Run the node's drain loop on a fake clock: each poll costs ``cost`` s; counts cycle."""
    now = 100.0
    drain, polls = Drain(now, **rule), []
    while drain.goes_on(now):
        count = counts[len(polls) % len(counts)]
        now += cost
        polls.append(count)
        now += drain.taken(count)
    return polls, now - 100.0


def test_the_drain_ends_after_three_idle_polls_each_after_a_wait():
    assert (DRAIN_IDLE, DRAIN_IDLE_SPINS, DRAIN_BUDGET) == (0.05, 3, 2.0)  # docs/recording.md
    polls, spent = _drain([0])
    assert polls == [0, 0, 0] and abs(spent - 3 * (0.001 + DRAIN_IDLE)) < 1e-9
    polls, _ = _drain([7, 0, 0, 5, 0, 0, 0, 9])
    assert polls == [7, 0, 0, 5, 0, 0, 0]  # a poll that takes starts the count again
    drain = Drain(0.0)
    assert drain.taken(4) == 0.0 and drain.taken(0) == DRAIN_IDLE  # at once, or after a wait


def test_the_drain_of_a_stream_that_never_ends_stops_at_its_budget():
    polls, spent = _drain([3], cost=0.01)
    assert DRAIN_BUDGET <= spent < DRAIN_BUDGET + 0.01 + 1e-9 and len(polls) == 200
    assert _drain([3], cost=0.01, budget=0.5)[1] < 0.5 + 0.01 + 1e-9


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=1, max_size=30),
       st.floats(0.0001, 0.2), st.floats(0.01, 3.0))
def test_the_drain_stops_at_the_first_idle_run_or_its_budget(counts, cost, budget):
    polls, spent = _drain(counts, cost, budget=budget)
    assert polls  # the first poll always happens (before its deadline)
    assert spent < budget + cost + DRAIN_IDLE + 1e-9  # no poll starts after the deadline
    idle_run = polls[-DRAIN_IDLE_SPINS:] == [0] * DRAIN_IDLE_SPINS
    earlier = [polls[k:k + DRAIN_IDLE_SPINS] for k in range(len(polls) - DRAIN_IDLE_SPINS)]
    assert [0] * DRAIN_IDLE_SPINS not in earlier  # it would have stopped there
    assert idle_run or spent >= budget - 1e-9  # stopped: idle, or out of time


def test_the_bag_record_says_complete_only_without_gaps_and_write_error():
    assert bag_record([], '') == {'complete': 'true', 'gaps': '[]\n', 'write_error': ''}
    assert bag_record([], 'ENOSPC at 22:02:02')['complete'] == 'false'
    gaps = [Gap(topics.ODOM, 1250, 400_000_000, 5_404_000_000, 'not received', False,
                'quad_sim_node')]
    record = bag_record(gaps, '')
    assert record['complete'] == 'false' and record['write_error'] == ''
    assert yaml.safe_load(record['gaps']) == [gaps[0].as_dict()]  # as bag/reader.py reads it
    assert record['gaps'].startswith('- topic: /quad/odom\n  missing: 1250\n  after_s: 0.4\n')


def test_the_last_lines_say_the_counts_and_the_first_gaps():
    assert wrote_line({topics.ODOM: 300, topics.CLOCK: 12}, '/tmp/run/run_0.mcap', True) == (
        'wrote 312 messages to /tmp/run/run_0.mcap (/clock: 12, /quad/odom: 300)')
    assert wrote_line({}, 'b.mcap', False) == ('wrote 0 messages to b.mcap (no topics); the '
                                               'bag is not finalized')
    gaps = [Gap(f'/t{k:02d}', k + 1, k * 10**9, None, 'not written', True) for k in range(25)]
    lines = gap_lines(gaps)
    assert lines[0] == summary_line(gaps) and len(lines) == 1 + 20
    assert lines[1] == '  ' + gaps[0].describe() and lines[-1] == '  ' + gaps[19].describe()
    assert gap_lines(gaps[:2]) == [summary_line(gaps[:2])] + [
        '  ' + g.describe() for g in gaps[:2]]
