"""
bag_log's decoding: the CDR walkers give what rclpy's deserializer gives (pure, no DDS).

Messages with another layout than our nodes' (frame ids, names, a reference with its
yaw rate in a different field order) are serialized by rclpy itself and decoded both
ways.
"""

import message_oracles as oracles
import numpy as np
import pytest
from quad_smc_nn.bag import flight_log as bag_log
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros import messages as ros_messages, topics
from rclpy.serialization import deserialize_message, serialize_message

TOPICS = {topics.ODOM: 'nav_msgs/msg/Odometry',
          topics.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
          topics.CONTROL_INPUTS: 'geometry_msgs/msg/WrenchStamped',
          topics.COMMAND: 'sensor_msgs/msg/JointState',
          topics.TELEMETRY: 'std_msgs/msg/Float64MultiArray'}


def messages(rng):
    """Return {topic: a message of another node than ours} (rclpy objects)."""
    t = float(rng.integers(0, 10 ** 6)) / 250.0
    state = list(rng.normal(0.0, 1.0, 12))
    odom = oracles.state_to_odometry(state, t)
    odom.header.frame_id, odom.child_frame_id = 'map', 'quad/base'
    ref = oracles.reference_to_trajectory(Reference(tuple(rng.normal(size=3)),
                                                    tuple(rng.normal(size=3)),
                                                    tuple(rng.normal(size=3)),
                                                    float(rng.uniform(-3, 3)), 0.1, 0.2), t)
    ref.header.frame_id, ref.joint_names = 'odom', ['quad']
    wrench = oracles.inputs_to_wrench(tuple(rng.normal(size=4)), 0.45, t)
    wrench.header.frame_id = 'quad/base'
    command = oracles.rotor_speeds_to_joint_state(tuple(rng.uniform(0, 900, 4)),
                                                  ros_messages.stamp(t))
    command.name, command.position = ['m1', 'm2', 'm3', 'm4'], [0.0] * 4
    telemetry = oracles.telemetry_to_array({'gains': list(rng.normal(size=12))}, t)
    return {topics.ODOM: odom, topics.REFERENCE: ref, topics.CONTROL_INPUTS: wrench,
            topics.COMMAND: command, topics.TELEMETRY: telemetry}


def flat(value):
    """Return the numbers of a (nested) decoded value as one list."""
    if isinstance(value, (list, tuple)):
        return [x for item in value for x in flat(item)]
    return [float(value)]


@pytest.mark.parametrize('conventions', [1, 2])
@pytest.mark.parametrize('seed', range(10))
def test_walkers_equal_rclpy_on_foreign_layouts(seed, conventions):
    decoders = bag_log._decoders(conventions)
    for topic, msg in messages(np.random.default_rng(seed)).items():
        data = serialize_message(msg)
        fast = bag_log._decode(decoders, topic, TOPICS[topic], data)
        slow = decoders[topic][1](deserialize_message(data, type(msg)))
        assert fast[0] == slow[0], topic
        assert flat(fast[1]) == pytest.approx(flat(slow[1]), rel=0, abs=1e-12), topic
        assert len(flat(fast[1])) > 3, topic


def test_a_layout_the_walker_cannot_read_falls_back_to_rclpy():
    msg = messages(np.random.default_rng(0))[topics.REFERENCE]
    msg.points = [msg.points[0], msg.points[0]]  # two points: not the walker's layout
    with pytest.raises(ValueError, match='one trajectory point'):
        bag_log._decode(bag_log._decoders(2), topics.REFERENCE, TOPICS[topics.REFERENCE],
                        serialize_message(msg))


def _bag_of_one_flight(path, conventions, state, inputs, arm):
    """Write a bag of two samples whose odometry and wrench follow ``conventions`` (1 or 2)."""
    from quad_smc_nn.bag.writer import BagWriter
    from quad_smc_nn.core.scenario import Scenario
    from quad_smc_nn.core.trajectories import Hover
    from quad_smc_nn.ros import wire
    import yaml
    odom = oracles.state_to_odometry(state, 0.0)
    wrench = oracles.inputs_to_wrench(inputs, arm, 0.0)
    if conventions == 1:  # Euler rates in the twist, U2 and U3 as they are
        a = odom.twist.twist.angular
        a.x, a.y, a.z = state[1], state[3], state[5]
        t = wrench.wrench.torque
        t.x, t.y = inputs[1], inputs[2]
    with BagWriter(str(path)) as writer:
        for topic in TOPICS:
            writer.add_topic(topic, TOPICS[topic])
        for k in range(2):
            odom.header.stamp = wrench.header.stamp = ros_messages.stamp(k * 0.004)
            writer.write(topics.ODOM, serialize_message(odom))
            writer.write(topics.CONTROL_INPUTS, serialize_message(wrench))
            writer.write(topics.REFERENCE, wire.reference_to_trajectory_cdr(
                Hover().sample(k * 0.004), k * 0.004))
            writer.write(topics.COMMAND, wire.rotor_speeds_to_joint_state_cdr(
                (800.0,) * 4, k * 4_000_000))
    scenario = Scenario().with_(vehicle={'arm_length': arm}).as_dict()
    if conventions == 2:
        scenario['conventions'] = 2
    (path / 'scenario.yaml').write_text(yaml.safe_dump(scenario))
    return str(path)


@pytest.mark.parametrize('conventions', [1, 2])
def test_a_bag_is_read_by_the_conventions_it_records(tmp_path, conventions):
    state = [0.3, 0.5, -0.2, 0.4, 1.0, -0.3, 1.0, 2.0, 3.0, -1.0, 4.0, 0.5]
    inputs, arm = (20.0, 0.4, -0.3, 0.02), 0.3
    bag = _bag_of_one_flight(tmp_path / f'bag{conventions}', conventions, state, inputs, arm)
    log, info = bag_log.flight_log(bag)
    assert info['conventions'] == conventions
    assert log['state'][0] == pytest.approx(state, abs=1e-12)  # Euler rates back, either way
    assert log['thrust_torques'][0] == pytest.approx(inputs, rel=1e-12)  # the paper's U
