"""The controller node's rules without ROS (quad_smc_nn/protocols/control.py)."""

from hypothesis import given, strategies as st
from quad_smc_nn.protocols.control import (
    ANSWER, FUTURE, OLD, ReferenceBook, REPEAT, STALE, StallClock, StateAdmission, StateWatch)

# Binary fractions, so that the boundaries are exact: a period of 1/4 s, a timeout of 1/2 s.
PERIOD, TIMEOUT = 0.25, 0.5


def test_a_state_is_answered_again_only_if_it_is_the_one_answered():
    rule = StateAdmission(PERIOD)
    assert rule.arrived(0) is None  # nothing answered yet: not a repeat of sample 0
    assert rule.judge(0, 0.0, 0.0, TIMEOUT) == ANSWER
    rule.answered(0)
    assert rule.arrived(0) == REPEAT
    assert rule.judge(5, 1.25, 1.25, TIMEOUT) == ANSWER
    rule.answered(5)
    assert [rule.arrived(i) for i in (4, 5, 6)] == [OLD, REPEAT, None]
    assert (rule.counts['repeated_states'], rule.counts['old_states'],
            rule.counts['commands']) == (2, 1, 2)


def test_the_age_of_a_state_decides_at_the_exact_bounds():
    # Stale beyond the timeout; ahead of /clock beyond the timeout plus two periods.
    for age, verdict in ((TIMEOUT, ANSWER), (TIMEOUT + 2 ** -20, STALE),
                         (-(TIMEOUT + 2 * PERIOD), ANSWER),
                         (-(TIMEOUT + 2 * PERIOD) - 2 ** -20, FUTURE),
                         (-(TIMEOUT + PERIOD) - 2 ** -20, ANSWER), (0.0, ANSWER)):
        rule = StateAdmission(PERIOD)
        assert rule.judge(8, 2.0, 2.0 + age, TIMEOUT) == verdict, age


def test_a_state_from_the_future_is_not_taken_for_the_newest():
    rule = StateAdmission(PERIOD)
    assert rule.judge(2, 0.5, 0.5, TIMEOUT) == ANSWER
    assert rule.judge(40, 10.0, 0.5, TIMEOUT) == FUTURE
    assert (rule.newest, rule.last_state_time, rule.counts['states']) == (2, 0.5, 1)
    assert rule.judge(3, 0.75, 0.75, TIMEOUT) == ANSWER
    assert rule.counts['superseded_states'] == 0  # 3 follows 2: the future 40 skipped nothing


def test_a_stale_state_still_counts_as_the_newest_seen():
    rule = StateAdmission(PERIOD)
    assert rule.judge(4, 1.0, 3.0, TIMEOUT) == STALE
    assert (rule.newest, rule.last_state_time, rule.counts['stale_states']) == (4, 1.0, 1)


@given(st.sets(st.integers(0, 10_000), min_size=1, max_size=60))
def test_the_states_skipped_between_those_judged_are_counted_superseded(indices):
    rule = StateAdmission(PERIOD)
    ordered = sorted(indices)
    for i in ordered:
        rule.judge(i, i * PERIOD, i * PERIOD, TIMEOUT)
    assert rule.counts['states'] == len(ordered)
    assert rule.counts['superseded_states'] == ordered[-1] - ordered[0] + 1 - len(ordered)
    rule.judge(ordered[0], ordered[0] * PERIOD, ordered[0] * PERIOD, TIMEOUT)  # a late one
    assert rule.counts['superseded_states'] == ordered[-1] - ordered[0] + 1 - len(ordered)
    assert rule.newest == ordered[-1]


def test_the_clock_is_read_again_only_after_a_stall():
    reads = []

    def fresh(ns):
        reads.append(ns)
        return ns + 10 ** 9  # a newer tick than the one in hand

    clock = StallClock(stall=0.25, recovery=0.5)
    assert clock.now(1_000, 10.0, fresh) == 1_000  # the first state: no stall to speak of
    assert clock.now(2_000, 10.25, fresh) == 2_000  # exactly the stall: not one
    assert reads == []
    assert clock.now(3_000, 10.75, fresh) == 10 ** 9 + 3_000  # 0.5 s without one: read again
    assert reads == [3_000]


def test_after_a_stall_states_are_judged_by_the_time_the_wall_allows_for_a_moment():
    clock = StallClock(stall=0.25, recovery=0.5)
    clock.now(1_000_000_000, 10.0, lambda ns: ns)  # the last state before the stall: t = 1 s
    # 2 s of wall later the middleware hands on an old tick (t = 1.001 s): the realtime
    # sim's time can have gone on 2 s meanwhile.
    assert clock.now(1_001_000_000, 12.0, lambda ns: ns) == 3_000_000_000
    assert clock.now(1_002_000_000, 12.25, lambda ns: ns) == 3_250_000_000  # still recovering
    assert clock.now(3_400_000_000, 12.375, lambda ns: ns) == 3_400_000_000  # a newer tick wins
    assert clock.now(1_003_000_000, 12.5, lambda ns: ns) == 1_003_000_000  # recovery over


def test_the_stall_and_recovery_times_are_the_documented_ones():
    # Against a threshold ten times off either way; states every 20 ms after the stall.
    clock = StallClock()
    clock.now(0, 0.0, lambda ns: ns)
    stalled = []
    clock.now(0, 0.06, lambda ns: stalled.append(ns) or ns)  # 60 ms without a state
    assert stalled == [0]
    judged = [clock.now(0, 0.06 + k * 0.02, lambda ns: stalled.append(ns) or ns)
              for k in range(1, 7)]
    assert stalled == [0]  # 20 ms apart: no stall
    assert all(t > 0 for t in judged[:4]) and judged[5] == 0  # recovering 0.08 s, not 0.12 s


def test_the_references_kept_are_the_newest():
    book = ReferenceBook(PERIOD, kept=3)
    for i in range(5):
        book.add(i, f'ref{i}')
    assert [book.exact(i) for i in range(5)] == [None, None, 'ref2', 'ref3', 'ref4']


def test_a_recent_reference_is_the_newest_up_to_the_sample_within_the_timeout():
    book = ReferenceBook(PERIOD)
    assert book.recent(10, TIMEOUT) is None  # none yet
    book.add(4, 'ref4')
    book.add(8, 'ref8')
    book.add(12, 'ref12')  # newer than the sample: never used for it
    assert book.recent(10, TIMEOUT) == ('ref8', 2 * PERIOD)  # exactly the timeout: used
    assert book.recent(11, TIMEOUT) is None  # 3 periods: too old
    assert book.recent(8, TIMEOUT) == ('ref8', 0.0)
    assert book.recent(3, TIMEOUT) is None


@given(st.dictionaries(st.integers(0, 2_000), st.integers(), max_size=40),
       st.integers(0, 2_100), st.integers(0, 20))
def test_a_recent_reference_matches_its_definition(refs, index, periods):
    book = ReferenceBook(PERIOD, kept=10_000)
    for k in sorted(refs):
        book.add(k, refs[k])
    older = [k for k in refs if k <= index]
    expected = None
    if older and index - max(older) <= periods:
        expected = (refs[max(older)], (index - max(older)) * PERIOD)
    assert book.recent(index, periods * PERIOD) == expected


def test_missing_states_are_said_once_and_their_return_once():
    watch = StateWatch()
    assert watch.look(None, 100.0, TIMEOUT) is None  # no state yet: nothing to miss
    assert watch.look(1.0, 1.0 + TIMEOUT, TIMEOUT) is None  # exactly the timeout: not missing
    assert watch.look(1.0, 1.75, TIMEOUT) == 'missing'
    assert watch.look(1.0, 2.0, TIMEOUT) is None and watch.missing
    assert watch.look(1.5, 2.0, TIMEOUT) == 'back'  # exactly the timeout behind: back
    assert watch.look(1.75, 2.0, TIMEOUT) is None and not watch.missing
    assert watch.counts['state_timeouts'] == 1
