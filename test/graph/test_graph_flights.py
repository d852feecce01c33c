"""The real graph flies (lockstep and realtime) and reproduces the offline core run."""

import time

import graph_harness as gh
import numpy as np
import pytest
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.ros import topics

PAPER = {f'disturbance.gain_{k}': 0.8 for k in 'abcd'}
RECORDED = [topics.ODOM, topics.REFERENCE, topics.COMMAND, topics.DIAGNOSTICS]
# Lockstep vs fly(): same core objects, same samples; only the message round trips
# (quaternion, body-frame twist: ~1e-16 relative) differ. Stated in docs/graph.md.
REPRODUCTION_BOUND = 1e-6  # m, max position difference over the flight


def _flight(mode, duration, kind='circle', extra=None, recorded=RECORDED):
    domain = gh.next_domain()
    observer = gh.Observer(domain, recorded)
    params = {'graph.time_mode': mode, 'sim.duration': duration, 'trajectory.kind': kind,
              'sim_node.wait_for_subscribers': 2, **PAPER, **(extra or {})}
    graph = gh.Graph(domain, params, before_sim=lambda: observer.matched(
        [topics.REFERENCE, topics.COMMAND]))
    try:
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) >= duration - 1e-6,
                    duration * 4 + 60, f'{mode} {kind} flight to reach {duration} s', poll=0.2)
        gh.wait_for(lambda: observer.last_stamp(topics.COMMAND) >= duration - 0.01, 10,
                    'the last command')
        assert graph.alive()
        return observer, graph
    except BaseException:
        graph.stop()
        observer.close()
        raise


@pytest.fixture
def flight(request):
    started = []

    def start(*args, **kwargs):
        started.append(_flight(*args, **kwargs))
        return started[-1]
    yield start
    for observer, graph in started:
        graph.stop()
        observer.close()


@pytest.mark.parametrize('kind', ['circle', 'spiral', 'lemniscate'])
def test_lockstep_flight_tracks_at_nominal_rates(flight, kind):
    duration = 15.0
    observer, _ = flight('lockstep', duration, kind)
    odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
    refs = gh.unique_by_stamp(observer.messages(topics.REFERENCE))
    commands = gh.unique_by_stamp(observer.messages(topics.COMMAND))
    assert gh.tracking_error(odom, refs, 10.0) < 0.05  # m; offline: about 1 cm
    for msgs in (odom, refs, commands):
        assert abs(gh.rate_in_sim_time(msgs, 1.0, duration - 1.0) - 250.0) <= 0.02 * 250.0
    # Every state answered at once: the sim resent none (a resend comes after 0.1 s wall
    # without an answer; a command taken late by the sim cost one about every second).
    gh.wait_for(lambda: observer.diagnostics('quad_sim_node').get('state') == 'finished', 30,
                "the sim's final diagnostics")
    final = observer.diagnostics('quad_sim_node')
    assert int(final['lockstep_resends']) <= 2, final
    assert int(final['commands_ignored']) <= 2, final


def test_lockstep_reproduces_the_offline_flight(flight):
    duration = 20.0
    observer, _ = flight('lockstep', duration, 'circle')
    scenario = Scenario().with_(sim={'duration': duration}, disturbance={
        f'gain_{k}': 0.8 for k in 'abcd'})
    offline = fly(scenario, keys=('t', 'position'))
    odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
    t = gh.stamps(odom)
    graph = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                       m.pose.pose.position.z] for m in odom])
    assert len(odom) == len(offline['t']) + 1  # samples 0..N-1, and the final state
    assert np.allclose(t[:-1], offline['t'], atol=1e-9)
    difference = np.abs(graph[:-1] - offline['position']).max()
    final = np.abs(graph[-1] - offline['final_state'][[6, 8, 10]]).max()
    assert max(difference, final) < REPRODUCTION_BOUND, difference


def test_realtime_flight_tracks(flight):
    duration = 12.0
    start = time.monotonic()
    observer, _ = flight('realtime', duration, 'circle')
    assert time.monotonic() - start >= duration
    odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
    refs = gh.unique_by_stamp(observer.messages(topics.REFERENCE))
    assert gh.tracking_error(odom, refs, 10.0) < 0.05
    # rate of /quad/odom in wall time (arrival times at the observer) over 8 s
    arrivals = np.array([t for t, _ in observer.records[topics.ODOM]])
    window = arrivals[(arrivals > arrivals[0] + 2.0) & (arrivals < arrivals[0] + 10.0)]
    assert abs(len(window) / 8.0 - 250.0) <= 0.02 * 250.0
    assert abs(gh.rate_in_sim_time(odom, 1.0, duration - 1.0) - 250.0) <= 0.02 * 250.0


def test_ismc_adaptive_flies_the_graph_from_the_path_as_the_core_does(flight):
    """The controller beyond the paper in the node: on_path start, wind; telemetry labelled."""
    duration = 8.0
    extra = {'controller.kind': 'ismc_adaptive', 'sim.start': 'on_path',
             'disturbance.wind_x': 2.0, 'disturbance.payload_mass': 0.3,
             'disturbance.payload_time': 4.0}
    observer, _ = flight('lockstep', duration, 'lemniscate', extra,
                         recorded=RECORDED + [topics.TELEMETRY])
    scenario = Scenario().with_(
        sim={'duration': duration, 'start': 'on_path'}, trajectory={'kind': 'lemniscate'},
        controller={'kind': 'ismc_adaptive'},
        disturbance={'wind_x': 2.0, 'payload_mass': 0.3, 'payload_time': 4.0,
                     **{f'gain_{k}': 0.8 for k in 'abcd'}})
    offline = fly(scenario, keys=('t', 'position', 'adaptive'))
    odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
    graph = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                       m.pose.pose.position.z] for m in odom])
    assert np.abs(graph[:-1] - offline['position']).max() < REPRODUCTION_BOUND
    telemetry = observer.messages(topics.TELEMETRY)
    labels = telemetry[-1].layout.dim[0].label.split(',')
    assert labels[-6:] == ['d_z', 'd_x', 'd_y', 'eps_x', 'eps_y', 'saturated']
    rows = {round(m.data[0], 6): dict(zip(labels, m.data)) for m in telemetry}
    last = rows[round(float(offline['t'][-1]), 6)]  # the sample the core logged last
    assert last['d_x'] == pytest.approx(offline['adaptive'][-1, 1], rel=1e-6, abs=1e-9)
    assert last['d_x'] < -0.5  # the wind estimate, -F/m = -1 m/s^2, on its way
