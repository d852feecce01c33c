"""
The graph's interface: frames, topic names, QoS and the sample index of a stamp.

docs/graph.md has the table of topics with their rates, publishers and subscribers.
"""

import math

WORLD_FRAME, BODY_FRAME = 'world', 'base_link'

# Topics (docs/graph.md has the table with rates, QoS, publishers and subscribers).
CLOCK, ODOM, REFERENCE, COMMAND = '/clock', '/quad/odom', '/quad/reference', '/quad/rotor_command'
CONTROL_INPUTS, DISTURBANCE = '/quad/control_inputs', '/quad/disturbance'
TELEMETRY, PATH, DIAGNOSTICS = '/quad/controller/telemetry', '/quad/path', '/diagnostics'
ROTOR_NAMES = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
# The per-sample streams: one message per control sample, stamped with its sim time.
SAMPLED = (ODOM, REFERENCE, COMMAND, CONTROL_INPUTS, DISTURBANCE, TELEMETRY)


def qos(topic: str):
    """
    Return the QoS profile of a topic.

    /clock: ROS's clock QoS (best effort, keep last 1); /quad/path: reliable, keep
    last 1, transient local (a late viewer gets the latest path); everything else:
    reliable, volatile, KEEP_ALL: lockstep runs the 250 Hz streams at kHz wall rates,
    and a keep-last writer drops what a slower reader (a recorder on a busy machine)
    has not acknowledged once its history is full; with KEEP_ALL it waits instead.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic == CLOCK:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST)
    if topic == PATH:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=100, history=HistoryPolicy.KEEP_ALL,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def sample_index(ns: int, rate: float) -> int:
    """
    Return the control sample k whose instant k / rate is at or before ``ns``.

    A stamp of a sample's own instant gives that sample (the float error of ns * rate
    is far below the 1e-6 tolerance); a /clock between two instants gives the earlier.
    """
    return int(math.floor(ns * 1e-9 * rate + 1e-6))
