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
said in one line at the end; the exit code is then 3 (docs/recording.md).

    mcap_recorder_node --ros-args -p output:=/tmp/run1 -p compression:=zstd
"""

import time

from quad_smc_nn.bag.reader import message_class
from quad_smc_nn.bag.schema import BagError, qos_profile_dict
from quad_smc_nn.bag.writer import BagWriter
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.protocols.recording import GapCounter, summary_line
from quad_smc_nn.ros.idle_watch import IdleWatch
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.runtime import batch_scheduling, hurried, lower_priority, run_node
from quad_smc_nn.ros.take import raw_reader, SourceTaker
from quad_smc_nn.ros.wire import message_stamp_ns
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
import yaml

NODE_NAME = 'mcap_recorder_node'
INCOMPLETE = 3  # the exit code of a recording that lacks messages (docs/graph.md)
PARAMETERS = NODE_PARAMETERS[NODE_NAME]
# Keep-last depth of each subscription: at 1 kHz this covers a 1 s stall without loss.
QUEUE_DEPTH = 1000
# On stop, keep taking queued messages until DRAIN_IDLE_SPINS spins of DRAIN_IDLE s took
# none (at most DRAIN_BUDGET s).
DRAIN_IDLE, DRAIN_IDLE_SPINS, DRAIN_BUDGET = 0.05, 3, 2.0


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
        options = LiveParameters(self, PARAMETERS)['']
        if not options.output:
            raise ParameterError('output: the bag directory is required (-p output:=DIR)')
        self.topics, self.exclude = set(options.topics), set(options.exclude)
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
        self.on_write_error = options.on_write_error
        self.done, self.exit_code = Future(), 0  # done: run_node stops spinning
        self.write_error = ''  # the write error, when and after what, once the writing ended
        self._types = {}  # topic -> type name, for the stamps around a gap
        self.gaps = GapCounter(lambda topic, data: message_stamp_ns(self._types[topic], data))
        self.idle = IdleWatch(options.idle_lag, options.batch, self.get_logger())
        if options.idle:
            self.idle.enter()
        self.sim_time = self.get_parameter('use_sim_time').value
        self._recorded = {}  # topic -> its reader: an rcl subscription no executor spins
        self._readers = []  # (topic, subscription handle, message type)
        self._skipped = set()
        self.discover()
        self.create_timer(options.discovery_period, self.discover)
        self.get_logger().info(
            f'recording to {self.bag.mcap_path} (compression {options.compression}, '
            f'chunk {options.chunk_size} B, topics: {", ".join(sorted(self.topics)) or "all"})')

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
            reader = raw_reader(self, msg_type, topic, adapted_qos(offered))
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
            if taker is not None or reader.get_publisher_count() > 1:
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
        infos = self.get_publishers_info_by_topic(topic)
        names = [i.node_name for i in infos if gid is None or bytes(i.endpoint_gid) == gid]
        if names and (gid is not None or len(names) == 1):
            self.gaps.names[(topic, gid)] = names[0]

    def _write_failed(self) -> None:
        """Finalize the bag now that it cannot be written any more; then go on or stop."""
        until = self.gaps.last_recorded_ns()
        error = self.write_error = (f'{self.bag.write_error} at '
                                    f'{time.strftime("%H:%M:%S")}'
                                    + ('' if until is None else
                                       f', after the messages of t = {until * 1e-9:.3f} s'))
        finalized = self._close_bag()
        state = ('finalized: every reader reads it' if finalized else
                 'not finalized: readers read it up to its last complete chunk')
        going = ('the recorder stops' if self.on_write_error == 'stop' else
                 'what comes from now on is counted, not written')
        self.get_logger().error(f'the bag cannot be written any more ({error}): it holds '
                                f'{sum(self.bag.counts.values())} messages and is {state}; '
                                f'{going}')
        self.exit_code = INCOMPLETE
        if self.on_write_error == 'stop':
            self.done.set_result(True)

    def _record(self):
        """Return the record of what the bag lacks (for the bag) and its one-line summary."""
        gaps = self.gaps.gaps()
        record = {'complete': 'false' if gaps or self.bag.write_error else 'true',
                  'gaps': yaml.safe_dump([g.as_dict() for g in gaps], sort_keys=False),
                  'write_error': self.write_error or self.bag.write_error}
        return record, summary_line(gaps), gaps

    def _close_bag(self) -> bool:
        record, _, _ = self._record()
        return self.bag.close(record)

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
        stopped = self.bag.closed and self.on_write_error == 'stop'  # nothing more to write
        if rclpy.ok() and not stopped:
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
        counts = self.bag.counts
        lines = ', '.join(f'{topic}: {count}' for topic, count in sorted(counts.items()))
        self.get_logger().info(f'wrote {sum(counts.values())} messages to '
                               f'{self.bag.mcap_path} ({lines or "no topics"})'
                               f'{"" if finalized else "; the bag is not finalized"}')
        _, line, gaps = self._record()
        if gaps or self.bag.write_error:
            self.exit_code = INCOMPLETE
            self.get_logger().warning(line)
            for gap in gaps[:20]:
                self.get_logger().info(f'  {gap.describe()}')

    def _drain(self, executor, budget: float = DRAIN_BUDGET) -> None:
        """Take until a few idle polls took nothing (bounded in time)."""
        deadline = time.monotonic() + budget
        idle = 0
        while (idle < DRAIN_IDLE_SPINS and rclpy.ok() and time.monotonic() < deadline
               and not hurried()):
            if self.take_all():
                idle = 0
                continue
            idle += 1
            executor.spin_once(timeout_sec=DRAIN_IDLE)  # the publishers' last messages arrive


def main(args=None) -> int:
    """Record until SIGINT or SIGTERM, then finalize the bag; return the exit code."""
    return run_node(McapRecorder, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
