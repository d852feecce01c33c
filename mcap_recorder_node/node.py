"""
Record topics to an MCAP bag in rosbag2's layout (the graph's ``ros2 bag record``).

Reads every selected topic as CDR bytes, with a QoS adapted to the publishers' offers
as rosbag2 does, and keeps discovering new topics. The readers are not spun by the
executor: every ``poll_period`` the recorder takes all that is queued on every reader
and writes it (one wake-up per period, however many messages: an executor callback
per message cost three times the CPU, docs/performance.md). The
log time is the DDS reception time, the publish time the writer's source timestamp.
SIGINT and SIGTERM finalize the bag; a kill -9 loses the open chunk and what was
still in flight to the recorder. What the bag lacks (messages its writers published that
it never got, or got but could not write: a full disk) is counted per writer by sample
number (:class:`quad_smc_nn.protocols.recording.GapCounter`), written into the bag and
said in one line at the end; the exit code is then 3 (docs/recording.md). The other rules
(which topics, their QoS, the drain on stop, a write error) are protocols/recorder.py's.

    mcap_recorder_node --ros-args -p output:=/tmp/run1 -p compression:=zstd
"""

import time

from quad_smc_nn.bag.reader import message_class
from quad_smc_nn.bag.schema import BagError, qos_profile_dict
from quad_smc_nn.bag.writer import BagWriter
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.protocols.outcome import RECORD_INCOMPLETE as INCOMPLETE
from quad_smc_nn.protocols.recorder import (adapted_qos, bag_record, by_writer_gid, Drain,
                                            gap_lines, TopicSelection, WriteErrorRule,
                                            writer_name, wrote_line)
from quad_smc_nn.protocols.recording import GapCounter
from quad_smc_nn.ros.idle_watch import IdleWatch
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.runtime import batch_scheduling, hurried, lower_priority, run_node
from quad_smc_nn.ros.take import raw_reader, SourceTaker
from quad_smc_nn.ros.wire import message_stamp_ns
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

NODE_NAME = 'mcap_recorder_node'
PARAMETERS = NODE_PARAMETERS[NODE_NAME]


def reader_qos(offers) -> QoSProfile:
    """Return the rclpy QoSProfile of :func:`adapted_qos` for a topic's offers (rosbag2's)."""
    qos = adapted_qos(offers)
    return QoSProfile(history=HistoryPolicy.get_from_short_key(qos.history), depth=qos.depth,
                      reliability=ReliabilityPolicy.get_from_short_key(qos.reliability),
                      durability=DurabilityPolicy.get_from_short_key(qos.durability))


class McapRecorder(Node):
    """Subscribe to the selected topics and write every message to a BagWriter."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        options = LiveParameters(self, PARAMETERS)['']
        if not options.output:
            raise ParameterError('output: the bag directory is required (-p output:=DIR)')
        self.selection = TopicSelection(options.topics, options.exclude)
        self.executor_kind = options.executor  # run_node builds this executor
        self.poll_period = options.poll_period
        error = lower_priority(options.nice) if options.nice else None
        if error:
            self.get_logger().warning(f'nice {options.nice}: {error}')
        error = batch_scheduling() if options.batch else None
        if error:
            self.get_logger().warning(f'batch: SCHED_BATCH refused ({error}); the default '
                                      'policy runs on')
        try:
            self.bag = BagWriter(options.output, compression=options.compression,
                                 chunk_size=options.chunk_size)
        except (BagError, OSError) as exc:
            raise ParameterError(f'output: {exc}') from None
        if self.bag.reserve_error:
            self.get_logger().warning(f'no room held for finalizing the bag on a full disk: '
                                      f'{self.bag.reserve_error}')
        self.on_write_error = WriteErrorRule(options.on_write_error)
        self.done, self.exit_code = Future(), 0  # done: run_node stops spinning
        self.write_error = ''  # the write error, when and after what, once the writing ended
        self._types = {}  # topic -> type name, for the stamps around a gap
        self.gaps = GapCounter(lambda topic, data: message_stamp_ns(self._types[topic], data))
        self.idle = IdleWatch(options.idle_lag, options.batch, self.get_logger())
        if options.idle:
            self.idle.enter()
        self.sim_time = self.get_parameter('use_sim_time').value
        self._recorded = {}  # topic -> its reader: an rcl subscription no executor spins
        self._readers = []  # [topic, reader, message type, SourceTaker or None]
        self._skipped = set()
        self.discover()
        self.create_timer(options.discovery_period, self.discover)
        self.get_logger().info(
            f'recording to {self.bag.mcap_path} (compression {options.compression}, '
            f'chunk {options.chunk_size} B, topics: {self.selection.describe()})')

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription yet."""
        if self.bag.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if (topic in self._recorded or topic in self._skipped
                    or not self.selection.selected(topic)):
                continue
            offered = self.get_publishers_info_by_topic(topic)
            if not offered:
                continue  # only subscribers so far: the offered QoS is not known yet
            offers = [qos_profile_dict(info.qos_profile) for info in offered]
            if len(types) > 1:
                self.get_logger().warning(f'{topic} has several types {types}; recording '
                                          f'{types[0]}')
            try:
                msg_type = message_class(types[0])
                self.bag.add_topic(topic, types[0], offers, str(offered[0].topic_type_hash))
            except BagError as exc:
                self.get_logger().error(f'not recording {topic}: {exc}')
                self._skipped.add(topic)
                continue
            reader = raw_reader(self, msg_type, topic, reader_qos(offers))
            self._recorded[topic] = reader
            self._types[topic] = types[0]
            self._readers.append([topic, reader, msg_type, None])  # a SourceTaker once needed
            self.get_logger().debug(f'recording {topic} ({types[0]})')

    def take_all(self) -> int:
        """
        Take and write every queued message of every reader; return how many.

        Each message is counted by its writer's sample number: with the writer's GID
        (a ctypes take, 2 us more per message) once the topic had several writers.
        """
        write, taken_by = self.bag.write, self.gaps.taken
        clock = self.get_clock()
        taken = 0
        for entry in self._readers:
            topic, reader, msg_type, taker = entry
            if by_writer_gid(taker is not None, reader.get_publisher_count):
                taker = entry[3] = taker or SourceTaker(reader)
                taken += self._take_sources(topic, taker)
                continue
            take = reader.take_message
            while True:
                got = take(msg_type, True)
                if got is None:
                    break
                data, info = got
                stamp = clock.now().nanoseconds if self.sim_time else (
                    info['received_timestamp'] or time.time_ns())
                sequence = info['publication_sequence_number'] or 0
                if taken_by(topic, None, sequence, data, write(
                        topic, data, stamp, info['source_timestamp'], sequence & 0xFFFFFFFF)):
                    self._name(topic, None)
                taken += 1
        if self.bag.write_error and not self.bag.closed:
            self._write_failed()
        return taken

    def _take_sources(self, topic: str, taker: SourceTaker) -> int:
        """Take a topic's messages with their writers' GIDs; return how many."""
        clock, taken = self.get_clock(), 0
        while True:
            got = taker.take()
            if got is None:
                return taken
            data, gid, sequence = got
            stamp = clock.now().nanoseconds if self.sim_time else (
                taker.received_timestamp or time.time_ns())
            if self.gaps.taken(topic, gid, sequence, data, self.bag.write(
                    topic, data, stamp, taker.source_timestamp, sequence & 0xFFFFFFFF)):
                self._name(topic, gid)
            taken += 1

    def _name(self, topic: str, gid) -> None:
        """Name a new writer of ``topic`` by its GID (None: the topic's one writer)."""
        name = writer_name(gid, [(i.node_name, bytes(i.endpoint_gid))
                                 for i in self.get_publishers_info_by_topic(topic)])
        if name is not None:
            self.gaps.names[(topic, gid)] = name

    def _write_failed(self) -> None:
        """Finalize the bag now that it cannot be written any more; then go on or stop."""
        rule = self.on_write_error
        self.write_error = rule.error(self.bag.write_error, time.time(),
                                      self.gaps.last_recorded_ns())
        finalized = self._close_bag()
        self.get_logger().error(rule.line(self.write_error, sum(self.bag.counts.values()),
                                          finalized))
        self.exit_code = INCOMPLETE
        if rule.stops:
            self.done.set_result(True)

    def _close_bag(self) -> bool:
        """Finalize the bag with the record of what it lacks; return whether it is."""
        return self.bag.close(bag_record(self.gaps.gaps(),
                                         self.write_error or self.bag.write_error))

    def spin_step(self, executor, timeout: float) -> None:
        """
        Take everything queued, then serve timers and services (run_node's spin step).

        The executor waits for the rest of ``poll_period`` (the discovery timer and the
        parameter services are its only entities), then the next step takes what came
        meanwhile: one wake-up per period, however many messages arrived.
        """
        start = time.monotonic()
        self.idle.look()
        self.take_all()
        rest = min(timeout, self.poll_period) - (time.monotonic() - start)
        executor.spin_once(timeout_sec=max(0.0, rest))

    def finish(self, executor) -> None:
        """Take what is already queued, finalize the bag, say its counts and what it lacks."""
        self.idle.stop()
        if rclpy.ok() and self.on_write_error.drains(self.bag.closed):
            self._drain(executor)
        self.take_all()
        for reader in self._recorded.values():
            reader.destroy_when_not_in_use()
        for entry in self._readers:
            if entry[3] is not None:
                entry[3].close()
        self._readers.clear()
        self._recorded.clear()
        finalized = self._close_bag() if not self.bag.closed else self.bag.finalized
        self.get_logger().info(wrote_line(self.bag.counts, self.bag.mcap_path, finalized))
        gaps = self.gaps.gaps()
        if gaps or self.bag.write_error:
            self.exit_code = INCOMPLETE
            summary, *lines = gap_lines(gaps)
            self.get_logger().warning(summary)
            for line in lines:
                self.get_logger().info(line)

    def _drain(self, executor) -> None:
        """Take until a few idle polls took nothing, in bounded time (:class:`Drain`)."""
        drain = Drain(time.monotonic())
        while drain.goes_on(time.monotonic()) and rclpy.ok() and not hurried():
            wait = drain.taken(self.take_all())
            if wait:  # the publishers' last messages arrive meanwhile
                executor.spin_once(timeout_sec=wait)


def main(args=None) -> int:
    """Record until SIGINT or SIGTERM, then finalize the bag; return the exit code."""
    return run_node(McapRecorder, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
