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


# Realtime writers keep at most this many samples of history (the Fast DDS profile's
# resource limit, fastdds_profile.xml, is above it).
MAX_HISTORY = 20000


def history_depth(seconds: float, rate: float) -> int:
    """Return the keep-last depth that holds ``seconds`` of a stream at ``rate`` Hz."""
    return max(1, min(MAX_HISTORY, int(math.ceil(seconds * rate))))


def qos(topic: str, depth: int = 0):
    """
    Return the QoS profile of a topic's publishers.

    /quad/path: reliable, keep last 1, transient local (a late viewer gets the latest
    path); /quad/markers: reliable, keep last 10 (a viewer's default QoS matches it);
    everything else, /clock included, reliable and volatile with the history the time
    mode needs (docs/graph.md, "Observers"): ``depth`` 0 (lockstep) keeps all, so a
    reader that falls behind (the recorder) holds the flight and loses nothing: lockstep
    is virtual time; ``depth`` > 0 (realtime) keeps the last ``depth`` samples
    (:func:`history_depth`), so no reader can make a publish wait: one that falls further
    behind loses the oldest, which the recorder counts. /clock's readers follow ROS's
    clock QoS (:func:`clock_subscription_qos`), which a reliable writer serves.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic == PATH:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if topic == MARKERS:
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    history = HistoryPolicy.KEEP_LAST if depth > 0 else HistoryPolicy.KEEP_ALL
    return QoSProfile(depth=depth if depth > 0 else 100, history=history,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def latest_qos(depth: int = 1):
    """
    Return the QoS of a control-path reader: reliable, keep last ``depth`` (newest wins).

    A controller that falls behind takes the newest state and skips the superseded ones
    (SPEC 9); the writers keep more (:func:`qos`), for the recorder.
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
