"""Parameter validation (start-up and runtime) and rejected commands, on the real graph."""

import math

import graph_harness as gh
import message_oracles as oracles
import numpy as np
import pytest
from quad_smc_nn.ros import messages, topics

BAD_START = {'quad_sim_node': ({'sim.duration': -1.0}, 'sim.duration'),
             'trajectory_node': ({'trajectory.kind': 'square'}, 'trajectory.kind'),
             'smc_nn_controller_node': ({'smc.eps_min': 60.0}, 'smc.eps_min')}


@pytest.mark.parametrize('node', sorted(BAD_START))
def test_bad_value_at_start_exits_2_with_one_line(node):
    params, name = BAD_START[node]
    code, out, err = gh.run_once(node, params, gh.next_domain())
    lines = [line for line in err.splitlines() if 'RTPS_TRANSPORT_SHM' not in line]
    assert code == 2, (out, err)
    assert len(lines) == 1 and name in lines[0] and 'Traceback' not in err, err


def _rotation_matrix(x, y, z, w):
    """Return the body-to-world rotation of a unit quaternion (the standard formula)."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.fixture
def running_graph():
    domain = gh.next_domain()
    observer = gh.Observer(domain, [topics.ODOM, topics.REFERENCE, topics.DISTURBANCE,
                                    topics.DIAGNOSTICS])
    graph = gh.Graph(domain, {'graph.time_mode': 'lockstep', 'sim.duration': 0.0,
                              'sim_node.wait_for_subscribers': 2},
                     before_sim=lambda: observer.matched([topics.REFERENCE]))
    yield observer, graph
    graph.stop()
    observer.close()


def _sim_time(observer):
    return observer.last_stamp(topics.ODOM)


def test_runtime_parameters_and_faults(running_graph):
    observer, graph = running_graph
    gh.wait_for(lambda: _sim_time(observer) > 1.0, 60, 'the flight to start')
    # Refused with a reason, node still answers: out of range (rclpy's own check),
    # the dataclass's cross-check, and a read-only parameter.
    for node, values, words in (
            ('quad_sim_node', {'disturbance.gain_a': 500.0}, 'disturbance.gain_a'),
            ('smc_nn_controller_node', {'smc.eps_min': 60.0}, 'eps_max'),
            ('quad_sim_node', {'vehicle.mass': 3.0}, 'read-only')):
        result = observer.set_parameters(node, values)[0]
        assert not result.successful and words in result.reason, result.reason
    assert graph.alive()
    before = observer.last(topics.DISTURBANCE)
    assert before.wrench.force.z == 0.0 and before.wrench.torque.x == 0.0
    result = observer.set_parameters('quad_sim_node', {'disturbance.gain_a': 0.8,
                                                       'disturbance.wind_x': 1.5})[0]
    assert result.successful, result.reason
    changed = _sim_time(observer)
    gh.wait_for(lambda: _sim_time(observer) > changed + 0.5, 30, 'flight to go on')
    after = observer.last(topics.DISTURBANCE)
    # The wrench is in base_link: the state of the same stamp turns it back into world.
    same = [m for m in observer.messages(topics.ODOM) if m.header.stamp == after.header.stamp]
    q = same[-1].pose.pose.orientation
    body = np.array([after.wrench.force.x, after.wrench.force.y, after.wrench.force.z])
    world = _rotation_matrix(q.x, q.y, q.z, q.w) @ body
    assert world[0] == pytest.approx(1.5, abs=1e-9) and world[1] == pytest.approx(0.0, abs=1e-9)
    assert world[2] != 0.0  # m fs1 = m A phi sin t
    # A runtime change of the trajectory takes effect.
    assert observer.set_parameters('trajectory_node', {'trajectory.kind': 'hover'})[0].successful
    changed = _sim_time(observer)
    gh.wait_for(lambda: _sim_time(observer) > changed + 0.5, 30, 'flight to go on')
    ref = messages.trajectory_to_reference(observer.last(topics.REFERENCE))
    assert ref.position == (0.0, 0.0, 1.0)
    # A NaN command does not take the sim down and is counted.
    from sensor_msgs.msg import JointState
    publisher = observer.publisher(JointState, topics.COMMAND)
    gh.wait_for(lambda: publisher.get_subscription_count() > 0, 30, 'the sim to subscribe')
    bad = oracles.rotor_speeds_to_joint_state((math.nan, 1.0, 1.0, 1.0), messages.stamp(0.0))
    for _ in range(3):
        publisher.publish(bad)
    gh.wait_for(lambda: int(observer.diagnostics('quad_sim_node').get('commands_rejected', 0))
                >= 3, 10, 'the rejected commands on /diagnostics')
    assert 'not finite' in observer.diagnostics('quad_sim_node')['last_rejection']
    changed = _sim_time(observer)
    gh.wait_for(lambda: _sim_time(observer) > changed + 0.5, 30, 'flight to go on')
    assert graph.alive()
