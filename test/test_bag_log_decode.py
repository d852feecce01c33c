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
    wrench = oracles.inputs_to_wrench(tuple(rng.normal(size=4)), t)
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


@pytest.mark.parametrize('seed', range(10))
def test_walkers_equal_rclpy_on_foreign_layouts(seed):
    for topic, msg in messages(np.random.default_rng(seed)).items():
        data = serialize_message(msg)
        fast = bag_log._decode(topic, TOPICS[topic], data)
        slow = bag_log._DECODERS[topic][1](deserialize_message(data, type(msg)))
        assert fast[0] == slow[0], topic
        assert flat(fast[1]) == pytest.approx(flat(slow[1]), rel=0, abs=1e-12), topic
        assert len(flat(fast[1])) > 3, topic


def test_a_layout_the_walker_cannot_read_falls_back_to_rclpy():
    msg = messages(np.random.default_rng(0))[topics.REFERENCE]
    msg.points = [msg.points[0], msg.points[0]]  # two points: not the walker's layout
    with pytest.raises(ValueError, match='one trajectory point'):
        bag_log._decode(topics.REFERENCE, TOPICS[topics.REFERENCE], serialize_message(msg))
