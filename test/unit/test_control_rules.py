"""The controller node's rules without ROS (quad_smc_nn/protocols/control.py)."""

import collections

from hypothesis import given, strategies as st
from quad_smc_nn.core.state import PSI, STATE_SIZE, X, Y, Z
from quad_smc_nn.protocols import Say
from quad_smc_nn.protocols.control import (
    ANSWER, diagnostics, FUTURE, OLD, PositionHold, REFERENCE_POLL, ReferenceBook,
    ReferenceWait, REPEAT, STALE, StallClock, StateAdmission, StateWatch, summary)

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


class FakeWall:
    """A wall clock that moves only when the rule sleeps."""

    def __init__(self, start=100.0):
        self.now, self.slept = start, []

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.slept.append(seconds)
        self.now += seconds


def test_the_reference_is_looked_for_until_it_comes():
    book, wall, takes = ReferenceBook(PERIOD), FakeWall(), []

    def take():  # the reference of sample 7 comes with the third take
        takes.append(wall())
        if len(takes) == 3:
            book.add(7, 'ref7')

    assert ReferenceWait().poll(7, book, take, wall, wall.sleep) == 'ref7'
    assert len(takes) == 3 and len(wall.slept) == 3  # a sleep before each take


def test_a_reference_that_does_not_come_is_looked_for_the_poll_time_every_fiftieth():
    book, wall, takes = ReferenceBook(PERIOD), FakeWall(), []
    book.add(6, 'ref6')  # another sample's: not the one looked for
    assert ReferenceWait().poll(7, book, lambda: takes.append(1), wall, wall.sleep) is None
    assert REFERENCE_POLL == 0.005
    assert all(abs(d - REFERENCE_POLL / 50) < 1e-15 for d in wall.slept)
    assert len(takes) in (50, 51)  # 50 sleeps of poll / 50 (one more if rounding falls short)
    assert REFERENCE_POLL <= sum(wall.slept) < REFERENCE_POLL * 1.03


def test_a_pending_state_is_answered_by_its_own_reference_only():
    counts = collections.Counter()
    wait = ReferenceWait(counts)
    assert wait.came(3) is None  # nothing pending
    wait.wait(3, 'odom3', 10.0)
    assert wait.came(2) is None and wait.came(4) is None and wait.pending is not None
    assert wait.came(3) == 'odom3' and wait.pending is None
    assert wait.came(3) is None and wait.timed_out(1e9, TIMEOUT) is None  # answered: gone
    assert counts['reference_waits'] == 1 and counts['reference_timeouts'] == 0


def test_a_pending_state_times_out_once_beyond_the_reference_wait():
    counts = collections.Counter()
    wait = ReferenceWait(counts)
    wait.wait(3, 'odom3', 10.0)
    assert wait.timed_out(10.0 + TIMEOUT, TIMEOUT) is None  # exactly the wait: not yet
    assert wait.timed_out(10.0 + TIMEOUT + 2 ** -20, TIMEOUT) == (3, 'odom3')
    assert wait.pending is None and wait.timed_out(100.0, TIMEOUT) is None
    assert wait.came(3) is None and counts['reference_timeouts'] == 1


@given(st.floats(0.0, 1e4), st.floats(0.01, 3600.0), st.floats(0.0, 1e4))
def test_a_pending_state_times_out_exactly_when_it_waited_longer(start, limit, waited):
    wait = ReferenceWait()
    wait.wait(9, 'odom9', start)
    expected = (9, 'odom9') if (start + waited) - start > limit else None
    assert wait.timed_out(start + waited, limit) == expected
    assert (wait.pending is None) == (expected is not None)


def _state(x, y, z, psi):
    state = [0.0] * STATE_SIZE
    state[X], state[Y], state[Z], state[PSI] = x, y, z, psi
    return state


def test_the_position_held_is_the_one_of_the_state_the_reference_went_missing_at():
    counts = collections.Counter()
    hold = PositionHold(counts)
    assert hold.reference(0.5, _state(9.0, 9.0, 9.0, 9.0), 'ref') == ('ref', None)
    held, say = hold.reference(1.25, _state(1.0, -2.0, 3.0, 0.5), None)
    assert held.position == (1.0, -2.0, 3.0) and held.yaw == 0.5
    assert held.velocity == held.acceleration == (0.0,) * 3
    assert held.yaw_rate == held.yaw_acceleration == 0.0
    assert say == Say('warning', 'no usable reference for t = 1.250 s: holding position '
                      '(1.00, -2.00, 3.00) m')
    assert hold.holding and counts['holds'] == 1
    assert hold.reference(1.5, _state(4.0, 4.0, 4.0, 4.0), None) == (held, None)  # the same
    assert hold.reference(1.75, _state(4.0, 4.0, 4.0, 4.0), 'ref') == (
        'ref', Say('info', 'reference back at t = 1.750 s: tracking again'))
    assert not hold.holding and hold.reference(2.0, _state(0, 0, 0, 0), 'ref') == ('ref', None)
    assert hold.reference(2.25, _state(5.0, 6.0, 7.0, 0.0), None)[0].position == (5.0, 6.0, 7.0)
    assert counts['holds'] == 2


@given(st.lists(st.booleans(), max_size=40))
def test_each_hold_begins_and_ends_with_one_line(usable):
    hold = PositionHold()
    said, before = [], True
    for k, ok in enumerate(usable):
        flown, say = hold.reference(k * PERIOD, _state(k, k, k, 0.0), 'ref' if ok else None)
        assert (flown == 'ref') == ok and hold.holding == (not ok)
        said.append(say.level if say else None)
        expected = None if ok == before else 'info' if ok else 'warning'
        assert said[-1] == expected
        before = ok
    assert hold.counts['holds'] == said.count('warning')


DIAGNOSED_KEYS = [
    'time_mode', 'holding_position', 'state_missing', 'states', 'commands',
    'superseded_states', 'repeated_states', 'old_states', 'stale_states', 'future_states',
    'references_rejected', 'reference_waits', 'reference_timeouts', 'extrapolated_references',
    'holds', 'state_timeouts', 'reference_source', 'references_refused']


def test_the_diagnostics_say_every_counter_and_gain_under_its_name():
    counts = collections.Counter({k: 10 + n for n, k in enumerate(DIAGNOSED_KEYS)})
    message, warn, values = diagnostics('lockstep', False, False, counts, 'gid', 4,
                                        zip(('eps_z', 'w_z'), (0.1234567, 2.0)))
    assert (message, warn) == ('tracking', False)
    assert list(values) == DIAGNOSED_KEYS + ['eps_z', 'w_z']
    assert values['time_mode'] == 'lockstep' and values['reference_source'] == 'gid'
    assert (values['holding_position'], values['state_missing']) == ('False', 'False')
    assert all(values[k] == str(counts[k]) for k in DIAGNOSED_KEYS[3:-2])
    assert (values['references_refused'], values['eps_z'], values['w_z']) == (
        '4', '0.123457', '2')
    assert list(diagnostics('realtime', False, False, counts, None, 0, ())[2]) == DIAGNOSED_KEYS


def test_the_diagnostics_warn_when_holding_or_without_states():
    for holding, missing, expected in ((False, False, ('tracking', False)),
                                       (True, False, ('holding position', True)),
                                       (False, True, ('no state', True)),
                                       (True, True, ('holding position', True))):
        message, warn, values = diagnostics('realtime', holding, missing,
                                            collections.Counter(), None, 0, ())
        assert (message, warn) == expected
        assert (values['holding_position'], values['state_missing']) == (
            str(holding), str(missing))


def test_the_summary_names_each_counter():
    counts = collections.Counter(commands=1, superseded_states=2, stale_states=3,
                                 future_states=4, repeated_states=5, extrapolated_references=6,
                                 holds=7, references_rejected=8)
    assert summary(counts, 'gid', '0 refused') == (
        'states answered 1, skipped 2 (superseded by a newer one), stale 3, future 4, '
        'repeated 5; references extrapolated 6, position holds 7, references rejected 8; '
        'reference source gid, 0 refused')
    assert 'reference source none, ' in summary(collections.Counter(), None, '')
