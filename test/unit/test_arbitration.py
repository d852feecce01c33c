"""The one-source rule (quad_smc_nn.ros.arbitration.Arbiter), without ROS: publisher GIDs."""

from hypothesis import given, settings, strategies as st
from quad_smc_nn.ros.arbitration import Arbiter, UNKNOWN

CONTROLLER = ('smc_nn_controller_node', bytes([1] * 16))
ROGUE = ('rogue', bytes([2] * 16))
RESTARTED = ('smc_nn_controller_node', bytes([3] * 16))
NAME = 'smc_nn_controller_node'


def _gid(source):
    return source[1]


def test_one_writer_is_followed_throughout():
    arbiter = Arbiter('/quad/rotor_command')
    arbiter.update_graph([CONTROLLER])
    assert all(arbiter.accept(_gid(CONTROLLER), now=0.004 * k) for k in range(100))
    assert arbiter.summary() == 'none refused' and not arbiter.new_reports
    assert arbiter.handovers == 0


def test_an_intruder_is_refused_counted_and_reported_once():
    arbiter = Arbiter('/quad/rotor_command')
    arbiter.update_graph([CONTROLLER, ROGUE])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)  # the first heard from
    for k in range(500):
        assert not arbiter.accept(_gid(ROGUE), now=0.004 * k)
        assert arbiter.accept(_gid(CONTROLLER), now=0.004 * k)
    assert arbiter.refused == {_gid(ROGUE): 500} and arbiter.refused_total == 500
    assert arbiter.due_reports(now=2.0) == [_gid(ROGUE)]
    assert arbiter.due_reports(now=2.1) == []  # once
    assert arbiter.followed_name() == f'smc_nn_controller_node (GID {"01" * 16})'
    assert arbiter.summary() == f'refused 500 from rogue (GID {"02" * 16})'
    assert arbiter.diagnostics() == {'command_source': arbiter.followed_name(),
                                     'commands_refused': '500',
                                     'refused_sources': arbiter.summary()}


def test_the_named_source_wins_even_when_another_speaks_first():
    arbiter = Arbiter('/quad/rotor_command', preferred=NAME)
    arbiter.update_graph([ROGUE, CONTROLLER])
    assert not arbiter.accept(_gid(ROGUE), now=0.0)
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)
    assert not arbiter.accept(_gid(ROGUE), now=0.1) and arbiter.accept(_gid(CONTROLLER), now=0.1)


def test_without_a_name_a_restarted_controller_is_followed_and_the_intruder_stays_refused():
    arbiter = Arbiter('/quad/rotor_command')
    arbiter.update_graph([CONTROLLER, ROGUE])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0) and not arbiter.accept(_gid(ROGUE), now=0.0)
    arbiter.update_graph([ROGUE])  # the controller left the graph
    assert not arbiter.accept(_gid(ROGUE), now=0.1)  # the intruder does not take over
    assert not arbiter.accept(_gid(ROGUE), now=5.0)  # however long it insists
    arbiter.update_graph([ROGUE, RESTARTED])
    assert arbiter.accept(_gid(RESTARTED), now=5.1)
    assert not arbiter.accept(_gid(ROGUE), now=5.2) and arbiter.accept(_gid(RESTARTED), now=5.2)
    assert arbiter.followed_name().startswith('smc_nn_controller_node (GID 0303')
    assert arbiter.handovers == 1


def test_a_killed_controller_still_in_the_graph_is_replaced_after_its_silence():
    """A kill -9 leaves the old writer in the graph until its lease ends: silence decides."""
    for preferred in ('', NAME):
        arbiter = Arbiter('/quad/rotor_command', preferred=preferred, handover=0.5)
        arbiter.update_graph([CONTROLLER, RESTARTED])
        assert arbiter.accept(_gid(CONTROLLER), now=0.0)
        assert arbiter.accept(_gid(RESTARTED), now=0.6), preferred  # silent for 0.6 s
        assert not arbiter.accept(_gid(CONTROLLER), now=0.61)  # the old one, back: refused
        assert arbiter.accept(_gid(RESTARTED), now=0.62)
        assert arbiter.handovers == 1


def test_a_source_refused_before_the_handover_takes_over_only_by_its_configured_name():
    for preferred, follows in (('', False), (NAME, True)):
        arbiter = Arbiter('/quad/rotor_command', preferred=preferred, handover=0.5)
        arbiter.update_graph([CONTROLLER, RESTARTED])
        assert arbiter.accept(_gid(CONTROLLER), now=0.0)
        assert not arbiter.accept(_gid(RESTARTED), now=0.4)  # the old one spoke 0.4 s ago
        assert arbiter.accept(_gid(RESTARTED), now=0.6) == follows, preferred


def test_a_silent_source_that_comes_back_alone_is_followed_again():
    arbiter = Arbiter('/quad/rotor_command', handover=0.5)
    arbiter.update_graph([CONTROLLER, ROGUE])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)
    assert not arbiter.accept(_gid(ROGUE), now=0.1)
    assert not arbiter.accept(_gid(ROGUE), now=3.0)  # the controller froze: still refused
    assert arbiter.accept(_gid(CONTROLLER), now=3.1)  # thawed
    assert arbiter.handovers == 0


def test_with_a_name_an_intruder_never_takes_over_even_when_the_controller_is_gone():
    arbiter = Arbiter('/quad/rotor_command', preferred=NAME)
    arbiter.update_graph([CONTROLLER, ROGUE])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)
    arbiter.update_graph([ROGUE])
    assert not any(arbiter.accept(_gid(ROGUE), now=t) for t in (0.1, 1.0, 10.0))
    arbiter.update_graph([ROGUE, RESTARTED])
    assert arbiter.accept(_gid(RESTARTED), now=11.0) and not arbiter.accept(_gid(ROGUE), now=11.0)


def test_an_unnamed_publisher_is_held_back_until_the_graph_names_it():
    arbiter = Arbiter('/quad/rotor_command', preferred=NAME, naming_time=1.0)
    arbiter.update_graph([(UNKNOWN, _gid(CONTROLLER))])
    assert not arbiter.knows(_gid(CONTROLLER))
    assert not arbiter.accept(_gid(CONTROLLER), now=0.0)  # not judged yet
    assert arbiter.unnamed == 1 and arbiter.refused_total == 0 and not arbiter.new_reports
    arbiter.update_graph([CONTROLLER])
    assert arbiter.accept(_gid(CONTROLLER), now=0.2)
    assert arbiter.summary() == 'none refused'


def test_a_publisher_that_stays_unnamed_is_refused_and_reported_after_the_naming_time():
    arbiter = Arbiter('/quad/rotor_command', preferred=NAME, naming_time=1.0)
    arbiter.update_graph([CONTROLLER, (UNKNOWN, _gid(ROGUE))])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)
    assert not arbiter.accept(_gid(ROGUE), now=0.0) and arbiter.refused_total == 0
    assert not arbiter.accept(_gid(ROGUE), now=1.5) and arbiter.refused_total == 1
    assert arbiter.due_reports(now=1.5) == [_gid(ROGUE)]
    assert 'an unnamed publisher' in arbiter.summary()


def test_a_refused_source_is_reported_with_its_name_once_the_graph_gives_it():
    arbiter = Arbiter('/quad/rotor_command', naming_time=1.0)
    arbiter.update_graph([CONTROLLER, (UNKNOWN, _gid(ROGUE))])
    assert arbiter.accept(_gid(CONTROLLER), now=0.0)
    assert not arbiter.accept(_gid(ROGUE), now=0.1)  # no name needed to refuse without one
    assert arbiter.due_reports(now=0.2) == []  # ... but the report waits for the name
    arbiter.update_graph([CONTROLLER, ROGUE])
    assert arbiter.due_reports(now=0.3) == [_gid(ROGUE)]
    assert arbiter.describe(_gid(ROGUE)).startswith('rogue (GID 0202')


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([CONTROLLER, ROGUE]),
                          st.floats(0.0, 0.4)), min_size=1, max_size=60),
       st.sampled_from(['', NAME]))
def test_a_controller_heard_first_and_never_silent_is_never_replaced(events, preferred):
    """Whatever a rogue sends and when: the controller keeps the vehicle, rogues are counted."""
    arbiter = Arbiter('/quad/rotor_command', preferred=preferred, handover=0.5)
    arbiter.update_graph([CONTROLLER, ROGUE])
    now, rogue = 0.0, 0
    assert arbiter.accept(_gid(CONTROLLER), now=now)
    for source, gap in events:
        now += gap
        if source is ROGUE:
            rogue += 1
            assert not arbiter.accept(_gid(ROGUE), now=now)
        else:
            assert arbiter.accept(_gid(CONTROLLER), now=now)
        arbiter.accept(_gid(CONTROLLER), now=now)  # the controller speaks every 0.4 s at most
    assert arbiter.refused_total == rogue and arbiter.handovers == 0
