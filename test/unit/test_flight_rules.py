"""
The sim node's own rules (quad_smc_nn/protocols/flight.py): start, course, exit, viewers.

Pure: fed counts and times, no ROS. The graph tests fly the same rules through the node
(test_graph_flights.py, test_nodes_by_hand.py, test_bringup.py).
"""

import collections
import math

from hypothesis import given, strategies as st
import pytest
from quad_smc_nn.core.node_params import SimNodeParams
from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.protocols.flight import (FINISHED, Flight, ready_to_start, RUNNING, Stepper,
                                          ViewerPacer, WAITING)

COUNTS = st.integers(0, 4)


@given(st.integers(1, 3), st.booleans(), st.booleans(), COUNTS, COUNTS, COUNTS, COUNTS, COUNTS,
       st.booleans())
def test_the_flight_starts_once_its_readers_and_writers_are_there(
        subscribers, recorder, reference, odom, inputs, disturbance, commands, references,
        recorder_reads):
    options = SimNodeParams(wait_for_subscribers=subscribers, wait_for_recorder=recorder,
                            wait_for_reference=reference)
    asked = []

    def reads():
        asked.append(True)
        return recorder_reads

    ready = ready_to_start(options, odom, inputs, disturbance, commands, references, reads)
    expected = (odom >= subscribers and commands >= 1 and (not reference or references >= 1)
                and (not recorder or (inputs >= 1 and disturbance >= 1 and recorder_reads)))
    assert ready == expected
    # The recorder is looked up by name only when it is waited for, and asked last.
    counts_ready = (odom >= subscribers and commands >= 1 and (not reference or references >= 1)
                    and (not recorder or (inputs >= 1 and disturbance >= 1)))
    assert bool(asked) == (recorder and counts_ready)


def test_the_defaults_wait_for_a_controller_and_a_reference_only():
    options = SimNodeParams()
    never = lambda: pytest.fail('the recorder was looked up')  # noqa: E731
    assert ready_to_start(options, 1, 0, 0, 1, 1, never)
    assert not ready_to_start(options, 1, 0, 0, 1, 0, never)
    assert not ready_to_start(options, 0, 0, 0, 1, 1, never)
    assert not ready_to_start(options, 1, 0, 0, 0, 1, never)


@given(st.integers(0, 50), st.integers(0, 60))
def test_a_flight_is_over_after_its_samples_and_never_when_unbounded(samples, steps):
    flight = Flight(samples)
    lasts = [flight.stepped() for _ in range(steps)]
    if samples:
        assert lasts == [k + 1 >= samples for k in range(steps)]
        assert flight.over == (steps >= samples)
    else:
        assert not any(lasts) and not flight.over
    assert flight.sample == steps


def test_the_course_waiting_running_finished_and_the_wall_time():
    flight = Flight(3, collections.Counter(received=7, overruns=2))
    assert flight.state == WAITING and flight.wall(5.0) == 0.0
    flight.start(10.0)
    assert flight.state == RUNNING and flight.running and flight.wall(12.5) == 2.5
    line = flight.finish(8.0, 14.0, 'latency p50 1 ms', '', 'no source refused')
    assert flight.state == FINISHED and flight.exit_code == 0
    assert 'at t = 8.000 s after 4.00 s wall (real-time factor 2.00)' in line
    assert 'commands 7,' in line and 'overruns 2;' in line and 'command source none' in line
    assert line.endswith('latency p50 1 ms; command source none, no source refused')


@pytest.mark.parametrize('on_finish, lockstep, code, caught_up, exits', [
    ('exit', False, 0, False, True), ('exit', True, 0, True, True),
    ('exit', True, 0, False, False), ('exit', True, 1, False, True),
    ('stay', False, 0, True, False), ('stay', True, 1, True, False)])
def test_a_finished_node_exits_when_asked_and_lockstep_once_its_readers_have_all(
        on_finish, lockstep, code, caught_up, exits):
    flight = Flight(1)
    assert not flight.may_exit(on_finish, lockstep, lambda: caught_up)  # not finished yet
    if code:
        flight.end(code)
    else:
        flight.finish(1.0, 1.0, '', '', '')
    asked = []
    assert flight.may_exit(on_finish, lockstep, lambda: asked.append(1) or caught_up) == exits
    assert not asked or (on_finish == 'exit' and lockstep and not code)  # asked only then


def test_a_rejected_command_is_counted_and_said_with_its_cause():
    flight = Flight(0)
    assert flight.rejected('NaN speed') == ('rotor command rejected (1 so far): NaN speed; '
                                            'holding the last valid one')
    assert flight.rejected('4 speeds').startswith('rotor command rejected (2 so far): 4 speeds')
    assert flight.counters['rejected'] == 2 and flight.last_rejection == '4 speeds'


@given(st.booleans(), st.booleans(), st.integers(0, 2), st.integers(0, 2))
def test_the_status_warns_exactly_while_something_is_wrong(idle, stalled, refused, rejected):
    flight = Flight(0, collections.Counter(rejected=rejected))
    line, warn, values = flight.status('lockstep', 0.0, 0.0, idle, stalled, refused, {'x': '1'})
    assert warn == (idle or stalled or refused > 0 or rejected > 0)
    assert line == WAITING + (', motors idle' if idle else '')
    assert values['motors_idle'] == str(idle) and values['x'] == '1'


def _stepper(samples=3, rates=(1000.0, 250.0)):
    sim = SimParams(physics_rate=rates[0], control_rate=rates[1])
    plant = Quadrotor(VehicleParams(), sim, DisturbanceParams())
    return Stepper(plant, Flight(samples), sim.steps_per_control), plant


def test_lockstep_steps_a_control_period_and_returns_the_inputs_flown_in_it():
    stepper, plant = _stepper()
    stepper.apply((400.0,) * 4)
    before = plant.inputs
    inputs, t = stepper.control_period()
    assert (inputs, t) == (before, 0.0) and plant.steps == 4 and stepper.flight.sample == 1
    assert stepper.control_period()[1] == plant.dt * 4


def test_realtime_steps_once_and_says_the_control_instants_and_the_last_sample():
    stepper, plant = _stepper(samples=3, rates=(1000.0, 250.0))
    marks = [stepper.physics_step() for _ in range(12)]
    assert [k + 1 for k, (control, _) in enumerate(marks) if control] == [4, 8, 12]
    assert [k + 1 for k, (_, last) in enumerate(marks) if last] == [12]


def test_the_motors_idle_after_the_command_timeout_and_resume_with_the_next_command():
    stepper, plant = _stepper(samples=0)
    stepper.apply((400.0,) * 4)
    said = []
    for _ in range(150):
        line = stepper.idle_check(0.1)
        if line is not None:
            said.append(plant.time)
        stepper.physics_step()
    assert len(said) == 1 and 0.1 < said[0] <= 0.1 + plant.dt * 1.0001  # once, on time
    assert stepper.watch.idle and plant.rotor_command == (0.0,) * 4
    assert stepper.apply((300.0,) * 4).line == 'commands resumed at t = 0.150 s'
    assert plant.rotor_command == (300.0,) * 4 and not stepper.watch.idle


def test_the_diagnostics_say_the_course_and_the_counters():
    flight = Flight(0, collections.Counter(received=3, rejected=1, lockstep_resends=4))
    flight.last_rejection = 'NaN speed'
    before = flight.diagnostics('lockstep', 0.0, 1.0, {'motors_idle': 'False'})
    assert before['state'] == WAITING and before['real_time_factor'] == '0'
    flight.start(1.0)
    flight.stepped()
    values = flight.diagnostics('lockstep', 0.5, 3.0, {'motors_idle': 'True'})
    assert values['real_time_factor'] == '0.250' and values['wall_time'] == '2.000'
    assert (values['commands_received'], values['commands_rejected']) == ('3', '1')
    assert values['lockstep_resends'] == '4' and values['samples'] == '1'
    assert values['last_rejection'] == 'NaN speed' and values['motors_idle'] == 'True'


@given(st.floats(1.0, 60.0), st.floats(0.001, 0.02), st.integers(50, 400))
def test_markers_go_out_at_their_wall_rate(rate, step, looks):
    pacer = ViewerPacer(rate, 10.0)
    times = [k * step for k in range(looks)]
    sent = [t for t in times if pacer.markers_due(t)]
    assert sent[0] == 0.0
    assert all(b - a >= 1.0 / rate - 1e-12 for a, b in zip(sent, sent[1:]))
    assert all(b - a < 1.0 / rate + step + 1e-9 for a, b in zip(sent, sent[1:]))


def test_no_markers_at_rate_zero_and_a_new_rate_takes_effect():
    pacer = ViewerPacer(0.0, 10.0)
    assert not any(pacer.markers_due(t * 0.01) for t in range(100))
    pacer.marker_rate = 10.0
    assert pacer.markers_due(1.0) and not pacer.markers_due(1.05) and pacer.markers_due(1.1)


@given(st.floats(0.5, 50.0), st.integers(1, 3000), st.floats(0.0, 3.0))
def test_the_path_gets_a_pose_per_period_of_sim_time_and_goes_out_at_most_at_that_rate(
        path_rate, samples, wall_per_sim):
    pacer = ViewerPacer(0.0, path_rate)
    dt, period = 0.004, 1.0 / path_rate
    appended, published = [], []
    for k in range(samples):
        t = k * dt
        append, publish = pacer.path_due(t, t * wall_per_sim, k == samples - 1)
        assert append or not publish  # a publish carries the pose just appended
        if append:
            appended.append(t)
        if publish:
            published.append(t * wall_per_sim)
    assert len(appended) == math.floor((samples - 1) * dt / period + 1e-9) + 1
    assert all(b - a >= period - dt - 1e-9 for a, b in zip(appended, appended[1:]))
    gaps = [b - a for a, b in zip(published, published[1:])]
    assert all(g >= period - 1e-9 for g in gaps[:-1])  # the last may come sooner
    if wall_per_sim * (period - dt) >= period:  # poses (on the sample grid) far enough apart
        assert len(published) == len(appended)  # in wall time: every one goes out


def test_the_last_sample_publishes_the_path_even_within_the_wall_period():
    pacer = ViewerPacer(0.0, 10.0)
    assert pacer.path_due(0.0, 0.0, False) == (True, True)
    assert pacer.path_due(0.1, 0.01, False) == (True, False)  # wall too soon
    assert pacer.path_due(0.2, 0.02, True) == (True, True)  # the last one goes out
    assert pacer.path_due(0.25, 0.5, True) == (False, False)  # no pose due
