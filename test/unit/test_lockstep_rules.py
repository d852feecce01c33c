"""The sim node's rules without ROS (quad_smc_nn/protocols/lockstep.py)."""

from hypothesis import given, strategies as st
from quad_smc_nn.protocols.lockstep import (
    ANSWERED, BACK, CommandWatch, Handshake, IGNORED, Pacer)

# Binary fractions, so that the bounds are exact.
RESEND, GRACE, TIMEOUT = 0.125, 0.015625, 0.5


def test_only_the_command_of_the_state_sent_answers_it_and_only_once():
    shake = Handshake()
    assert shake.command(7) == IGNORED  # nothing sent yet
    shake.sent(1_000, 0.0)
    assert shake.command(999) == IGNORED  # an answer to an earlier state
    assert shake.command(1_000, running=False) == IGNORED  # finished, or not started
    assert shake.command(1_000) == ANSWERED
    assert shake.command(1_000) == IGNORED  # the answer to its resend: not a second step
    assert (shake.counts['received'], shake.counts['ignored']) == (1, 4)


def test_the_awaited_state_is_sent_again_every_resend_period():
    shake = Handshake(resend_period=RESEND)
    shake.sent(1, 10.0)
    resends = [t for t in (10.0625, 10.125, 10.1875, 10.25, 10.3125, 10.375)
               if shake.look(t, TIMEOUT).resend]
    assert resends == [10.1875, 10.375]  # strictly more than a period after the last send
    assert shake.counts['lockstep_resends'] == 2


def test_a_command_without_its_doorbell_is_looked_for_after_half_a_period():
    shake = Handshake(resend_period=RESEND)
    shake.sent(1, 10.0)
    assert not shake.should_take(10.0625)  # exactly half: not yet
    assert shake.should_take(10.0625 + 2 ** -20)


def test_a_wait_times_out_once_and_the_next_samples_of_the_stall_get_the_grace():
    shake = Handshake(resend_period=RESEND, hold_grace=GRACE)
    shake.sent(1, 0.0)
    assert not shake.look(TIMEOUT, TIMEOUT).timed_out  # exactly the timeout: not yet
    look = shake.look(TIMEOUT + 2 ** -10, TIMEOUT)
    assert look.timed_out and look.stall_began and look.waited == TIMEOUT + 2 ** -10
    assert not shake.look(TIMEOUT + 1.0, TIMEOUT).timed_out  # once per sample
    shake.sent(2, 1.0)  # hold: the next sample went out, no command still
    assert not shake.look(1.0 + GRACE, TIMEOUT).timed_out
    look = shake.look(1.0 + GRACE + 2 ** -10, TIMEOUT)  # the grace, not the timeout
    assert look.timed_out and not look.stall_began
    assert shake.counts['lockstep_waits'] == 1  # one stall
    assert shake.command(2) == BACK  # the stall ends with a command
    shake.sent(3, 2.0)
    assert not shake.look(2.0 + GRACE + 2 ** -10, TIMEOUT).timed_out  # the timeout again


def test_the_resend_and_grace_times_are_sized_as_documented():
    # Against a constant ten times off either way: resends after 0.1 s, a grace of 0.01 s.
    shake = Handshake()
    shake.sent(1, 0.0)
    assert not shake.look(0.09, 60.0).resend and shake.look(0.11, 60.0).resend
    shake = Handshake()
    shake.sent(1, 0.0)
    assert shake.look(0.6, 0.5).stall_began
    shake.sent(2, 1.0)
    assert not shake.look(1.005, 0.5).timed_out and shake.look(1.02, 0.5).timed_out


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=50))
def test_the_resends_are_never_closer_than_the_period(gaps):
    shake = Handshake(resend_period=RESEND)
    shake.sent(1, 0.0)
    now, sends = 0.0, [0.0]
    for gap in gaps:
        now += gap
        if shake.look(now, 1e9).resend:
            sends.append(now)
    assert all(b - a > RESEND for a, b in zip(sends, sends[1:]))


def test_the_motors_idle_once_after_the_command_timeout_and_resume_with_a_command():
    watch = CommandWatch()
    assert not watch.look(0.5, 0.5)  # exactly the timeout: not yet
    assert watch.look(0.5 + 2 ** -20, 0.5) and watch.idle
    assert not watch.look(9.0, 0.5)  # once
    assert watch.counts['command_timeouts'] == 1
    assert watch.applied(9.0) and not watch.idle  # resumed: said
    assert not watch.applied(9.25)  # a command while running: nothing to say
    assert not watch.look(9.75, 0.5) and watch.look(9.875, 0.5)  # from the last command


def test_the_pacer_keeps_absolute_deadlines_and_re_anchors_when_far_behind():
    pacer = Pacer(dt=0.25, anchor=100.0, max_lag=0.5)
    assert pacer.delay(100.0) == 0.25  # step 1 is due at 100.25
    assert pacer.delay(100.375) == 0.125  # step 2 at 100.5: a late wake-up is not carried
    assert pacer.delay(101.25) == 0.0  # step 3 at 100.75: 0.5 s behind, exactly the lag
    assert pacer.counts['overruns'] == 0
    assert pacer.delay(102.0) == 0.0  # step 4 at 101.0: 1 s behind
    assert pacer.counts['overruns'] == 1
    assert pacer.delay(102.0) == 0.25  # re-anchored: step 5 a period after step 4's now


def test_a_stall_says_once_what_follows_and_hold_steps_on_at_each_timeout():
    shake = Handshake(resend_period=RESEND, hold_grace=GRACE)
    shake.sent(1_250_000_000, 0.0)  # the state of t = 1.25 s
    assert shake.look(TIMEOUT, TIMEOUT, 'hold')[1:] == (False, False, TIMEOUT, False, None)
    look = shake.look(0.75, TIMEOUT, 'hold')
    assert look.advance and look.say == (
        'warning', 'lockstep: no command for t = 1.250 s after 0.75 s wall (holding the last '
        'command and stepping on)')
    shake.sent(1_260_000_000, 1.0)
    look = shake.look(1.0 + 2 * GRACE, TIMEOUT, 'hold')
    assert look.advance and look.say is None  # the stall goes on: stepped on, not said again
    waiting = Handshake(resend_period=RESEND)
    waiting.sent(2_000_000_000, 0.0)
    look = waiting.look(0.75, TIMEOUT, 'wait')
    assert not look.advance and look.say.line.endswith('t = 2.000 s after 0.75 s wall '
                                                       '(still waiting)')
    assert waiting.look(5.0, TIMEOUT, 'wait').say is None  # said once


def test_the_command_watch_says_when_the_motors_idle_and_when_they_resume():
    watch = CommandWatch()
    assert watch.look(0.75, 0.5) == ('warning', 'no valid command for 0.5 s (sim) at '
                                     't = 0.750 s: motors idle (0 rad/s)')
    assert watch.applied(1.5) == ('info', 'commands resumed at t = 1.500 s')
    assert watch.applied(1.75) is None and watch.look(2.0, 0.5) is None
