"""
bag_log's decoding: the CDR walkers give what rclpy's deserializer gives (pure, no DDS).

Messages with another layout than our nodes' (frame ids, names, a reference with its
yaw rate in a different field order) are serialized by rclpy itself and decoded both
ways.
"""

import numpy as np
import pytest
from quad_smc_nn import bag_log
from quad_smc_nn import conversions as cv
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_node.trajectories import Reference

TOPICS = {cv.ODOM: 'nav_msgs/msg/Odometry',
          cv.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
          cv.CONTROL_INPUTS: 'geometry_msgs/msg/WrenchStamped',
          cv.COMMAND: 'sensor_msgs/msg/JointState',
          cv.TELEMETRY: 'std_msgs/msg/Float64MultiArray'}


def messages(rng):
    """Return {topic: a message of another node than ours} (rclpy objects)."""
    t = float(rng.integers(0, 10 ** 6)) / 250.0
    state = list(rng.normal(0.0, 1.0, 12))
    odom = cv.state_to_odometry(state, t)
    odom.header.frame_id, odom.child_frame_id = 'map', 'quad/base'
    ref = cv.reference_to_trajectory(Reference(tuple(rng.normal(size=3)),
                                               tuple(rng.normal(size=3)),
                                               tuple(rng.normal(size=3)),
                                               float(rng.uniform(-3, 3)), 0.1, 0.2), t)
    ref.header.frame_id, ref.joint_names = 'odom', ['quad']
    wrench = cv.inputs_to_wrench(tuple(rng.normal(size=4)), t)
    wrench.header.frame_id = 'quad/base'
    command = cv.rotor_speeds_to_joint_state(tuple(rng.uniform(0, 900, 4)), cv.stamp(t))
    command.name, command.position = ['m1', 'm2', 'm3', 'm4'], [0.0] * 4
    telemetry = cv.telemetry_to_array({'gains': list(rng.normal(size=12))}, t)
    return {cv.ODOM: odom, cv.REFERENCE: ref, cv.CONTROL_INPUTS: wrench,
            cv.COMMAND: command, cv.TELEMETRY: telemetry}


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
    msg = messages(np.random.default_rng(0))[cv.REFERENCE]
    msg.points = [msg.points[0], msg.points[0]]  # two points: not the walker's layout
    with pytest.raises(ValueError, match='one trajectory point'):
        bag_log._decode(cv.REFERENCE, TOPICS[cv.REFERENCE], serialize_message(msg))
