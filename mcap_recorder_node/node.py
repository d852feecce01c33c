"""
Record topics to an MCAP bag in rosbag2's layout (the graph's ``ros2 bag record``).

Subscribes every selected topic with ``raw=True`` (the CDR bytes are written as they
arrive), with a QoS adapted to the publishers' offers as rosbag2 does, and keeps
discovering new topics. SIGINT and SIGTERM finalize the bag; a kill -9 loses the
open chunk and what was still in flight to the recorder.

    mcap_recorder_node --ros-args -p output:=/tmp/run1 -p compression:=zstd
"""

import signal
import sys
import time

from quad_smc_nn.bag import BagError, BagWriter, COMPRESSIONS, DEFAULT_CHUNK_SIZE
from quad_smc_nn.bag import message_class, qos_profile_dict
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

NODE_NAME = 'mcap_recorder_node'
# Keep-last depth of each subscription: at 1 kHz this covers a 1 s stall without loss.
QUEUE_DEPTH = 1000
# How often the spin loop looks at the stop flag set by the signal handlers (s).
SPIN_TIMEOUT = 0.05
# On stop, keep taking queued messages until DRAIN_IDLE_SPINS spins of DRAIN_IDLE s took
# none (at most DRAIN_BUDGET s).
DRAIN_IDLE, DRAIN_IDLE_SPINS, DRAIN_BUDGET = 0.05, 3, 2.0
EXECUTORS = ('single', 'events')


class RecorderConfigError(Exception):
    """A parameter is missing or invalid (one line for the user)."""


def adapted_qos(offered) -> QoSProfile:
    """
    Return the subscription QoS for a topic's publishers, as rosbag2's adaptive QoS.

    Reliable only if every publisher is reliable, transient local only if every
    publisher is. A reliable topic is kept with KEEP_ALL: a recorder that falls
    behind then slows its writers down instead of losing samples; a best-effort one
    keeps the last ``QUEUE_DEPTH``.
    """
    profiles = [info.qos_profile for info in offered]
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
        depth=QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _is_hidden(topic: str) -> bool:
    return any(part.startswith('_') for part in topic.split('/') if part)


class McapRecorder(Node):
    """Subscribe to the selected topics and write every message to a BagWriter."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        output = self._declare('output', Parameter.Type.STRING, ParameterType.PARAMETER_STRING,
                               'bag directory to create (required; must not exist or be empty)')
        self.topics = set(self._declare(
            'topics', Parameter.Type.STRING_ARRAY, ParameterType.PARAMETER_STRING_ARRAY,
            'topics to record (exact names); empty: every topic') or ())
        self.exclude = set(self._declare(
            'exclude', Parameter.Type.STRING_ARRAY, ParameterType.PARAMETER_STRING_ARRAY,
            'topics never to record (exact names)') or ())
        compression = self._declare(
            'compression', 'none', ParameterType.PARAMETER_STRING,
            'chunk compression: none (rosbag2 default), zstd or lz4')
        chunk_size = self._declare(
            'chunk_size', DEFAULT_CHUNK_SIZE, ParameterType.PARAMETER_INTEGER,
            'MCAP chunk size in bytes (a kill -9 loses the open chunk and what is in flight)',
            integer_range=[IntegerRange(from_value=256, to_value=1 << 30, step=1)])
        period = self._declare(
            'discovery_period', 0.5, ParameterType.PARAMETER_DOUBLE,
            'how often to look for new topics (s)',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0, step=0.0)])
        self.executor_kind = self._declare(
            'executor', 'events', ParameterType.PARAMETER_STRING,
            'single: SingleThreadedExecutor, publish_time = the send time; events: '
            'EventsExecutor (less CPU), publish_time = the receive time')
        if self.executor_kind not in EXECUTORS:
            raise RecorderConfigError(f'executor must be one of {", ".join(EXECUTORS)}, '
                                      f'not {self.executor_kind!r}')
        self.with_info = self.executor_kind == 'single'
        if not output:
            raise RecorderConfigError('parameter output (the bag directory) is required')
        if compression not in COMPRESSIONS:
            raise RecorderConfigError(
                f'compression must be one of {", ".join(sorted(COMPRESSIONS))}, '
                f'not {compression!r}')
        try:
            self.bag = BagWriter(output, compression=compression, chunk_size=chunk_size)
        except (BagError, OSError) as exc:
            raise RecorderConfigError(str(exc)) from None
        self.sim_time = self.get_parameter('use_sim_time').value
        self._recorded = {}
        self._skipped = set()
        self.discover()
        self.create_timer(period, self.discover)
        self.get_logger().info(
            f'recording to {self.bag.mcap_path} (compression {compression}, '
            f'chunk {chunk_size} B, topics: {", ".join(sorted(self.topics)) or "all"})')

    def _declare(self, name, default, ptype, description, **ranges):
        descriptor = ParameterDescriptor(type=ptype, description=description, read_only=True,
                                         **ranges)
        try:
            value = self.declare_parameter(name, default, descriptor).value
        except ParameterUninitializedException:
            return None
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise RecorderConfigError(f'parameter {name}: {exc}') from None
        return value

    def selected(self, topic: str) -> bool:
        """Return whether a topic is to be recorded (hidden topics only when named)."""
        if topic in self.exclude:
            return False
        if self.topics:
            return topic in self.topics
        return not _is_hidden(topic)

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription yet."""
        if self.bag.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped or not self.selected(topic):
                continue
            offered = self.get_publishers_info_by_topic(topic)
            if not offered:
                continue  # only subscribers so far: the offered QoS is not known yet
            if len(types) > 1:
                self.get_logger().warning(f'{topic} has several types {types}; recording '
                                          f'{types[0]}')
            try:
                msg_type = message_class(types[0])
                self.bag.add_topic(topic, types[0],
                                   [qos_profile_dict(info.qos_profile) for info in offered],
                                   str(offered[0].topic_type_hash))
            except BagError as exc:
                self.get_logger().error(f'not recording {topic}: {exc}')
                self._skipped.add(topic)
                continue
            self._recorded[topic] = self.create_subscription(
                msg_type, topic, self._writer_for(topic), adapted_qos(offered), raw=True)
            self.get_logger().debug(f'recording {topic} ({types[0]})')

    def _writer_for(self, topic: str):
        """Return the subscription callback that writes one topic's CDR bytes."""
        write = self.bag.write
        now = self.get_clock().now
        if not self.with_info:
            # rclpy 7.1.6's EventsExecutor fails on (message, info) callbacks: no send time.
            if self.sim_time:
                def on_message(data):
                    write(topic, data, now().nanoseconds)
            else:
                def on_message(data):
                    write(topic, data, time.time_ns())
        elif self.sim_time:
            def on_message(data, info):
                write(topic, data, now().nanoseconds, info['source_timestamp'],
                      (info['publication_sequence_number'] or 0) & 0xFFFFFFFF)
        else:
            def on_message(data, info):
                write(topic, data, info['received_timestamp'] or time.time_ns(),
                      info['source_timestamp'],
                      (info['publication_sequence_number'] or 0) & 0xFFFFFFFF)
        return on_message

    def finish(self) -> None:
        """Stop recording, finalize the bag and log the message count of each topic."""
        if self.bag.closed:
            return
        for subscription in self._recorded.values():
            self.destroy_subscription(subscription)
        self._recorded.clear()
        self.bag.close()
        counts = self.bag.counts
        lines = ', '.join(f'{topic}: {count}' for topic, count in sorted(counts.items()))
        self.get_logger().info(f'wrote {sum(counts.values())} messages to '
                               f'{self.bag.mcap_path} ({lines or "no topics"})')


def drain(executor, node: McapRecorder, budget: float = DRAIN_BUDGET) -> None:
    """Take what is already queued in the subscriptions before closing (bounded in time)."""
    deadline = time.monotonic() + budget
    idle = 0
    # One spin_once may run a timer instead of a message: stop after a few idle ones.
    while idle < DRAIN_IDLE_SPINS and rclpy.ok() and time.monotonic() < deadline:
        before = sum(node.bag.counts.values())
        executor.spin_once(timeout_sec=DRAIN_IDLE)
        idle = idle + 1 if sum(node.bag.counts.values()) == before else 0


def make_executor(kind: str):
    """Return the executor of that kind ('events' falls back to 'single' if absent)."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


def main(args=None) -> int:
    """Record until SIGINT or SIGTERM, then finalize the bag; return the exit code."""
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    # Own handlers (not rclpy's): a signal only sets a flag, so it never interrupts a
    # write half way; the spin loop sees it within SPIN_TIMEOUT and closes the bag.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request_stop)
    try:
        node = McapRecorder()
    except RecorderConfigError as exc:
        print(f'{NODE_NAME}: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = make_executor(node.executor_kind)
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        drain(executor, node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # rclpy's own signal path (e.g. handlers installed by an embedding process)
    finally:
        node.finish()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
