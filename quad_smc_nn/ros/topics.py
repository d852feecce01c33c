"""
The graph's interface: frames, topic names, QoS and the sample index of a stamp.

docs/graph.md has the table of topics with their rates, publishers and subscribers.
"""

import math

WORLD_FRAME, BODY_FRAME = 'world', 'base_link'
# What the streams mean (docs/graph.md, "Conventions"). 2: REP 103 / REP 105 (body rates in
# the odometry's twist, moments in N m); 1: the paper's variables (Euler rates, rotor-force
# differences in N). A bag's scenario.yaml records it; one without is read as 1.
CONVENTIONS = 2

# Topics (docs/graph.md has the table with rates, QoS, publishers and subscribers).
CLOCK, ODOM, REFERENCE, COMMAND = '/clock', '/quad/odom', '/quad/reference', '/quad/rotor_command'
CONTROL_INPUTS, DISTURBANCE = '/quad/control_inputs', '/quad/disturbance'
MARKERS = '/quad/markers'
TELEMETRY, PATH, DIAGNOSTICS = '/quad/controller/telemetry', '/quad/path', '/diagnostics'
ROTOR_NAMES = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
# The per-sample streams: one message per control sample, stamped with its sim time.
SAMPLED = (ODOM, REFERENCE, COMMAND, CONTROL_INPUTS, DISTURBANCE, TELEMETRY)


def qos(topic: str):
    """
    Return the QoS profile of a topic.

    Every topic's publishers: /quad/path: reliable, keep last 1, transient local (a late
    viewer gets the latest path); /quad/markers: reliable, keep last 10 (a viewer's
    default QoS matches it); everything else, /clock included: reliable, volatile,
    KEEP_ALL: lockstep runs the 250 Hz streams at kHz wall rates, and a keep-last writer
    drops what a slower reader (a recorder on a busy machine) has not acknowledged once
    its history is full; with KEEP_ALL it waits instead. /clock's readers follow ROS's
    clock QoS (:func:`clock_subscription_qos`), which a reliable writer serves.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic == PATH:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if topic == MARKERS:
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    return QoSProfile(depth=100, history=HistoryPolicy.KEEP_ALL,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def latest_qos(depth: int = 1):
    """
    Return the QoS of a control-path reader: reliable, keep last ``depth`` (newest wins).

    A controller that falls behind takes the newest state and skips the superseded ones
    (SPEC 9); the writers stay keep-all, so the recorder still gets every sample.
    """
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


def clock_subscription_qos():
    """Return ROS's clock QoS for a /clock reader: best effort, keep last 1 (the newest)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)


def sample_index(ns: int, rate: float) -> int:
    """
    Return the control sample k whose instant k / rate is at or before ``ns``.

    A stamp of a sample's own instant gives that sample (the float error of ns * rate
    is far below the 1e-6 tolerance); a /clock between two instants gives the earlier.
    """
    return int(math.floor(ns * 1e-9 * rate + 1e-6))
